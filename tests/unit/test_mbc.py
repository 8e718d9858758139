"""tac.mbc on Kundur: A(q) from ANDES EIG, eq. 3 against the exact linear integral and against the
nonlinear simulation for a small fault, TAS and the switching law, the superset and the nearest
pick, the CLI, bad input. About half a minute in all."""

from __future__ import annotations

import json

import numpy as np
import pytest

from tac.cli import main
from tac.errors import ArtifactError, ConfigError
from tac.grid import load_case
from tac.mbc import (
    ModelBasedCoordinator,
    discrete_sensitivities,
    sensitivities,
    switching_law,
    total_action_eig,
    total_action_vanloan,
)
from tac.mbc.action import energy_output, energy_trace, inertia_matrix, modal_outputs
from tac.mbc.evaluate import linear_check
from tac.mbc.linear import Linearizer, check_q, clear_cache
from tac.mbc.superset import Superset, build_superset

EQ3_SMALL_FAULT_TOL = 0.02  # |eq.3 / simulated - 1| for a small fault (measured ~0.5 %)


@pytest.fixture(scope="module")
def case():
    return load_case("kundur")


@pytest.fixture(scope="module")
def mbc(case):
    return ModelBasedCoordinator(case, "OC2")


@pytest.fixture(scope="module")
def ic(mbc):
    return mbc.initial(8)


# -- pure maths (no ANDES) ------------------------------------------------------------------------
def test_switching_law_and_sensitivities_on_a_quadratic():
    def S(q):  # dS/dq = [-1, +2, 0] at 0
        return 5.0 - q[0] + 2 * q[1] + 0 * q[2] + q[0] ** 2

    tas = sensitivities(S, np.zeros(3), h=1e-4)
    np.testing.assert_allclose(tas, [-1, 2, 0], atol=1e-3)
    np.testing.assert_array_equal(switching_law(tas.round(6), [0, 0, 1]), [1, 0, 1])
    np.testing.assert_allclose(discrete_sensitivities(S, np.zeros(3)), [0, 2, 0])
    # backward difference from q = 1
    np.testing.assert_allclose(sensitivities(S, np.ones(3), h=1e-4), [1, 2, 0], atol=1e-3)


def test_check_q_names_the_problem(case):
    assert check_q(case, [0, 1, 0.5]) == (0.0, 1.0, 0.5)
    with pytest.raises(ConfigError, match="q has 2 entries.*3 DCs"):
        check_q(case, [0, 1])
    with pytest.raises(ConfigError, match=r"\[0, 1\]"):
        check_q(case, [0, 2, 0])
    with pytest.raises(ConfigError, match="not a vector"):
        check_q(case, ["a", None, 1])


# -- the linear model -----------------------------------------------------------------------------

@pytest.mark.andes
def test_state_matrix_per_status_and_cache(case, mbc):
    lin = mbc.lin
    a0 = lin.model([0, 0, 0])
    n = lin.n_eig
    assert lin.model(np.zeros(3)) is a0 and lin.n_eig == n  # cached
    a1 = lin.model([1, 1, 1])
    assert a1.A.shape == a0.A.shape and not np.allclose(a1.A, a0.A)
    assert len(a0.omega_idx) == 4
    assert all(a0.x_names[i].startswith("omega GENROU") for i in a0.omega_idx)
    # the DCs change the electromechanical modes only slightly; the pre-fault point is stable
    osc = a0.mu[np.abs(a0.mu.imag) > 1.0]
    assert np.all(osc.real < 0)
    np.testing.assert_allclose(a0.A @ a0.N, a0.N * a0.mu[None, :], atol=1e-6)


@pytest.mark.andes
def test_disk_cache_round_trip(case, tmp_path):
    lin = Linearizer(case, "OC2", cache_dir=tmp_path)
    a = lin.model([0, 1, 0])
    assert len(list(tmp_path.glob("A_*.npz"))) == 1
    clear_cache()
    lin2 = Linearizer(case, "OC2", cache_dir=tmp_path)
    b = lin2.model([0, 1, 0])
    assert lin2.n_eig == 0 and lin2._engine is None  # read from disk, no plant built
    np.testing.assert_array_equal(a.A, b.A)
    assert a.x_names == b.x_names


@pytest.mark.andes
def test_eq3_equals_the_exact_linear_integral(case, mbc, ic):
    H, w_s = mbc.engine.machine_H, mbc.w_s
    for q in ([0, 0, 0], [1, 1, 1]):
        lm = mbc.lin.model(q)
        x0 = lm.project(ic.x0)
        tau = case.spec.t_end - ic.t0
        S = total_action_eig(lm, x0, H, w_s, tau).S
        assert S == pytest.approx(total_action_vanloan(lm, x0, H, tau, w_s), rel=1e-6)
        # the paper's form: -1/2 sum z0i z0j g_ij / (li + lj) for S_inf
        z0 = np.linalg.solve(lm.N, x0)
        g = inertia_matrix(lm, H, w_s)
        L = lm.mu[:, None] + lm.mu[None, :]
        keep = lm.mu.real < -1e-6
        K = np.outer(keep, keep)
        paper = float((-0.5 * np.sum(np.where(K, np.outer(z0, z0) * g / np.where(K, L, 1), 0))).real)
        assert total_action_eig(lm, x0, H, w_s, None).S == pytest.approx(paper, rel=1e-9)
        # E(t=0) of the modal trace equals |C x0|^2
        E0 = energy_trace(lm, x0, H, np.array([0.0]), w_s)[0]
        assert E0 == pytest.approx(float(np.sum((energy_output(lm, H, w_s) @ x0) ** 2)), rel=1e-6)
        assert modal_outputs(lm, x0, H, w_s).shape == (4, lm.n)


@pytest.mark.andes
def test_eq3_matches_simulated_total_action_for_a_small_fault(case, mbc):
    r = linear_check(case, "OC2", 8, xf=0.3, t_clear=2.05, combos=[[0, 0, 0], [1, 1, 1]], mbc=mbc)
    print("eq.3 vs simulated rel err:", r["rel_err"])
    assert r["max_abs_rel_err"] < EQ3_SMALL_FAULT_TOL


# -- decisions ------------------------------------------------------------------------------------
@pytest.mark.andes
def test_decide_follows_the_law_and_reports_every_status(mbc):
    d = mbc.decide(8)
    assert d.S_status.shape == (8,) and np.all(d.S_status > 0)
    np.testing.assert_array_equal(d.q, switching_law(d.tas, np.zeros(3)))
    assert d.S_q == pytest.approx(d.S_status[d.code])
    assert d.S_q0 == pytest.approx(d.S_status[0])
    assert d.y01.shape == (5,) and d.y02.shape == (4,)
    # the relaxed TAS agree in sign with the status-to-status differences here
    disc = discrete_sensitivities(lambda q: mbc.action(mbc.initial(8), q), np.zeros(3))
    np.testing.assert_array_equal(np.sign(disc), np.sign(d.tas))
    json.dumps(d.to_dict())


@pytest.mark.andes
def test_bad_input_raises_config_error(case, mbc):
    with pytest.raises(ConfigError, match="fault bus 42"):
        mbc.decide(42)
    with pytest.raises(ConfigError, match="q has 4 entries"):
        mbc.decide(8, q0=[0, 0, 0, 0])
    with pytest.raises(ConfigError, match="operating condition 'OC99'"):
        ModelBasedCoordinator(case, "OC99")
    with pytest.raises(ConfigError, match="'nocase'"):
        ModelBasedCoordinator("nocase", "OC2")
    with pytest.raises(ConfigError, match="t0"):
        ModelBasedCoordinator(case, "OC2", t0="later").initial(8)


# -- superset -------------------------------------------------------------------------------------
@pytest.mark.andes
def test_superset_round_trip_and_nearest_pick(case, tmp_path):
    sup = build_superset(case, tmp_path / "g", ocs=["OC2"], faults=[8, 6], progress=False)
    assert len(sup.entries) == 2 and not sup.meta["failed"]
    assert (tmp_path / "g" / "superset.npz").is_file()
    back = Superset.load(tmp_path / "g", case)
    for e in back.entries:  # each stored scenario is its own nearest neighbour
        got, dist = back.nearest(e["y01"], e["y02"])
        assert got["fault_bus"] == e["fault_bus"] and dist == pytest.approx(0.0, abs=1e-9)
        np.testing.assert_array_equal(back.pick(e["y01"], e["y02"]), e["q"])
    with pytest.raises(ConfigError, match="features have"):
        back.nearest([1.0, 2.0], [0.0])
    with pytest.raises(ArtifactError, match="not found"):
        Superset.load(tmp_path / "nothing")
    with pytest.raises(ConfigError, match="fault bus 99"):
        build_superset(case, None, ocs=["OC2"], faults=[99], progress=False)


# -- CLI ------------------------------------------------------------------------------------------
@pytest.mark.andes
def test_cli_decide_prints_combination_and_statuses(capsys):
    assert main(["mbc", "decide", "--case", "kundur", "--oc", "OC2", "--fault-bus", "8"]) == 0
    out = capsys.readouterr().out
    assert "chosen combination: q = [" in out and "eq.3 S per status" in out
    assert out.count("\n  ") >= 8
    assert main(["mbc", "decide", "--case", "kundur", "--oc", "OC2", "--fault-bus", "77"]) == 1
    assert "fault bus 77" in capsys.readouterr().err
    assert main(["mbc", "decide", "--case", "kundur", "--oc", "OCX", "--fault-bus", "8"]) == 1
    assert "OCX" in capsys.readouterr().err
