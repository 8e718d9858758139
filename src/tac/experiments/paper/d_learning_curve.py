"""d. Test MAPE against the number of training OCs (tac.learn.studies.learning_curve)."""

from __future__ import annotations

import numpy as np

from tac.errors import ArtifactError, ConfigError

from .config import ints
from .context import Context, oc_key
from .reference import PAPER

TITLE = "MAPE against the number of training OCs"
FIGURE = "d_learning_curve.png"


def _test_ocs(ctx: Context, ocs: list[str]) -> list[str]:
    """--lc-test-ocs (names, or a count of seeded picks), else a seeded quarter of the OCs."""
    cfg = ctx.cfg
    n = max(1, round(len(ocs) / 4))
    if cfg.lc_test_ocs.strip().isdigit():
        n = int(cfg.lc_test_ocs)
        if not 0 < n < len(ocs):
            raise ConfigError(f"--lc-test-ocs {n}: need 1 to {len(ocs) - 1} of {len(ocs)} OCs")
    elif cfg.lc_test_ocs:
        test_ocs = [v.strip() for v in cfg.lc_test_ocs.split(",") if v.strip()]
        bad = [o for o in test_ocs if o not in ocs]
        if bad:
            raise ConfigError(f"--lc-test-ocs: {bad} not in the dataset ({ocs})")
        return test_ocs
    return sorted(np.random.default_rng(cfg.seed).choice(ocs, n, replace=False).tolist(),
                  key=oc_key)


def _dataset(ctx: Context):
    """--lc-data (a set of sampled OCs on the same plant), else the report's data set."""
    from tac.data.dataset import Dataset

    if not ctx.cfg.lc_data:
        return ctx.ds, str(ctx.cfg.data)
    try:
        ds = Dataset.open(ctx.cfg.lc_data)
    except ArtifactError as exc:
        raise ConfigError(f"--lc-data {ctx.cfg.lc_data}: {exc}") from exc
    if ds.meta.case_hash != ctx.ds.meta.case_hash or ds.meta.features != ctx.ds.meta.features:
        raise ConfigError(f"--lc-data {ctx.cfg.lc_data}: made on another plant or feature "
                          f"definition than --data {ctx.cfg.data} ({ds.meta.case_name}, hash "
                          f"{ds.meta.case_hash[:12]}, {ds.meta.features})")
    return ds, str(ctx.cfg.lc_data)


def run(ctx: Context) -> dict:
    from tac.learn.data import EventTable
    from tac.learn.report import plot_curve
    from tac.learn.studies import learning_curve, retrain_config

    cfg = ctx.cfg
    ds, data = _dataset(ctx)
    table = EventTable.from_dataset(ds)
    ocs = sorted(set(table.ocs), key=oc_key)
    if len(ocs) < 3:
        raise ConfigError(f"{data}: the learning curve needs at least 3 OCs, has {ocs}")
    test_ocs = _test_ocs(ctx, ocs)
    is_test = np.array([o in test_ocs for o in table.ocs])
    train_idx, test_idx = np.nonzero(~is_test)[0], np.nonzero(is_test)[0]
    n_train = len(set(ocs) - set(test_ocs))
    counts = ints(cfg.lc_counts, "--lc-counts") if cfg.lc_counts else \
        sorted(set(list(range(2, n_train + 1, 2)) + [n_train]))
    tc = retrain_config(ctx.model, epochs=cfg.lc_epochs)
    fixed = list(ctx.case.spec.fixed_set) or None
    curve = learning_curve(table, train_idx, test_idx, tc, counts, cfg.seed, fixed, cfg.progress)
    fig = plot_curve(ctx.out, curve)
    (ctx.out / fig).replace(ctx.out / FIGURE)
    return {"data": data, "test_ocs": test_ocs, "n_train_ocs": n_train, "epochs": cfg.lc_epochs,
            "config": tc.label(), "curve": curve, "figures": [FIGURE]}


def render(res: dict, info: dict) -> list[str]:
    L = [f"The shipped model's configuration ({res['config']}) retrained for {res['epochs']} epochs "
         f"on the events of the first n of {res['n_train_ocs']} training OCs (seeded order) of "
         f"`{res.get('data', info['data'])}`; all "
         f"evaluated on the events of the held-out OCs {res['test_ocs']} "
         "(`tac.learn.studies.learning_curve`, as `tac evaluate --learning-curve`).", "",
         "| training OCs | events | MAPE | Spearman | top-1 | regret |", "|---:|---:|---:|---:|---:|---:|"]
    for c in res["curve"]:
        L.append(f"| {c['n_ocs']} | {c['n_train_events']} | {100 * c['mean_mape']:.1f} % | "
                 f"{c['mean_spearman']:.3f} | {100 * c['mean_top1']:.0f} % | "
                 f"{100 * c['mean_regret']:.1f} % |")
    L += ["", f"Paper: MAPE {PAPER['mape_vs_ocs']}.", "", f"![learning curve]({FIGURE})"]
    return L
