"""The coordinator's numpy fast path against the torch reference: same decisions, same values."""

import sys

import numpy as np
import pytest
import torch
from torch import nn

from tac.combos import all_combos
from tac.coordinate import Coordinator
from tac.coordinate.bench import synthetic_like
from tac.learn.artifact import TAModel, load_model
from tac.learn.models import EnsembleNet, MLPNet, StructuredNet
from tac.learn.scaling import Scaler, TargetScaler

torch.set_num_threads(1)
F, NC = 9, 6


def _model(net, n_c=NC, seed=0) -> TAModel:
    r = np.random.default_rng(seed)
    return TAModel(
        net=net.eval(),
        scaler=Scaler(r.normal(0, 50, F), r.uniform(0.5, 20, F)),
        target=TargetScaler(mu=-0.7, sigma=0.65, lo=-5.5, hi=5.5),
        case_id="t",
        case_hash="t",
        dc_ids=[f"dc{i}" for i in range(n_c)],
        feature_names=[f"f{i}" for i in range(F)],
        model_id="t",
    )


def _nets():
    torch.manual_seed(3)

    def st(**kw):
        return StructuredNet(
            F, NC, **{"width": 16, "enc_hidden": [24, 20], "combo_hidden": [12], **kw}
        )

    return {
        "mlp": MLPNet(F, NC, [32, 16], act="silu"),
        "mlp_relu": MLPNet(F, NC, [24], act="relu"),
        "structured": st(),
        "structured_head_gelu": st(head_hidden=[8], act="gelu"),
        "structured_tanh": st(act="tanh", enc_hidden=[]),
        "ensemble": EnsembleNet([st() for _ in range(3)]),
        "ensemble_mixed": EnsembleNet(
            [st(), st(width=8), st(head_hidden=[6]), MLPNet(F, NC, [16, 8]), st()]
        ),
    }


NETS = _nets()


def reference(model: TAModel, y0: np.ndarray, mask: np.ndarray):
    """Pure torch: the net's forward over all combinations, out-of-service ones +inf, argmin."""
    with torch.inference_mode():
        x = torch.as_tensor(np.asarray(y0, np.float32)[None])
        mean = torch.as_tensor(model.scaler.mean, dtype=torch.float32)
        inv = torch.as_tensor(1.0 / model.scaler.std, dtype=torch.float32)
        c = torch.as_tensor(all_combos(model.n_c), dtype=torch.float32)
        t = model.net((x - mean) * inv, c)[0]
        valid = torch.as_tensor((all_combos(model.n_c)[:, ~mask] == 0).all(1))
        t = t.masked_fill(~valid, float("inf"))
        k = int(torch.argmin(t))
    return k, t.numpy().astype(float), valid.numpy()


def _masks(n_c, n, rng):
    out = [np.ones(n_c, bool), np.zeros(n_c, bool)]
    out += [rng.random(n_c) < 0.75 for _ in range(n)]
    return out


@pytest.mark.parametrize("name", sorted(NETS))
def test_fast_exhaustive_equals_torch_reference(name):
    m = _model(NETS[name])
    c = Coordinator(m)
    assert c.fast is not None  # the numpy path is the one under test
    rng = np.random.default_rng(7)
    n = 0
    for mask in _masks(NC, 12, rng):
        for _ in range(6):
            y0 = m.scaler.mean + m.scaler.std * rng.standard_normal(F) * rng.choice([0.5, 1, 3])
            k, t, valid = reference(m, y0, mask)
            d = c.decide(y0, mask)
            n += 1
            assert d.code == k and d.method == "exhaustive"
            assert np.all(d.q[~mask] == 0) and d.q.dtype == np.uint8
            assert d.evaluations == int(valid.sum())
            S = m.target.to_S(t)
            assert np.array_equal(np.isnan(d.S_hat_all), ~valid)
            assert np.allclose(d.S_hat_all[valid], S[valid], rtol=2e-5, atol=0)
            assert d.S_hat_chosen == pytest.approx(S[k], rel=2e-5)
            assert d.S_hat_all_off == pytest.approx(S[0], rel=2e-5)
            assert d.excluded == [i for i, v in zip(m.dc_ids, mask, strict=True) if not v]
    assert c.near_ties < n / 4  # nearly all of them were decided on the numpy path


def test_shipped_model_fast_equals_reference():
    m = load_model("models/wecc179/default")
    c = Coordinator(m)
    assert c.fast is not None and c._E.shape == (128, 5 * 65)
    rng = np.random.default_rng(11)
    for mask in _masks(m.n_c, 6, rng):
        for _ in range(25):
            y0 = m.scaler.mean + m.scaler.std * rng.standard_normal(m.n_features)
            k, t, _ = reference(m, y0, mask)
            d = c.decide(y0, mask)
            assert d.code == k
            assert d.S_hat_chosen == pytest.approx(float(m.target.to_S(t[k])), rel=2e-5)
    assert c.tie_tol < 1e-4  # the measured float32 difference is tiny


@pytest.mark.parametrize("tol", [0.0, 1e9])
def test_near_tie_guard_both_ways(tol):
    """tol=0: never hands over (still the reference's argmin on these y0); tol=1e9: always
    hands over to the torch path, which gives the same decisions."""
    m = _model(NETS["ensemble"])
    c = Coordinator(m)
    c.tie_tol = tol
    rng = np.random.default_rng(5)
    for i in range(30):
        mask = rng.random(NC) < 0.8
        y0 = m.scaler.mean + m.scaler.std * rng.standard_normal(F)
        k, t, _ = reference(m, y0, mask)
        d = c.decide(y0, mask)
        assert d.code == k
        assert c.near_ties == (i + 1 if tol else 0)


def test_exact_ties_pick_the_reference_combination():
    """A DC with no effect (its tower input weights zero): every pair k, k^1 ties exactly; the
    decision is the reference's (the lower code)."""
    net = StructuredNet(F, NC, width=16, enc_hidden=[24], combo_hidden=[12])
    with torch.no_grad():
        net.tower[0].weight[:, 0] = 0
    m = _model(net)
    c = Coordinator(m)
    rng = np.random.default_rng(1)
    for _ in range(20):
        y0 = m.scaler.mean + m.scaler.std * rng.standard_normal(F)
        k, t, _ = reference(m, y0, np.ones(NC, bool))
        assert t[k] == t[k ^ 1]
        d = c.decide(y0)
        assert d.code == k and d.q[0] == 0


def test_decisions_do_not_share_buffers():
    m = _model(NETS["structured"])
    c = Coordinator(m)
    rng = np.random.default_rng(2)
    y1, y2 = (m.scaler.mean + m.scaler.std * rng.standard_normal(F) for _ in range(2))
    d1 = c.decide(y1)
    S1, q1 = d1.S_hat_all.copy(), d1.q.copy()
    d2 = c.decide(y2)
    assert not np.shares_memory(d1.S_hat_all, d2.S_hat_all)
    assert np.array_equal(d1.S_hat_all, S1) and np.array_equal(d1.q, q1)
    d2.q[:] = 1  # a caller writing into its decision changes nothing for the next one
    assert np.array_equal(c.decide(y1).q, q1)


@pytest.mark.parametrize("method", ["sequential", "local"])
def test_fast_search_methods_equal_torch_path(method):
    m = _model(NETS["ensemble_mixed"])
    fast, slow = Coordinator(m), Coordinator(m, fast=False)
    assert fast.fast is not None and slow.fast is None
    rng = np.random.default_rng(4)
    for _ in range(8):
        mask = rng.random(NC) < 0.8
        y0 = m.scaler.mean + m.scaler.std * rng.standard_normal(F)
        a, b = fast.decide(y0, mask, method), slow.decide(y0, mask, method)
        assert np.array_equal(a.q, b.q) and a.evaluations == b.evaluations
        assert a.S_hat_chosen == pytest.approx(b.S_hat_chosen, rel=2e-5)
        assert a.S_hat_all_off == pytest.approx(b.S_hat_all_off, rel=2e-5)


def test_table_and_towers_score_alike():
    """Without the pre-computed table (n_c > max_exhaustive) the numpy towers give the same
    local-search decision as the table lookups."""
    m = synthetic_like(_model(NETS["ensemble_mixed"]), 11)
    a, b = Coordinator(m, max_exhaustive=16), Coordinator(m, max_exhaustive=8)
    assert a._E is not None and b._E is None
    rng = np.random.default_rng(8)
    for _ in range(4):
        y0 = m.scaler.mean + m.scaler.std * rng.standard_normal(F)
        da, db = a.decide(y0, method="local"), b.decide(y0)
        assert db.method == "local" and np.array_equal(da.q, db.q)
        assert da.S_hat_chosen == pytest.approx(db.S_hat_chosen, rel=2e-5)
        ex = a.decide(y0, method="exhaustive")
        assert da.S_hat_chosen >= ex.S_hat_chosen * (1 - 2e-5)  # exhaustive is the minimum


def test_n_c_20_returns_a_valid_combination():
    m = synthetic_like(load_model("models/wecc179/default"), 20)
    c = Coordinator(m)
    assert c._E is None  # no 2^20 table by default: local search through the numpy towers
    rng = np.random.default_rng(9)
    for _ in range(3):
        mask = rng.random(20) < 0.8
        y0 = m.scaler.mean + m.scaler.std * rng.standard_normal(m.n_features)
        d = c.decide(y0, mask)
        assert d.method == "local" and d.S_hat_all is None
        assert d.q.shape == (20,) and d.q.dtype == np.uint8 and set(np.unique(d.q)) <= {0, 1}
        assert np.all(d.q[~mask] == 0)
        assert 0 < d.evaluations < 2**20
        assert d.S_hat_chosen <= d.S_hat_all_off * (1 + 1e-6)
        S_q = m.predict_S(y0, d.q[None])[0, 0]  # the reported estimate is the model's for q
        assert d.S_hat_chosen == pytest.approx(S_q, rel=1e-4)


def test_unsupported_net_keeps_the_torch_path():
    net = StructuredNet(F, NC, width=8, enc_hidden=[12], combo_hidden=[8])
    net.encoder[1] = nn.ELU()
    m = _model(net)
    c = Coordinator(m)
    assert c.fast is None
    y0 = m.scaler.mean
    k, _, _ = reference(m, y0, np.ones(NC, bool))
    assert c.decide(y0).code == k


def test_search_memo_is_per_decision(monkeypatch):
    """The search's values by code are kept for one decision only: a coordinator that decided
    other y0 before gives the decision of a fresh one, and the same as without the memo."""
    dm = sys.modules[Coordinator.__module__]  # tac.coordinate.decide (the name is the function)
    m = synthetic_like(_model(NETS["ensemble_mixed"]), 12)
    used = Coordinator(m, max_exhaustive=8)
    rng = np.random.default_rng(12)
    ys = [m.scaler.mean + m.scaler.std * rng.standard_normal(F) for _ in range(5)]
    for y in ys[:-1]:
        used.decide(y)
    d = used.decide(ys[-1])
    fresh = Coordinator(m, max_exhaustive=8).decide(ys[-1])
    monkeypatch.setattr(dm, "MEMO_MAX_NC", 0)
    plain = Coordinator(m, max_exhaustive=8).decide(ys[-1])
    for other in (fresh, plain):
        assert np.array_equal(d.q, other.q) and d.evaluations == other.evaluations
        assert d.S_hat_chosen == pytest.approx(other.S_hat_chosen, rel=2e-5)
    with torch.inference_mode():  # the reported value is the model's for the chosen q
        x = torch.as_tensor(((ys[-1] - m.scaler.mean) / m.scaler.std)[None], dtype=torch.float32)
        t = m.net(x, torch.as_tensor(d.q[None], dtype=torch.float32))[0, 0].item()
    assert d.S_hat_chosen == pytest.approx(float(m.target.to_S(t)), rel=2e-5)
