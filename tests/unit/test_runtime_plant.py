"""The plant runner on Kundur (ANDES): fault events on the step grid, PMU streams at their
reporting rate with impairments, q switching logged, Total Action of the run."""

from __future__ import annotations

import numpy as np
import pytest

from tac.errors import ConfigError
from tac.grid import load_case, make_engine
from tac.grid.fault import Fault
from tac.runtime.plant import APPLIED, CLEARED, PlantRunner, fleet_configs

pytestmark = pytest.mark.andes


@pytest.fixture(scope="module")
def kundur():
    return load_case("kundur")


def test_fault_events_samples_and_switching(kundur):
    imp = {"defaults": {"fps": 60, "drop_prob": 0.2, "seed": 1}}
    plant = PlantRunner(kundur, make_engine("andes", kundur), fleet_configs(kundur, imp), 1 / 120)
    plant.schedule_fault(Fault(8, 2.0, 2.05))
    with pytest.raises(ConfigError, match="already scheduled"):
        plant.schedule_fault(Fault(7, 2.5, 2.55))
    events, n_samples = [], 0
    while plant.t < 3.0 - 1e-9:
        out = plant.step()
        events += out.events
        n_samples += len(out.samples)
        if abs(plant.t - 2.55) < 1e-6:
            assert plant.set_q(kundur.dc_ids[0], 1.0)
            assert not plant.set_q(kundur.dc_ids[0], 1.0)  # unchanged: not logged twice
    assert [(e.kind, e.t) for e in events] == [(APPLIED, 2.0), (CLEARED, 2.05)]
    expected = 60 * 3.0 * len(kundur.pmus) * 0.8
    assert n_samples == pytest.approx(expected, rel=0.1)
    res = plant.result()
    assert res["t0"] == pytest.approx(2.05)
    assert res["S"] > 0 and np.all(np.isfinite(res["E"]))
    assert res["q_log"] == [(pytest.approx(2.55), kundur.dc_ids[0], 1.0)]


def test_unknown_pmu_in_impairments_is_refused(kundur):
    with pytest.raises(ConfigError, match="not PMUs of case"):
        fleet_configs(kundur, {"pmus": [{"pmu_id": "nope", "drop_prob": 0.1}]})


def test_online_y0_matches_the_data_set_definition(kundur):
    """Train/serve consistency: y0 formed online from PMU samples equals the y01/y02 that
    Algorithm 1 stores for the same (OC, fault)."""
    from collections import defaultdict

    from tac.grid import total_action_batch
    from tac.runtime import FeatureCapture

    fault = Fault(8, 2.0, 2.05)
    ref = total_action_batch(kundur, None, fault, combos=np.zeros((1, len(kundur.dc_ids))),
                             t_end=2.6)
    eng = make_engine("andes", kundur)
    plant = PlantRunner(kundur, eng, fleet_configs(kundur), eng.dt)  # 60 fps PMUs, 1/30 s steps
    plant.schedule_fault(fault)
    cap = FeatureCapture(kundur.tie_lines, kundur.gen_buses, kundur.reference_bus, 1.0)
    frames: dict[float, dict] = defaultdict(dict)
    got = None
    while got is None and plant.t < 2.5:
        out = plant.step()
        for ev in out.events:
            (cap.fault_applied if ev.kind == APPLIED else cap.fault_cleared)(ev.t)
        for s in out.samples:
            frames[round(s.stamp, 6)].update({f"f[{s.bus}]": s.frequency,
                                              **{f"p[{k}]": v for k, v in zip(s.flow_ids, s.flows, strict=True)}})
        for t in sorted(frames):
            got = got or cap.add_frame(t, frames.pop(t))
    assert got is not None
    n_tl = len(kundur.tie_lines)
    np.testing.assert_allclose(got.y0[:n_tl], ref.y01, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(got.y0[n_tl:], ref.y02, rtol=5e-3, atol=1e-6)  # restarts of the incremental TDS: ~0.1 %
