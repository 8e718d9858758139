"""MBC's batch-engine linearisation on Kundur: the autograd Jacobian against a central finite
difference of the same right-hand side, A(q) affine in q (the DC loop terms), the inter-area
modes against ANDES EIG, eq. 3 against the batch engine's own simulation, the same decision as
the ANDES path, bad input. About a minute."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from tac.errors import ConfigError
from tac.grid import load_case
from tac.grid.batch.blocks import Cx
from tac.grid.batch.linearise import IBR_ITERS, dc_loops, flat, jacobian, state_names
from tac.grid.batch.run import BatchPlant, run_events
from tac.grid.fault import Fault
from tac.mbc import ModelBasedCoordinator
from tac.mbc.crosscheck import MU_TOL, ZETA_TOL, compare_modes
from tac.mbc.linear import clear_cache

FD_EPS = 1e-6


@pytest.fixture(scope="module", autouse=True)
def _forget_models():
    yield
    clear_cache()  # the in-memory linear models are process-wide: leave none to other modules


@pytest.fixture(scope="module")
def case():
    return load_case("kundur")


@pytest.fixture(scope="module")
def plant(case):
    return BatchPlant.build(case, "OC2")


def _rhs_columns(m, X: np.ndarray, q: np.ndarray) -> np.ndarray:
    """f at each column of X [n, B] (fault off, BusFreq reference at the equilibrium angles)."""
    B = X.shape[1]
    Xt = torch.as_tensor(X, dtype=m.dtype)
    xs = list(torch.split(Xt, [m.pd.dev[mod].n for mod, _ in m.keys], 0))
    a_ref = m.a0_obs[m.bf_pos].expand(-1, B)
    v0 = m.V0_obs[m.i_pos]
    saved, m.ibr_iters = m.ibr_iters, IBR_ITERS
    try:
        with torch.no_grad():
            dx, _ = m.rhs(xs, m.t(q)[:, None].expand(-1, B), None, a_ref,
                          Cx(torch.cos(a_ref), -torch.sin(a_ref)),
                          Cx(v0.re.expand(-1, B), v0.im.expand(-1, B)))
    finally:
        m.ibr_iters = saved
    return torch.cat([d.expand(-1, B) for d in dx], 0).numpy()


@pytest.mark.andes
def test_autograd_jacobian_matches_a_central_difference(plant):
    m = plant.model
    x_eq = flat(m, m.x0)
    n = len(x_eq)
    q = np.array([1.0, 0.0, 1.0])
    A = jacobian(m, q=q, chunk=40)  # several chunks
    E = np.eye(n) * FD_EPS
    fd = (_rhs_columns(m, x_eq[:, None] + E, q) - _rhs_columns(m, x_eq[:, None] - E, q)) / (
        2 * FD_EPS)
    assert A.shape == (n, n) == fd.shape and len(state_names(m)) == n
    scale = np.abs(A).max()
    assert np.abs(A - fd).max() < 1e-6 * scale, np.abs(A - fd).max() / scale
    assert np.abs(_rhs_columns(m, x_eq[:, None], q)).max() < 1e-4  # an equilibrium (ANDES init)


@pytest.mark.andes
def test_state_matrix_is_affine_in_q_through_the_dc_loops(plant):
    m = plant.model
    lp = dc_loops(m)
    q = np.array([1.0, 0.5, 0.0])
    np.testing.assert_allclose(lp.A(q), jacobian(m, q=q), atol=1e-9 * np.abs(lp.A0).max())
    assert all(len(r) and len(c) for r, c in zip(lp.rows, lp.cols, strict=True))
    assert not np.allclose(lp.A(np.ones(3)), lp.A0)


@pytest.mark.andes
def test_inter_area_modes_match_andes_eig(case):
    rows = compare_modes(case, case.oc("OC2"), {"all off": np.zeros(3), "all on": np.ones(3)})
    assert {r["status"] for r in rows} == {"all off", "all on"}
    for r in rows:
        assert r["rel_err"] <= MU_TOL and abs(r["dzeta"]) <= ZETA_TOL, r
    off = next(r for r in rows if r["status"] == "all off")
    on = next(r for r in rows if r["status"] == "all on")
    assert on["zeta_batch"] > off["zeta_batch"]  # the DCs damp the inter-area mode


@pytest.mark.andes
def test_eq3_on_the_batch_linearisation_matches_the_batch_simulation(case, plant):
    mbc = ModelBasedCoordinator(case, "OC2", t0="clear", linearisation="batch", engine=plant)
    fault = Fault(bus=8, t_fault=case.spec.t_fault, t_clear=2.05, xf=0.3)
    ic = mbc.initial(fault)
    combos = np.array([[0, 0, 0], [1, 1, 1]], np.uint8)
    S_eq3 = np.array([mbc.action(ic, c) for c in combos])
    S_sim = run_events(plant, [fault], combos, t_switch=2.05)[0].S
    np.testing.assert_allclose(S_eq3, S_sim, rtol=0.02)
    lm = mbc.lin.model([0, 0, 0])
    assert len(lm.omega_idx) == 4 and all(lm.x_names[i].startswith("omega GENROU")
                                          for i in lm.omega_idx)
    assert ic.x0.shape == (plant.model.n_state,) and np.all(np.isfinite(ic.y02))


@pytest.mark.andes
def test_batch_and_andes_linearisations_decide_alike(case, plant):
    kw = {"t0": "switch"}
    b = ModelBasedCoordinator(case, "OC2", linearisation="batch", engine=plant, **kw).decide(8)
    a = ModelBasedCoordinator(case, "OC2", engine=plant.andes, **kw).decide(8)
    assert b.code == a.code and b.info["linearisation"] == "batch"
    np.testing.assert_array_equal(np.sign(b.tas), np.sign(a.tas))
    assert b.S_q0 == pytest.approx(a.S_q0, rel=0.05)
    np.testing.assert_allclose(b.y01, a.y01)


def test_unknown_linearisation_is_refused(case):
    with pytest.raises(ConfigError, match=r"linearisation 'eig' must be one of \('andes', 'batch'\)"):
        ModelBasedCoordinator(case, "OC2", linearisation="eig")


def test_crosscheck_summary_counts_what_meets_the_tolerances():
    from tac.mbc.crosscheck import last_line, summarise

    modes = [{"oc": "OC1", "rel_err": 0.001, "dzeta": 0.001},
             {"oc": "OC1", "rel_err": 0.02, "dzeta": 0.0},  # eigenvalue off by 2 %
             {"oc": "OC2", "rel_err": 0.0, "dzeta": -0.006}]  # damping off by 0.6 points
    for m, fz in zip(modes, (0.0, 0.003, 0.02), strict=True):  # the frozen-limit variant
        m.update(rel_err_frozen=fz, dzeta_frozen=0.0)
    picks = [{"batch": 3, "andes": 3}, {"batch": 5, "andes": 4}, {"batch": 7},
             {"batch": None, "batch_failed": "diverged"}]
    s = summarise(modes, picks)
    assert (s["n_modes"], s["modes_within"], s["ocs"]) == (3, 1, ["OC1", "OC2"])
    assert s["max_rel_err_pct"] == pytest.approx(2.0) and s["max_dzeta_points"] == pytest.approx(0.6)
    assert (s["n_events"], s["batch_picks"], s["andes_picks"], s["same_pick"]) == (4, 3, 2, 1)
    assert (s["modes_within_frozen"], s["max_rel_err_pct_frozen"]) == (2, pytest.approx(2.0))
    assert last_line(s).startswith("linearisation 1/3 inter-area modes within 1 % and 0.5 points")
    assert "(2/3 with the limits frozen as ANDES has them)" in last_line(s)
    assert "same MBC pick 1/2 events where ANDES works; batch MBC picks on 3/4 events" in last_line(s)


def test_crosscheck_refuses_andes_rows_of_another_case_or_linearisation(case, tmp_path, capsys):
    import json

    from tac.cli import main
    from tac.errors import ArtifactError
    from tac.mbc.crosscheck import _andes_rows

    p = tmp_path / "rows.json"
    p.write_text(json.dumps({"case_hash": "0" * 12, "rows": {}}))
    with pytest.raises(ArtifactError, match="made for another case"):
        _andes_rows(str(p), case)
    p.write_text(json.dumps({"case_hash": case.hash, "linearisation": "batch", "rows": {}}))
    with pytest.raises(ArtifactError, match="made with the batch linearisation"):
        _andes_rows(str(p), case)
    p.write_text(json.dumps([{"oc": "OC2", "fault_bus": 8, "mbc": 3}]))
    assert _andes_rows(str(p), case) == {"OC2__f8": {"oc": "OC2", "fault_bus": 8, "mbc": 3}}
    with pytest.raises(ConfigError, match="file not found"):
        _andes_rows(str(tmp_path / "none.json"), case)
    out = tmp_path / "rep"
    rc = main(["validate", "linearisation", "--data", str(tmp_path / "nodata"), "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 1 and "--data" in err and "Traceback" not in err and not out.exists()


@pytest.mark.andes
def test_frozen_limits_zero_the_rows_of_states_on_a_limit(plant):
    from tac.grid.batch.linearise import at_limit_rows

    m = plant.model
    x = flat(m, m.x0)
    assert len(at_limit_rows(m)) == 0  # Kundur OC2: no converter on a limit
    k = state_names(m).index("s5_y REECA1 1")
    x[k] = float(m.p["REECA1"].PMIN[0, 0])  # put one converter's power order on PMIN
    assert at_limit_rows(m, x).tolist() == [k]
    A, Af = jacobian(m, x=x), jacobian(m, x=x, frozen=True)
    assert np.any(A[k] != 0) and np.all(Af[k] == 0)
    np.testing.assert_array_equal(np.delete(Af, k, 0), np.delete(A, k, 0))
