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
    """Train/serve consistency: y0 formed online from PMU samples (the plant's PMU estimator,
    the capture's span) equals the y01/y02 that Algorithm 1 stores for the same (OC, fault) on
    the same engine, whether the plant steps at the PMU rate or at the case's 1/30 s (the
    reports inside a step are measured on the engine's state at their instant)."""
    from tac.grid import total_action_batch

    fault = Fault(8, 2.0, 2.05)
    ref = total_action_batch(kundur, None, fault, combos=np.zeros((1, len(kundur.dc_ids))),
                             t_end=2.6, engine="batch")
    eng = make_engine("batch", kundur)
    n_tl = len(kundur.tie_lines)
    for step in (1 / 60, eng.dt):  # 60 fps PMUs
        got = _online_y0(kundur, eng, fault, step)
        np.testing.assert_allclose(got.y0[:n_tl], ref.y01, rtol=1e-6, atol=1e-6)
        np.testing.assert_allclose(got.y0[n_tl:], ref.y02, rtol=1e-6, atol=1e-9)
        assert got.span_frames == 6


def _online_y0(kundur, eng, fault, step):
    from collections import defaultdict

    from tac.runtime import FeatureCapture

    eng.reset()
    plant = PlantRunner(kundur, eng, fleet_configs(kundur), step)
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
    return got


def _loop_run(case, ahead: bool, switch_before_take: int):
    from tac.runtime.plant import PlantLoop

    eng = make_engine("batch", case)
    loop = PlantLoop(PlantRunner(case, eng, fleet_configs(case, {}), eng.dt), ahead=ahead)
    loop.schedule_fault(Fault(8, 0.2, 0.25))
    applied, samples = [], []
    for k in range(1, 31):
        if k == switch_before_take:
            loop.set_q(case.dc_ids[0], 1.0, tag="d1")
        out, done = loop.take(until=1.0)
        applied += done
        samples += [(s.pmu_id, s.stamp, s.frequency) for s in out.samples]
        if out.t >= 1.0 - 1e-9:
            break
    res = loop.result()
    loop.close()
    return res, applied, samples, out.t


@pytest.mark.parametrize("k", [10, 12])
def test_plant_loop_ahead_is_causal_and_otherwise_the_plain_loop(kundur, k):
    """Stepped ahead in a worker thread, the plant hands out the same states, samples and
    q timeline as the plain loop; a q heard before the tick at t_k acts from t_k (the plain
    loop, stepping at that tick, applies it one step earlier)."""
    ahead = _loop_run(kundur, True, k)
    plain = _loop_run(kundur, False, k + 1)
    assert ahead[3] == plain[3] == pytest.approx(1.0)
    assert ahead[1] == plain[1] and ahead[1][0][1:] == (kundur.dc_ids[0], 1.0, "d1")
    assert ahead[1][0][0] == pytest.approx(k * make_engine("batch", kundur).dt)
    assert ahead[2] == plain[2]
    assert np.array_equal(ahead[0]["E"], plain[0]["E"]) and ahead[0]["S"] == plain[0]["S"]


def test_plant_loop_failure_in_the_worker_is_raised_and_stays(kundur, monkeypatch):
    from tac.errors import SimulationError
    from tac.runtime.plant import PlantLoop

    eng = make_engine("batch", kundur)
    runner = PlantRunner(kundur, eng, [], eng.dt)
    loop = PlantLoop(runner, ahead=True)
    loop.take()

    def boom():
        raise SimulationError("diverged at t=0.1")
    monkeypatch.setattr(runner, "step", boom)
    loop.take()  # hands out the step computed before; the worker's next step fails
    for _ in range(2):
        with pytest.raises(SimulationError, match="diverged"):
            loop.take()
    with pytest.raises(SimulationError):
        loop.next_start()
