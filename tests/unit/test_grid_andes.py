"""The ANDES engine on Kundur: steady state, fault on demand (the switch-table trick), q
switching, reset, the batch call, bad input. A few seconds each."""

from __future__ import annotations

import andes
import numpy as np
import pytest

from tac.errors import SimulationError
from tac.grid import Fault, OperatingCondition, load_case, make_engine, total_action_batch

pytestmark = pytest.mark.andes


def test_andes_version_pinned_for_the_switch_trick():
    # AndesEngine._reschedule touches System.switch_dict/switch_times and TDS._switch_idx
    assert andes.__version__.startswith("2.0."), andes.__version__


@pytest.fixture(scope="module")
def case():
    return load_case("kundur")


@pytest.fixture(scope="module")
def eng(case):
    return make_engine("andes", case)


def test_steady_state_measurements(case, eng):
    eng.reset()
    m = eng.measure()
    assert m.t == 0.0
    assert all(abs(f - 60.0) < 1e-6 for f in m.bus_freq_hz.values())
    assert set(case.tie_lines) <= set(m.line_p_mw)
    # area 1 exports to area 2 over the tie in the base case
    assert m.line_p_mw["7-8"] > 100
    np.testing.assert_allclose(m.machine_speed, 1.0, atol=1e-9)
    assert m.machine_H.shape == (4,) and np.all(m.machine_H > 0)
    rep = eng.oc_report()
    assert 0.15 < rep["wind_share"] < 0.25


def _run(eng, on_demand: bool, t_end=3.0):
    eng.reset()
    if on_demand:
        eng.advance_to(1.0)
        eng.apply_fault(8)
        eng.advance(0.05)
        m_on = eng.measure()
        eng.clear_fault()
    else:
        eng.schedule_fault(Fault(8, 1.0002, 1.0502))
        eng.advance_to(1.05)
        m_on = eng.measure()
    eng.advance_to(t_end)
    t, w = eng.speed_trace()
    return m_on, np.interp(np.linspace(1.2, t_end, 50), t, w[:, 0])


def test_fault_on_demand_matches_a_tabled_fault(eng):
    m_on, w_demand = _run(eng, True)
    assert m_on.bus_vm[8] < 0.2  # the fault is on
    _, w_tabled = _run(eng, False)
    assert np.max(np.abs(w_demand - 1)) > 1e-4  # the fault did something
    np.testing.assert_allclose(w_demand, w_tabled, atol=2e-6)


def test_reset_is_reproducible_and_clear_errors(eng):
    _, a = _run(eng, True)
    _, b = _run(eng, True)
    np.testing.assert_array_equal(a, b)
    eng.reset()
    with pytest.raises(SimulationError, match="no fault to clear"):
        eng.clear_fault()
    with pytest.raises(SimulationError, match="not a fault bus"):
        eng.apply_fault(2)
    with pytest.raises(SimulationError, match="unknown DC"):
        eng.set_q("nope", 1)


def test_switching_a_dc_changes_the_trajectory_and_q_resets(case, eng):
    def s_of(q):
        eng.reset()
        eng.schedule_fault(Fault.for_case(case, 8))
        eng.advance_to(2.55)
        eng.set_q("dc7", q)
        eng.advance_to(5.0)
        return eng.speed_trace()[1][-1]
    w0, w1 = s_of(0), s_of(1)
    assert np.max(np.abs(w0 - w1)) > 1e-6
    eng.reset()
    assert eng.q() == {d: 0.0 for d in case.dc_ids}


def test_batch_total_action_short_horizon(case, eng):
    res = total_action_batch(case, "OC2", 8, combos=[[0, 0, 0], [0, 1, 0]], t_end=6.0, engine=eng,
                             keep_traces=True)
    assert res.ok.all() and np.all(res.S > 0)
    assert res.S[1] != pytest.approx(res.S[0], rel=1e-3)
    assert res.y01.shape == (len(case.tie_lines),) and res.y02.shape == (4,)
    assert np.any(np.abs(res.y02) > 1e-3)  # machines have separated at clearing
    assert res.E.shape[0] == 2 and np.all(np.isfinite(res.E))


def test_infeasible_oc_is_a_clear_error(case):
    with pytest.raises(SimulationError, match="infeasible OC|initialisation failed"):
        make_engine("andes", case, OperatingCondition("huge", load_scale=1.6, wind_scale=0.0))


def test_fault_that_does_not_solve_is_a_clear_error(case, eng):
    # an xf = 1e-4 fault at IBR bus 7 does not solve in ANDES (hence the case's fault_xf = 1e-3)
    with pytest.raises(SimulationError, match="did not converge.*fault bus 7"):
        total_action_batch(case, "OC2", Fault(7, 2.0, 2.05, xf=1e-4), combos=[[0, 0, 0]],
                           t_end=3.0, engine=eng)


def test_eigenvalues_see_the_dc_switch(case, eng):
    def inter_area(ev):
        f, z = ev["freq"], ev["zeta"]
        m = (f > 0.5) & (f < 0.8) & (ev["mu"].imag > 0)
        return float(z[m].min())

    eng.reset()
    z0 = inter_area(eng.eigen())
    eng.ss.IBRDC.q.v[:] = 1.0  # q enters through the algebraic copy qv (Jacobian not frozen)
    z1 = inter_area(eng.eigen())
    eng.reset()
    assert 0.0 < z0 < 0.05 and z1 > z0 + 0.005


def test_wecc_known_init_offsets_give_one_info_line_and_others_fail_loudly(caplog, capfd):
    import logging

    from tac.errors import SimulationError
    from tac.grid.case import Case

    wecc = load_case("wecc179")
    with caplog.at_level(logging.INFO, logger="tac.grid.andes_engine"):
        make_engine("andes", wecc)
    err = capfd.readouterr().err
    assert "Initialization FAILED" not in err and "nonzero residuals" not in err
    lines = [r.getMessage() for r in caplog.records if "residuals ignored" in r.getMessage()]
    assert len(lines) == 1 and "sig IEEEST x4" in lines[0] and "IN ST2CUT x1" in lines[0]
    strict = Case(wecc.spec.model_copy(update={"init_ignore": ["sig IEEEST"]}), wecc.path)
    with pytest.raises(SimulationError, match=r"(?s)IN ST2CUT 20=.*ANDES said:"):
        make_engine("andes", strict)
