"""Delay-aware surrogates: data sets of several switching times -> S(y0, tau, gamma), the
coordinator asking for the delay it expects, and the switching-delay estimate of the node."""

from __future__ import annotations

import numpy as np
import pytest

from tac.coordinate import Coordinator
from tac.data.dataset import Dataset
from tac.errors import ArtifactError, ConfigError
from tac.learn import TrainConfig, evaluate_model, fit
from tac.learn.artifact import load_model, save_model
from tac.learn.data import DELAY_FEATURE, EventTable, load_table
from tac.learn.synthetic import SyntheticSystem
from tac.learn.training import predict_table
from tac.runtime.switch_delay import SwitchDelay

SYS = SyntheticSystem(n_c=3, seed=3)


def _late_harm(root, t_switch: float, harm: float) -> Dataset:
    """The synthetic set switched at ``t_switch``, with DC1 multiplying S by 1 + harm (a DC that
    hurts when it comes in late): the best combination depends on the delay."""
    ds = SYS.make_dataset(root, n_oc=4, seed=11, t_switch=t_switch)
    for ev in ds.events():
        ev.S = ev.S * (1 + harm * ev.combos[:, 0])
        ds.write_event(ev)
    return ds


@pytest.fixture(scope="module")
def sets(tmp_path_factory):
    root = tmp_path_factory.mktemp("delay")
    return [str(_late_harm(root / "early", 2.25, 0.0).root),
            str(_late_harm(root / "late", 4.05, 3.0).root)]


def test_a_delay_table_has_one_row_per_event_and_delay(sets):
    one = EventTable.from_dataset(sets[0])
    t = load_table(sets)
    assert t.n_events == 2 * one.n_events
    assert t.feature_names == one.feature_names + [DELAY_FEATURE]
    assert sorted(set(t.delays.tolist())) == [0.2, 2.0]
    assert np.array_equal(t.y0[: one.n_events, :-1], one.y0)  # same events, same y0
    assert t.event_ids[0].endswith("@tau0.2") and t.ocs[:3] == one.ocs[:3]
    assert t.subset([0, one.n_events]).delays.tolist() == [0.2, 2.0]
    assert load_table(sets[0]).delays is None  # one set: a plain table


def test_a_delay_table_refuses_other_plants_and_repeated_delays(sets, tmp_path):
    other = SyntheticSystem(n_c=3, seed=4).make_dataset(tmp_path / "o", n_oc=1, t_switch=3.0)
    with pytest.raises(ArtifactError, match="only t_switch may differ"):
        load_table([sets[0], str(other.root)])
    with pytest.raises(ArtifactError, match="same switching delay 0.2"):
        load_table([sets[0], sets[0]])


@pytest.fixture(scope="module")
def aware(sets):
    cfg = TrainConfig(arch="structured", width=16, enc_hidden=[32], combo_hidden=[16],
                      epochs=50, batch_size=8, lr=1e-2)
    return fit(load_table(sets), [cfg], folds=1, progress=False)


def test_the_delay_aware_model_learns_that_a_late_dc_hurts(aware, sets, tmp_path):
    assert aware.delay_aware and aware.switch_delays == [0.2, 2.0]
    assert aware.y0_names == EventTable.from_dataset(sets[0]).feature_names
    path = save_model(aware, tmp_path / "m")
    m = load_model(path, feature_names=aware.y0_names)  # the measured features are checked
    co = Coordinator(m, threads=1)
    assert co.default_delay == pytest.approx(1.1)
    early, late = EventTable.from_dataset(sets[0]), EventTable.from_dataset(sets[1])
    on_early = [co.decide(y, delay=0.2).q[0] for y in early.y0]
    on_late = [co.decide(y, delay=2.0).q[0] for y in late.y0]
    assert np.mean(on_late) < 0.2 < np.mean(on_early)  # DC1 is left off when it would be late
    d = co.decide(early.y0[0], delay=50.0)  # outside the training delays: clipped
    assert d.extra["delay_s"] == 2.0
    with pytest.raises(ConfigError, match="not a finite number"):
        co.decide(early.y0[0], delay=float("nan"))
    _, s, _ = evaluate_model(m, load_table(sets))
    assert s["mean_top1"] > 0.5
    from tac.coordinate.bench import random_y0, synthetic_like  # `tac bench decide` on it

    y = random_y0(m, 3)
    assert y.shape == (3, len(m.y0_names))
    wide = Coordinator(synthetic_like(m, 5), threads=1)
    assert wide.decide(y[0]).extra["delay_s"] == pytest.approx(1.1)


def test_a_delay_blind_model_gives_one_pick_at_every_delay(sets):
    cfg = TrainConfig(arch="structured", width=8, enc_hidden=[8], combo_hidden=[8], epochs=3)
    blind = fit(EventTable.from_dataset(sets[0]), [cfg], folds=1, progress=False)
    assert not blind.delay_aware and blind.switch_delays == [0.2]
    t = load_table(sets)
    S_hat = predict_table(blind, t)  # the delay column is not given to it
    n = t.n_events // 2
    assert np.allclose(S_hat[:n], S_hat[n:])
    co = Coordinator(blind, threads=1)
    assert co.decide(t.y0[0, :-1], delay=2.0).code == co.decide(t.y0[0, :-1]).code


def test_switch_delay_measured_and_configured():
    m = SwitchDelay.parse("measured")
    assert m.expected(0.17, ["a", "b"]) == pytest.approx(0.17)  # no agent heard yet
    assert not m.measured_any(["a", "b"])
    m.heard("a", 1.0)
    assert m.measured_any(["a", "b"]) and not m.measured_any(["b"])
    m.heard("b", float("nan"))  # ignored
    assert m.expected(0.17, ["a", "b"]) == pytest.approx(1.17)
    assert m.expected(0.17, ["b"]) == pytest.approx(0.17)  # a is out of service
    assert SwitchDelay.parse("0.8").expected(0.17, ["a"]) == pytest.approx(0.97)
    for bad in ("soon", "-1", "inf"):
        with pytest.raises(ConfigError, match="expected_latency"):
            SwitchDelay.parse(bad)
