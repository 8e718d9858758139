"""Models retrained on part of a data set: the learning curve over OCs, a model on some faults.

    cfg = retrain_config(model, epochs=60)              # the shipped model's config, shorter
    curve = learning_curve(table, train_idx, test_idx, cfg, [2, 4, 8])
    corridor, info = train_on_faults(table, [13, 7], cfg)   # info: Spearman on the other faults
"""

from __future__ import annotations

from typing import Any

import numpy as np

from tac.errors import ConfigError

from .artifact import TAModel
from .data import EventTable
from .metrics import spearman
from .training import TrainConfig, as_model, evaluate_model, train_net


def retrain_config(model: TAModel, **update: Any) -> TrainConfig:
    """The configuration `model` was trained with (defaults where it records none), updated."""
    return TrainConfig(**model.info.get("config", {})).model_copy(update=update)


def learning_curve(
    table: EventTable,
    train_idx: np.ndarray,
    test_idx: np.ndarray,
    cfg: TrainConfig,
    counts: list[int],
    seed: int = 0,
    fixed_set=None,
    progress: bool = True,
) -> list[dict]:
    """Train `cfg` on the events of the first n OCs (seeded order) of the training part, for each
    n in `counts`; evaluate each on the same test events."""
    ocs = sorted({table.ocs[i] for i in train_idx})
    order = [ocs[i] for i in np.random.default_rng(seed).permutation(len(ocs))]
    test = table.subset(test_idx)
    out = []
    for n in counts:
        if n > len(order):
            break
        keep = set(order[:n])
        idx = np.array([i for i in train_idx if table.ocs[i] in keep])
        sub = table.subset(idx)
        net, sc, tg, _ = train_net(sub, cfg, progress=progress, desc=f"curve {n} OCs")
        _, summ, _ = evaluate_model(as_model(net, sc, tg, sub), test, fixed_set)
        out.append({"n_ocs": n, "n_train_events": len(idx), **summ})
        print(
            f"  {n:3d} OCs ({len(idx)} events): mape={100 * summ['mean_mape']:.2f}% "
            f"spearman={summ['mean_spearman']:.4f} regret={100 * summ['mean_regret']:.2f}%"
        )
    return out


def train_on_faults(
    table: EventTable,
    faults: list[int],
    cfg: TrainConfig,
    progress: bool = True,
    desc: str = "faults model",
    what: str = "faults",
) -> tuple[TAModel, dict[str, Any]]:
    """Train `cfg` on the events of these fault buses only; returns the model and its mean
    Spearman (NaN-skipping: an event whose TA does not depend on the DCs has none) on the
    table's other faults. `what` names the faults in the ConfigError if none is in the table."""
    idx = [i for i, f in enumerate(table.faults) if int(f) in faults]
    if not idx:
        raise ConfigError(f"{what} {faults}: no such faults in the dataset "
                          f"({sorted(set(table.faults))})")
    sub = table.subset(idx)
    net, sc, tg, _ = train_net(sub, cfg, progress=progress, desc=desc)
    model = as_model(net, sc, tg, sub)
    rest = [i for i in range(table.n_events) if int(table.faults[i]) not in faults]
    sp = []
    if rest:
        Sh = model.predict_S(table.y0[rest], table.combos)
        sp = [spearman(Sh[j][table.mask[i]], table.S[i][table.mask[i]])
              for j, i in enumerate(rest)]
    return model, {"train_faults": faults, "n_train_events": len(idx), "epochs": cfg.epochs,
                   "mean_spearman_other_dataset_faults":
                       float(np.nanmean(sp)) if np.isfinite(sp).any() else None}
