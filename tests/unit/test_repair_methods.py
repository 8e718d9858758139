"""Repair methods: one interface, selectable by name; minimal-error and DNN beat statistical."""

from __future__ import annotations

import numpy as np
import pytest

from tac.pmu import PmuFleet
from tac.pmu.synthetic import SyntheticGrid
from tac.repair import (
    History,
    MinimalErrorConfig,
    MinimalErrorRepair,
    Quality,
    StatisticalRepair,
    Supervisor,
    SupervisorConfig,
    make_method,
)
from tac.repair.bench import repair_errors, run_synthetic


def _run(method: str, seconds: float = 15.0, drop: float = 0.2, **kw):
    grid = SyntheticGrid(8, 2, seed=2)
    cfgs = grid.pmu_configs(
        fps=60, drop_prob=drop, latency={"kind": "uniform", "low": 0.005, "high": 0.06}
    )
    sup = Supervisor(SupervisorConfig.for_pmus(cfgs, fps=60, lag=0.1, method=method, **kw))
    frames, _ = run_synthetic(grid, sup, PmuFleet(cfgs), seconds)
    return grid, sup, frames


def test_statistical_median_and_mean_of_recent_history():
    h = History(2, 10)
    for i, v in enumerate([1.0, 2.0, 10.0, np.nan]):
        h.append(i, np.array([v, 5.0]))
    med = StatisticalRepair(h, make_method("statistical", h).cfg.model_copy(update={"window": 4}))
    assert med.estimate(np.array([np.nan, 5.0]), np.array([0]))[0] == 2.0
    mean = StatisticalRepair(h, med.cfg.model_copy(update={"statistic": "mean"}))
    assert mean.estimate(np.array([np.nan, 5.0]), np.array([0]))[0] == pytest.approx(13 / 3)
    last = StatisticalRepair(h, med.cfg.model_copy(update={"window": 1}))
    assert last.estimate(np.array([np.nan, 5.0]), np.array([0]))[0] == 10.0  # last ever seen


def test_minimal_error_is_the_conditional_mean_on_gaussian_data():
    rng = np.random.default_rng(0)
    n = 20
    load = rng.normal(size=(n, 3))

    def draw(k):
        return rng.normal(size=(k, 3)) @ load.T + 0.1 * rng.normal(size=(k, n)) + 5.0

    h = History(n, 2000)
    me = MinimalErrorRepair(
        h, MinimalErrorConfig(window=3000, refit_every=100, min_history=100, baseline=0)
    )
    for i, x in enumerate(draw(1500)):
        x[rng.random(n) < 0.2] = np.nan  # history itself has 20 % gaps
        h.append(i, x)
        me.on_frame()
    err = []
    for x in draw(300):
        miss = np.flatnonzero(rng.random(n) < 0.2)
        xx = x.copy()
        xx[miss] = np.nan
        err.append(me.estimate(xx, miss) - x[miss])
    rmse = np.sqrt(np.mean(np.concatenate(err) ** 2))
    assert rmse < 0.13  # the noise floor is 0.1


def test_minimal_error_beats_statistical_on_correlated_channels():
    grid, sup_me, fr_me = _run("minimal-error")
    _, sup_st, fr_st = _run("statistical")
    e_me = repair_errors(fr_me[120:], grid, sup_me)[Quality.REPAIRED_MINIMAL_ERROR]
    e_st = repair_errors(fr_st[120:], grid, sup_st)[Quality.REPAIRED_STATISTICAL]
    assert e_me < 0.5 * e_st
    assert sup_me.method.refits > 5


def test_dnn_trains_online_and_beats_statistical():
    grid, sup, frames = _run(
        "dnn", seconds=10.0, dnn={"hidden": 64, "min_history": 120, "warmup_steps": 200}
    )
    dnn = sup.method
    assert dnn.trained and dnn.steps_done > 200
    q = np.array([f.quality for f in frames])
    assert (q == Quality.REPAIRED_DNN).sum() > 0
    # before it is trained, the statistical fallback fills the gaps
    early = q[30:100]
    assert (early == Quality.REPAIRED_STATISTICAL).sum() > 0 and not (early == 4).any()
    _, sup_st, fr_st = _run("statistical", seconds=10.0)
    e_dnn = repair_errors(frames[300:], grid, sup)[Quality.REPAIRED_DNN]
    e_st = repair_errors(fr_st[300:], grid, sup_st)[Quality.REPAIRED_STATISTICAL]
    assert e_dnn < 0.7 * e_st
    assert all(f.complete for f in frames[60:])


def test_method_none_leaves_gaps_missing():
    _, sup, frames = _run("none", seconds=2.0)
    q = np.array([f.quality for f in frames])
    assert (q == Quality.MISSING).sum() > 0
    assert not np.isin(q, [2, 3, 4]).any()


def test_make_method_by_name():
    h = History(3, 10)
    assert make_method("statistical", h).name == "statistical"
    assert make_method("minimal-error", h).flag == Quality.REPAIRED_MINIMAL_ERROR
    assert make_method("none", h) is None
    with pytest.raises(ValueError, match="unknown repair method 'x'"):
        make_method("x", h)


def _fault_run(method: str, with_history: bool):
    kw = {"seed": 3, "ambient": 0.05}
    grid = SyntheticGrid(8, 2, fault_at=6.0, fault_seed=1, **kw)
    cfgs = grid.pmu_configs(fps=60, drop_prob=0.2, noise={"frequency": 1e-4, "p": 0.1})
    sup = Supervisor(SupervisorConfig.for_pmus(cfgs, fps=60, method=method))
    if with_history:  # a different fault from the training set, same grid
        old = SyntheticGrid(8, 2, fault_at=1.0, fault_seed=7, **kw)
        sup.load_history(
            np.array([old.values(k / 60).reshape(-1) for k in range(600)]), channels=sup.channels
        )
    frames, _ = run_synthetic(grid, sup, PmuFleet(cfgs), 7.0)
    post = [f for f in frames if 6.0 <= f.time < 7.0]
    return repair_errors(post, grid, sup)


def test_historical_data_lets_minimal_error_repair_a_fault_transient():
    e_st = _fault_run("statistical", False)[Quality.REPAIRED_STATISTICAL]
    e_online = _fault_run("minimal-error", False)[Quality.REPAIRED_MINIMAL_ERROR]
    e_hist = _fault_run("minimal-error", True)[Quality.REPAIRED_MINIMAL_ERROR]
    assert e_hist < 0.2 * e_st
    assert e_hist < 0.2 * e_online  # online history alone has never seen a swing
