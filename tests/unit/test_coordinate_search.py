"""Combination searches against exhaustive evaluation (analytic TA-like functions, up to n_c = 20)."""

import numpy as np
import pytest
import torch

from tac.coordinate import exhaustive, local_search, sequential, sub_combos
from tac.learn.synthetic import SyntheticSystem

torch.set_num_threads(1)


def brute(fn, n_c, free=None):
    free = np.arange(n_c) if free is None else np.nonzero(free)[0]
    c = sub_combos(n_c, free)
    v = fn(c)
    return c[int(np.argmin(v))], float(v.min())


def ta_fn(n_c, seed):
    sysm = SyntheticSystem(n_c=n_c, seed=seed, n_modes=5)
    r = np.random.default_rng(seed)
    o = sysm.random_oc(r)
    _, _, A = sysm.y0(o, "13")
    return lambda c: sysm.total_action(o, A, c)


def quad_fn(n_c, seed):
    """A random non-additive objective: sum of per-mode 1 / damping, damping quadratic in q."""
    r = np.random.default_rng(seed)
    c = r.uniform(0, 0.3, (4, n_c))
    d = np.triu(r.uniform(0, 0.05, (4, n_c, n_c)), 1)
    a = r.uniform(0.2, 1.0, 4)

    def fn(q):
        q = np.asarray(q, float)
        lin = q @ c.T
        inter = np.stack([((q @ di) * q).sum(1) for di in d], 1)
        z = np.maximum(0.05 + lin - 0.8 * lin**2 - inter, 0.01)
        return (a / z).sum(1)

    return fn


def test_sub_combos():
    c = sub_combos(4, np.array([1, 3]))
    assert c.shape == (4, 4) and not c[:, [0, 2]].any()
    assert {tuple(r) for r in c[:, [1, 3]]} == {(0, 0), (1, 0), (0, 1), (1, 1)}


@pytest.mark.parametrize("n_c", [3, 7, 10])
def test_exhaustive_is_exact(n_c):
    fn = ta_fn(n_c, n_c)
    q, v = brute(fn, n_c)
    r = exhaustive(fn, n_c, chunk=37)
    assert np.array_equal(r.q, q) and r.value == pytest.approx(v) and r.evaluations == 2**n_c


@pytest.mark.parametrize("n_c", [7, 10, 12, 14, 16])
def test_local_search_against_exhaustive(n_c):
    """Exact on the TA-like functions; on the harder random ones near-exact (it is a heuristic)."""
    exact, total = 0, 0
    for seed in range(4):
        fn = ta_fn(n_c, seed)
        q, v = brute(fn, n_c)
        r = local_search(fn, n_c, seed=seed)
        assert r.value <= v * (1 + 1e-9), (r.q, q)
        fn = quad_fn(n_c, seed)
        q, v = brute(fn, n_c)
        r = local_search(fn, n_c, seed=seed)
        assert r.value <= v * 1.02
        exact += r.value <= v * (1 + 1e-9)
        total += 1
        assert r.evaluations < 2**n_c or n_c <= 12
    assert exact >= total - 1


def test_local_search_n_c_20_against_exhaustive():
    fn = quad_fn(20, 7)
    ex = exhaustive(fn, 20)
    r = local_search(fn, 20)
    assert r.value <= ex.value * (1 + 1e-9)
    assert r.evaluations < 20_000


def test_sequential_is_a_descent():
    fn = ta_fn(7, 3)
    r = sequential(fn, 7)
    assert r.evaluations == 8
    assert r.value <= fn(np.zeros((1, 7), np.uint8))[0]
    r2 = sequential(fn, 7, sweeps=5)
    assert r2.value <= r.value


@pytest.mark.parametrize("search", [exhaustive, sequential, local_search])
def test_out_of_service_dcs_stay_off(search):
    n_c = 8
    fn = ta_fn(n_c, 11)
    free = np.ones(n_c, bool)
    free[[1, 4, 6]] = False
    r = search(fn, n_c, free)
    assert not r.q[~free].any()
    if search is not sequential:
        q, v = brute(fn, n_c, free)
        assert r.value == pytest.approx(v)
    r = search(fn, n_c, np.zeros(n_c, bool))
    assert not r.q.any()
