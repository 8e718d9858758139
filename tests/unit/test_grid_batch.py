"""The batch engine (tac.grid.batch) on Kundur: equilibrium, agreement with ANDES, failures."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from tac.combos import all_combos
from tac.errors import ConfigError
from tac.grid.batch import BatchPlant, plantdata, run_events
from tac.grid.batch.blocks import Cx
from tac.grid.batch.integrate import Stepper
from tac.grid.combination_runs import total_action_batch
from tac.grid.factory import make_engine
from tac.grid.fault import Fault


@pytest.fixture(scope="module")
def plant():
    return BatchPlant.build("kundur", "OC2")


def test_initial_state_is_an_equilibrium(plant):
    m = plant.model
    st = Stepper(m, 1, 1 / 60)
    ref = Cx(torch.cos(st.a_ref), -torch.sin(st.a_ref))
    dx, V = m.rhs(st.x, st.q, None, st.a_ref, ref)
    worst = max(float(d.abs().max()) for d in dx)
    assert worst < 1e-4, f"max |dx/dt| at t=0: {worst}"
    assert float((V - m.V0_obs).abs().max()) < 1e-5  # the network reproduces the power flow


def test_agrees_with_andes_on_a_short_horizon(plant):
    combos = all_combos(3)[[0, 3, 7]]
    fault = Fault.for_case(plant.case, 8)
    rb = run_events(plant, [fault], combos, t_end=6.0)[0]
    ra = total_action_batch(plant.case, plant.oc, fault, combos, t_end=6.0, engine=plant.andes)
    rel = np.abs(rb.S - ra.S) / ra.S
    assert rb.ok.all() and rel.max() < 0.05, (rb.S, ra.S)
    assert list(np.argsort(rb.S)) == list(np.argsort(ra.S))
    assert np.allclose(rb.y01, ra.y01, rtol=1e-3)


def test_steppable_engine_matches_the_batch_path(plant):
    from tac.energy import oscillation_energy, total_action

    eng = make_engine("batch", plant.case, plant.oc)
    f = Fault.for_case(plant.case, 8)
    eng.reset()
    eng.schedule_fault(f)
    eng.advance_to(2.55)
    eng.set_q("dc6", 1)
    eng.advance_to(6.0)
    t, w = eng.speed_trace()
    S = total_action(t, oscillation_energy(w, eng.machine_H), t0=f.t_clear, t_end=6.0)
    r = run_events(plant, [f], np.array([[1, 0, 0]], np.uint8), t_end=6.0)[0]
    assert abs(S - r.S[0]) / r.S[0] < 0.01
    m = eng.measure()
    assert set(plant.case.tie_lines) <= set(m.line_p_mw) and m.t == pytest.approx(6.0)


def test_divergence_is_reported_per_sample():
    plant = BatchPlant.build("kundur", "OC2")  # its own: the DC gains are made destabilising
    c = plant.model.p["IBRDC"]
    c.K, c.Vmax, c.Vmin = -20 * c.K, 1e4 * c.Vmax, 1e4 * c.Vmin
    combos = np.array([[0, 0, 0], [1, 1, 1]], np.uint8)
    r = run_events(plant, [8], combos, t_end=8.0)[0]
    assert r.ok.tolist() == [True, False]
    assert np.isfinite(r.S[0]) and np.isnan(r.S[1])
    assert "diverged" in r.reasons[1]


def test_unimplemented_models_and_options_are_refused(plant, monkeypatch):
    ss = plant.andes.ss
    monkeypatch.setattr(plantdata, "DYNAMIC_MODELS",
                        tuple(m for m in plantdata.DYNAMIC_MODELS if m != "TGOV1"))
    with pytest.raises(ConfigError, match="TGOV1"):
        plantdata.extract(ss, 60.0)
    monkeypatch.undo()
    old = ss.REECA1.QFLAG.v.copy()
    ss.REECA1.QFLAG.v[:] = 1
    try:
        with pytest.raises(ConfigError, match="REECA1.QFLAG"):
            plantdata.extract(ss, 60.0)
    finally:
        ss.REECA1.QFLAG.v[:] = old


def test_generate_with_the_batch_engine_writes_a_standard_dataset(tmp_path):
    from tac.data.dataset import Dataset
    from tac.data.generate import generate
    from tac.grid.case import load_case

    case = load_case("kundur")
    s = generate(case, str(tmp_path / "ds"), [case.oc("OC2")], [8, 9], t_end=5.0, progress=False,
                 engine="batch")
    assert s["written"] == 2 and s["failed"] == 0
    ds = Dataset.open(tmp_path / "ds")
    assert ds.meta.engine == "batch"
    ev = ds.read_event("OC2__f8")
    assert ev.S.shape == (8,) and np.isfinite(ev.S).all() and ev.y02.shape == (4,)
    from tac.grid.features import FEATURES, y02_from_angles

    assert ds.meta.features == FEATURES.tag
    a = ev.extra["y02_angles"]  # what y02 was read from: it can be read again
    np.testing.assert_allclose(y02_from_angles(FEATURES, 2.05, 60.0, ev.extra["y02_t"], a[:, :-1],
                                               a[:, -1]), ev.y02, rtol=1e-12)


@pytest.mark.slow
def test_validation_against_andes_meets_the_targets(tmp_path):
    """The issue's thresholds on full-horizon Kundur events (all 8 combinations each)."""
    from tac.grid.batch.against_andes import TARGETS, validate

    checks = validate("kundur", ["OC2", "OC9"], [6, 8], str(tmp_path / "rep"))
    for c in checks:
        assert c.median_rel_err <= TARGETS["median_rel_err"], c
        assert c.max_rel_err <= TARGETS["max_rel_err"], c
        assert c.spearman >= TARGETS["spearman"], c
        assert c.speed_rmse_pu < 1e-3, c
    assert (tmp_path / "rep" / "README.md").exists() and (tmp_path / "rep" / "engines.png").exists()


@pytest.mark.parametrize("case", ["kundur", "wecc179"])
def test_traced_plant_engine_is_bit_identical_to_eager(case):
    """The plant node's engine steps through TorchScript traces (fault off, on, first step);
    the trajectory, bus voltages and switching must be exactly the eager integrator's."""
    from tac.grid.case import load_case

    c = load_case(case)
    bus = c.fault_buses[0]
    runs = []
    for jit in ("eager", "trace"):
        eng = make_engine("batch", c, None, jit=jit)
        eng.schedule_fault(Fault(bus, 0.1, 0.15))
        eng.advance_to(0.2)
        eng.set_q(c.dc_ids[0], 1.0)
        eng.advance_to(0.4)
        t, w = eng.speed_trace()
        runs.append((t, w, eng.measure().bus_vm))
    (t0, w0, v0), (t1, w1, v1) = runs
    assert np.array_equal(t0, t1) and np.array_equal(w0, w1)
    assert v0 == v1
    assert not np.array_equal(w0[0], w0[-1])  # the fault moved the machines


def test_compiled_step_matches_eager(plant, monkeypatch):
    """The default for large batches (torch.compile of the RK4 step, the model an argument):
    the same Total Action as eager, and a second OC of the case reuses the compilation."""
    from tac.grid.batch import integrate

    monkeypatch.setenv("TAC_BATCH_JIT", "compile")
    combos = all_combos(3)
    f = Fault.for_case(plant.case, 8)
    ref = run_events(plant, [f], combos, t_end=3.0, jit="eager")[0]
    res = run_events(plant, [f], combos, t_end=3.0)[0]
    assert not integrate._COMPILED.get("failed"), "torch.compile failed on this machine"
    assert res.ok.all() and np.allclose(res.S, ref.S, rtol=1e-9, atol=0)
    from torch._dynamo.utils import counters

    other = BatchPlant.build("kundur", "OC9")
    graphs = counters["stats"]["unique_graphs"]
    r9 = run_events(other, [f], combos, t_end=3.0)[0]
    e9 = run_events(other, [f], combos, t_end=3.0, jit="eager")[0]
    assert counters["stats"]["unique_graphs"] == graphs  # no recompilation for the new OC
    assert np.allclose(r9.S, e9.S, rtol=1e-9, atol=0)
    assert not np.allclose(r9.S, res.S)  # a different plant, not a stale one


def test_batch_jit_setting_is_checked(monkeypatch):
    from tac.grid.batch.run import default_jit

    monkeypatch.setenv("TAC_BATCH_JIT", "fast")
    with pytest.raises(ConfigError, match="TAC_BATCH_JIT"):
        default_jit(1024)
    monkeypatch.delenv("TAC_BATCH_JIT")
    assert default_jit(1024) == "compile" and default_jit(8) == "eager"


@pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA device on this machine")
def test_cuda_path_matches_cpu(plant):
    combos = all_combos(3)
    f = Fault.for_case(plant.case, 8)
    cpu = run_events(plant, [f], combos, t_end=3.0, jit="eager")[0]
    gpu_plant = BatchPlant.build(plant.case, plant.oc, device="cuda", andes_engine=plant.andes)
    gpu = run_events(gpu_plant, [f], combos, t_end=3.0)[0]
    assert gpu.ok.all() and np.allclose(gpu.S, cpu.S, rtol=1e-9)


def test_a_combination_on_before_the_fault(plant):
    """pre_combo: DCs in service from t = 0 (a fixed set as deployed); all off = the default."""
    c = all_combos(3)
    off = run_events(plant, [8], c[[7]], t_end=6.0)[0]
    zero = run_events(plant, [8], c[[7]], t_end=6.0, pre_combo=c[0])[0]
    pre = run_events(plant, [8], c[[7]], t_end=6.0, pre_combo=c[7])[0]
    assert zero.S[0] == pytest.approx(off.S[0], rel=1e-12)
    assert np.isfinite(pre.S[0]) and pre.S[0] != pytest.approx(off.S[0], rel=1e-6)
    assert np.isfinite(pre.y02).all()


def test_counterfactuals_add_the_fixed_set_on_before_the_fault():
    from tac.experiments.compare import counterfactuals
    from tac.grid.case import load_case

    case = load_case("kundur")
    fault = Fault(8, case.spec.t_fault, case.spec.t_clear)
    ref = counterfactuals(case, None, fault, [1, 1, 1], case.spec.t_clear, 5.0, engine="batch",
                          fixed_pre=True)
    assert [r.name for r in ref][-1] == "fixed set, on before the fault"
    assert (ref[-1].q == ref[1].q).all()
    assert np.isfinite(ref[-1].S) and ref[-1].S != pytest.approx(ref[1].S, rel=1e-6)


def test_swapped_pair_gap_names_a_near_tie():
    from tac.grid.batch.against_andes import swapped_max_gap

    ref = np.array([1.00, 1.01, 1.50, 2.00])
    assert swapped_max_gap(ref * 1.02, ref) == 0.0  # same order
    assert swapped_max_gap(np.array([1.01, 1.00, 1.5, 2.0]), ref) == pytest.approx(0.01)
    assert swapped_max_gap(np.array([1.0, 1.01, 2.1, 2.0]), ref) == pytest.approx(0.5 / 1.5)
