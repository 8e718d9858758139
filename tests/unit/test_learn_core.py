"""Features, splits, metrics and the dataset view of tac.learn (fast, synthetic data)."""

import numpy as np
import pytest
import torch

from tac.combos import all_combos, combo_codes
from tac.errors import ConfigError
from tac.learn import EventTable, Scaler, TargetScaler, event_metrics, group_kfold, make_split
from tac.learn.synthetic import SyntheticSystem

torch.set_num_threads(1)


@pytest.fixture(scope="module")
def table(tmp_path_factory):
    root = tmp_path_factory.mktemp("syn4")
    return EventTable.from_dataset(SyntheticSystem(n_c=4).make_dataset(root, n_oc=4))


def test_table_shape_and_combos(table):
    assert table.n_events == 4 * 11
    assert table.combos.shape == (16, 4)
    assert table.S.shape == (44, 16) and table.mask.all()
    assert np.array_equal(combo_codes(table.combos), np.arange(16))
    assert np.array_equal(all_combos(3)[5], [1, 0, 1])
    assert table.combo_index(np.zeros(4)) == 0 and table.combo_index(np.ones(4)) == 15
    assert table.y0.shape[1] == len(table.feature_names)


def test_splits_are_by_event(table):
    s = make_split(table, "faults:57,85")
    assert {table.faults[i] for i in s.test} == {"57", "85"}
    assert not {table.faults[i] for i in s.train} & {"57", "85"}
    s = make_split(table, "ocs:OC02")
    assert {table.ocs[i] for i in s.test} == {"OC02"}
    s = make_split(table, "faults:57;ocs:OC01")
    tr = set(s.train.tolist())
    assert all(table.faults[i] != "57" and table.ocs[i] != "OC01" for i in tr)
    assert len(s.train) + len(s.test) == table.n_events
    s = make_split(table, "corridor")
    assert {table.faults[i] for i in s.train} == {"13", "7"}
    assert {table.faults[i] for i in s.test} == {"28", "27", "6"}
    s = make_split(table, "random:0.25", seed=3)
    assert len(set(s.train) & set(s.test)) == 0 and len(s.test) == 11
    with pytest.raises(ConfigError, match="not in the dataset"):
        make_split(table, "faults:999")
    with pytest.raises(ConfigError, match="unknown part"):
        make_split(table, "bogus:1")


def test_group_kfold_keeps_groups_together(table):
    folds = group_kfold(table.faults, 3, seed=0)
    seen = set()
    for tr, va in folds:
        vf = {table.faults[i] for i in va}
        assert not vf & {table.faults[i] for i in tr}
        seen |= set(va.tolist())
    assert seen == set(range(table.n_events))


def test_scaler_fitted_on_train_only(table):
    s = make_split(table, "faults:57,85")
    sc = Scaler.fit(table.subset(s.train).y0)
    assert np.allclose(sc.transform(table.y0[s.train]).mean(0), 0, atol=1e-9)
    assert not np.allclose(sc.mean, table.y0.mean(0))
    const = Scaler.fit(np.ones((5, 2)))
    assert np.all(const.std == 1.0)
    tg = TargetScaler.fit(table.S, table.mask)
    assert np.allclose(tg.to_S(tg.to_t(table.S)), table.S)


def test_event_metrics():
    S = np.array([1.0, 2.0, 3.0, 4.0])
    m = np.ones(4, bool)
    r = event_metrics(S, S * 1.1, m, i_none=0, i_fixed=3)
    assert r["spearman"] == pytest.approx(1) and r["kendall"] == pytest.approx(1)
    assert r["top1"] == 1 and r["regret"] == 0 and r["mape"] == pytest.approx(0.1)
    assert r["red_vs_none"] == 0 and r["red_vs_fixed"] == pytest.approx(0.75)
    r = event_metrics(S, S[::-1].copy(), m, i_none=0, i_fixed=3)
    assert r["spearman"] == pytest.approx(-1) and r["regret"] == pytest.approx(3.0)
    assert r["beats_fixed"] == 1.0
    r = event_metrics(S, S, np.array([False, True, True, True]))
    assert r["regret"] == 0 and np.isnan(r["red_vs_none"])


def test_failed_samples_are_masked(tmp_path):
    from tac.data.dataset import Dataset

    ds = SyntheticSystem(n_c=3).make_dataset(tmp_path / "d", n_oc=1, faults=("13", "7", "6"))
    ev = ds.read_event(ds.event_ids()[0])
    ev.ok[[2, 5]] = False
    ev.S[[2, 5]] = np.nan
    ev.reasons = ["" if ok else "diverged" for ok in ev.ok]
    ds.write_event(ev)
    ev2 = ds.read_event(ds.event_ids()[1])
    ev2.ok[:] = False
    ev2.ok[0] = True
    ev2.S[1:] = np.nan
    ds.write_event(ev2)
    t = EventTable.from_dataset(Dataset.open(tmp_path / "d"))
    assert t.n_events == 2  # the event with one valid sample is dropped
    assert t.mask.sum() == 8 + 6 and np.isnan(t.S[~t.mask]).all()
    r = event_metrics(t.S[0], t.S[0], t.mask[0])
    assert r["regret"] == 0 and r["spearman"] == pytest.approx(1)
