"""Training on the PMU model's y0 (tac.learn.augment): draws from the angles a data set keeps,
the same model `tac validate features` scores on; refused, with the reason, on a data set
without angles."""

from __future__ import annotations

import numpy as np
import pytest

from tac.errors import ConfigError
from tac.grid.features import PmuNoise, y02_from_reports
from tac.learn.augment import PmuAugmenter
from tac.learn.data import EventTable


@pytest.fixture(scope="module")
def table(tmp_path_factory):
    from tac.data.generate import generate
    from tac.grid.case import load_case

    case = load_case("kundur")
    out = tmp_path_factory.mktemp("aug") / "ds"
    generate(case, str(out), [case.oc("OC2")], [8, 9], t_end=4.0, progress=False,
             engine="batch")
    return EventTable.from_dataset(out)


def test_the_unshifted_clean_span_is_the_data_sets_y02(table):
    aug = PmuAugmenter(table, PmuNoise(jitter_reports=1))
    n01 = len(table.meta.tie_lines)
    assert aug.reports.shape[:2] == (table.n_events, 3)
    for e in range(table.n_events):
        r = aug.reports[e, 1]  # shift 0
        np.testing.assert_allclose(y02_from_reports(r[:, :-1], r[:, -1]), table.y0[e, n01:],
                                   rtol=1e-12)


def test_draws_carry_the_pmu_noise_and_the_span_jitter(table):
    rng = np.random.default_rng(0)
    n01 = len(table.meta.tie_lines)
    idx = np.zeros(4000, int)
    quiet = PmuAugmenter(table, PmuNoise(frequency_hz=0.0, flow_mw=0.0, jitter_reports=0), 0.0)
    np.testing.assert_allclose(quiet.sample(idx[:5], rng), table.y0[idx[:5]], rtol=1e-12)
    sigma = 0.001
    noisy = PmuAugmenter(table, PmuNoise(frequency_hz=sigma, flow_mw=0.0, jitter_reports=0), 0.0)
    d = noisy.sample(idx, rng)[:, n01:] - table.y0[0, n01:]
    # six reports averaged, generator and reference noise independent: var = 2 sigma^2 / 6
    assert d.std(axis=0) == pytest.approx(np.full(d.shape[1], sigma / np.sqrt(3)), rel=0.1)
    jit = PmuAugmenter(table, PmuNoise(frequency_hz=0.0, flow_mw=0.0, jitter_reports=1), 0.0)
    y = jit.sample(idx[:300], rng)[:, n01:]
    distinct = {tuple(np.round(v, 12)) for v in y}
    assert len(distinct) == 3  # the span seen one report early, on time, one late
    half = PmuAugmenter(table, PmuNoise(frequency_hz=sigma, jitter_reports=1), clean=0.5)
    same = np.all(half.sample(idx, rng) == table.y0[0], axis=1).mean()
    assert 0.45 < same < 0.55


def test_a_data_set_without_angles_is_refused_with_the_reason(table):
    bare = table.subset(np.arange(table.n_events))
    bare.angles = [None] * bare.n_events
    with pytest.raises(ConfigError, match="keep no bus angles.*regenerate"):
        PmuAugmenter(bare, PmuNoise())


def test_training_with_augmentation_runs_and_records_it(table):
    from tac.learn.training import TrainConfig, as_model, train_net

    cfg = TrainConfig(epochs=3, width=16, enc_hidden=[16], combo_hidden=[16], head_hidden=[],
                      augment="pmu", batch_size=1)
    net, sc, tg, hist = train_net(table, cfg, progress=False)
    assert len(hist) == 3 and np.isfinite(hist).all()
    assert "aug=pmu" in cfg.label()
    m = as_model(net, sc, tg, table, {"config": cfg.model_dump()})
    assert m.info["config"]["augment"] == "pmu"


def test_cv_scores_folds_on_the_pmu_model_too(table):
    from tac.learn.training import SELECT, TrainConfig, cross_validate

    cfgs = [TrainConfig(epochs=2, width=8, enc_hidden=[8], combo_hidden=[8], head_hidden=[],
                        augment=a, batch_size=1) for a in ("none", "pmu")]
    best, res = cross_validate(table, cfgs, folds=2, group_by="event", progress=False,
                               val_pmu=True)
    assert best in cfgs and len(res) == 2
    for r in res:
        both = 0.5 * (SELECT["combined"](r["val"]) + SELECT["combined"](r["val_pmu"]))
        assert r["score"] == pytest.approx(both)
