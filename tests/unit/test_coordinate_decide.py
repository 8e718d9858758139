"""The coordinator's decide(): exhaustive argmin over a model, masking, methods, latency."""

import time

import numpy as np
import pytest
import torch

from tac.combos import all_combos
from tac.coordinate import Coordinator, decide
from tac.coordinate.bench import synthetic_like, time_decisions
from tac.errors import ConfigError
from tac.learn import EventTable, TrainConfig, fit
from tac.learn.synthetic import SyntheticSystem

torch.set_num_threads(1)


@pytest.fixture(scope="module")
def model_and_table(tmp_path_factory):
    root = tmp_path_factory.mktemp("syn6")
    table = EventTable.from_dataset(SyntheticSystem(n_c=6, seed=2).make_dataset(root, n_oc=2))
    m = fit(
        table,
        [TrainConfig(epochs=10, width=32, enc_hidden=[32], head_hidden=[16])],
        folds=1,
        progress=False,
    )
    return m, table


def test_exhaustive_decision_is_argmin_of_model(model_and_table):
    m, t = model_and_table
    y0 = t.y0[3]
    d = decide(m, y0)
    S = m.predict_S(y0, all_combos(6))[0]
    assert d.code == int(np.argmin(S))
    assert d.S_hat_chosen == pytest.approx(S.min(), rel=1e-5)
    assert d.S_hat_all_off == pytest.approx(S[0], rel=1e-5)
    assert np.allclose(d.S_hat_all, S, rtol=1e-5)
    assert d.excluded == [] and d.q.dtype == np.uint8 and d.dc_ids == m.dc_ids
    assert d.inference_ms > 0 and d.method == "exhaustive"
    assert decide(m, y0).code == d.code  # cached coordinator


def test_out_of_service_forced_off(model_and_table):
    m, t = model_and_table
    y0 = t.y0[5]
    S = m.predict_S(y0, all_combos(6))[0]
    full = decide(m, y0)
    on = np.nonzero(full.q)[0]
    out = int(on[0]) if len(on) else 0
    mask = np.ones(6, bool)
    mask[out] = False
    d = decide(m, y0, mask)
    assert d.q[out] == 0 and d.excluded == [m.dc_ids[out]]
    valid = all_combos(6)[:, out] == 0
    assert d.S_hat_chosen == pytest.approx(S[valid].min(), rel=1e-5)
    assert np.isnan(d.S_hat_all[~valid]).all() and np.isfinite(d.S_hat_all[valid]).all()
    d2 = decide(m, y0, {m.dc_ids[out]: False})
    assert np.array_equal(d2.q, d.q)
    for method in ("sequential", "local"):
        dm = decide(m, y0, mask, method=method)
        assert dm.q[out] == 0 and dm.excluded == [m.dc_ids[out]]
    assert decide(m, y0, mask, method="local").S_hat_chosen == pytest.approx(
        d.S_hat_chosen, rel=1e-5
    )


def test_bad_inputs(model_and_table):
    m, t = model_and_table
    with pytest.raises(ConfigError, match="features"):
        decide(m, t.y0[0][:-1])
    with pytest.raises(ConfigError, match="entries"):
        decide(m, t.y0[0], [True, False])
    with pytest.raises(ConfigError, match="unknown DCs"):
        decide(m, t.y0[0], {"nope": False})
    with pytest.raises(ConfigError, match="method"):
        Coordinator(m, method="magic")


def test_large_n_c_local_vs_exhaustive(model_and_table):
    m, t = model_and_table
    big = synthetic_like(m, 14)
    c = Coordinator(big)
    for y in t.y0[:3]:
        ex = c.decide(y, method="exhaustive")
        lo = c.decide(y, method="local")
        assert lo.S_hat_chosen <= ex.S_hat_chosen * (1 + 1e-5)
        assert lo.evaluations < 2**14
    c20 = Coordinator(synthetic_like(m, 20), max_exhaustive=16)
    d = c20.decide(t.y0[0])
    assert d.method == "local" and d.S_hat_all is None and d.q.shape == (20,)


def test_latency_128_combos(model_and_table):
    m, t = model_and_table
    c = Coordinator(synthetic_like(m, 7))
    r = time_decisions(c, t.y0, 300)
    assert r["evaluations"] == 128
    assert r["p50_ms"] < 5.0  # generous: shared CI machines; the benchmark reports the real figure
    t0 = time.perf_counter()
    c.decide(t.y0[0])
    assert time.perf_counter() - t0 < 0.5
