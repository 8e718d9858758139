"""Training of TA approximators: log-TA target, MSE + listwise ranking loss, grouped K-fold CV.

The loss on a batch of events (all their combinations at once) is

    mean over valid samples of (t_hat - t)^2  +  rank_weight * mean over events of
    KL( softmax(-t / tau_e) || softmax(-t_hat / tau_e) ),   tau_e = rank_tau * std_e(t)

with t the standardised log TA: the second term (ListNet) weights the low-TA end of each event's
ranking, which is what the argmin needs. Seeds are fixed (torch, numpy), one config gives one model.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import time
from collections.abc import Sequence
from typing import Any, Literal

import numpy as np
import torch
from pydantic import BaseModel, ConfigDict
from tqdm import tqdm

from tac.errors import ConfigError

from .artifact import TAModel
from .augment import make_augmenter, pmu_view
from .data import EventTable, switch_delay
from .metrics import summarize, table_metrics
from .models import EnsembleNet, MLPNet, StructuredNet, TANet
from .scaling import Scaler, TargetScaler
from .splits import group_kfold


class TrainConfig(BaseModel):
    """One point of the hyper-parameter grid."""

    model_config = ConfigDict(extra="forbid")

    arch: Literal["mlp", "structured"] = "structured"
    hidden: list[int] = [256, 256, 256]  # mlp: hidden layers
    width: int = 64  # structured: embedding width
    enc_hidden: list[int] = [128, 128]  # structured: y0 encoder hidden layers
    combo_hidden: list[int] = [64]  # structured: combination tower hidden layers
    head_hidden: list[int] = []  # structured: optional head on act(h + e)
    act: str = "silu"
    lr: float = 3e-3
    epochs: int = 300
    batch_size: int = 16  # events per batch (each with all its combinations)
    weight_decay: float = 1e-5
    rank_weight: float = 1.0  # 0 = plain MSE on log TA
    rank_tau: float = 0.25
    optimizer: Literal["adam", "sgd"] = "adam"
    seed: int = 0
    augment: Literal["none", "pmu"] = "none"  # pmu: y0 drawn from the PMU model (tac.learn.augment)
    augment_clean: float = 0.25  # with augment: share of samples kept clean

    def label(self) -> str:
        net = (
            f"mlp{self.hidden}"
            if self.arch == "mlp"
            else f"st(w{self.width},e{self.enc_hidden},c{self.combo_hidden},h{self.head_hidden})"
        )
        aug = "" if self.augment == "none" else f" aug={self.augment}"
        return (
            f"{net} lr={self.lr:g} ep={self.epochs} bs={self.batch_size} rw={self.rank_weight:g}"
            f"{aug}"
        ).replace(" ", "")


def make_net(cfg: TrainConfig, n_features: int, n_c: int) -> TANet:
    if cfg.arch == "mlp":
        return MLPNet(n_features, n_c, cfg.hidden, cfg.act)
    return StructuredNet(
        n_features, n_c, cfg.width, cfg.enc_hidden, cfg.combo_hidden, cfg.head_hidden, cfg.act
    )


def grid(base: dict[str, Any], axes: dict[str, Sequence[Any]]) -> list[TrainConfig]:
    """Cartesian product of `axes` over `base` (keys are TrainConfig fields)."""
    keys = [k for k, v in axes.items() if v]
    out = []
    for vals in itertools.product(*(axes[k] for k in keys)):
        d = dict(base)
        d.update(zip(keys, vals, strict=True))
        try:
            out.append(TrainConfig(**d))
        except ValueError as exc:
            raise ConfigError(f"bad training config {d}: {exc}") from exc
    return out


def _loss(pred: torch.Tensor, t: torch.Tensor, m: torch.Tensor, cfg: TrainConfig) -> torch.Tensor:
    mf = m.float()
    tz = torch.where(m, t, torch.zeros_like(t))
    mse = (((pred - tz) ** 2) * mf).sum() / mf.sum().clamp_min(1.0)
    if cfg.rank_weight <= 0:
        return mse
    n = mf.sum(1, keepdim=True).clamp_min(1.0)
    mean = (tz * mf).sum(1, keepdim=True) / n
    std = ((((tz - mean) ** 2) * mf).sum(1, keepdim=True) / n).sqrt().clamp_min(1e-3)
    tau = cfg.rank_tau * std
    neg = torch.finfo(pred.dtype).min / 4
    lt = torch.where(m, -tz / tau, torch.full_like(tz, neg))
    lp = torch.where(m, -pred / tau, torch.full_like(pred, neg))
    p = torch.softmax(lt, 1)
    kl = (p * (torch.log_softmax(lt, 1) - torch.log_softmax(lp, 1))).sum(1)
    return mse + cfg.rank_weight * kl.mean()


def train_net(
    table: EventTable,
    cfg: TrainConfig,
    scaler: Scaler | None = None,
    target: TargetScaler | None = None,
    progress: bool = True,
    desc: str = "train",
    device: str = "cpu",
) -> tuple[TANet, Scaler, TargetScaler, list[float]]:
    """Train one network on `table` (the training events only); returns net, scalers, loss history."""
    torch.manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    scaler = scaler or Scaler.fit(table.y0)
    target = target or TargetScaler.fit(table.S, table.mask)
    X = torch.as_tensor(scaler.transform(table.y0), dtype=torch.float32, device=device)
    aug = make_augmenter(cfg.augment, table, cfg.augment_clean)
    T = torch.as_tensor(np.nan_to_num(target.to_t(table.S)), dtype=torch.float32, device=device)
    M = torch.as_tensor(table.mask, device=device)
    C = torch.as_tensor(table.combos, dtype=torch.float32, device=device)
    net = make_net(cfg, X.shape[1], C.shape[1]).to(device)
    if cfg.optimizer == "adam":
        opt: torch.optim.Optimizer = torch.optim.AdamW(
            net.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay
        )
    else:
        opt = torch.optim.SGD(
            net.parameters(), lr=cfg.lr, momentum=0.9, weight_decay=cfg.weight_decay
        )
    total = max(1, cfg.epochs * int(np.ceil(len(X) / cfg.batch_size)))
    warm = max(1, total // 20)

    def lr_at(step: int) -> float:  # linear warm-up, then cosine decay to 2 % of lr
        if step < warm:
            return (step + 1) / warm
        return 0.02 + 0.98 * 0.5 * (1 + np.cos(np.pi * (step - warm) / max(1, total - warm)))

    sched = torch.optim.lr_scheduler.LambdaLR(opt, lr_at)
    hist: list[float] = []
    bar = tqdm(range(cfg.epochs), desc=desc, disable=not progress, leave=False, mininterval=0.5)
    net.train()
    for _ in bar:
        perm = rng.permutation(len(X))
        tot = 0.0
        for i in range(0, len(perm), cfg.batch_size):
            bi = perm[i : i + cfg.batch_size]
            b = torch.as_tensor(bi, device=device)
            xb = X[b] if aug is None else torch.as_tensor(
                scaler.transform(aug.sample(bi, rng)), dtype=torch.float32, device=device)
            loss = _loss(net(xb, C), T[b], M[b], cfg)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            sched.step()
            tot += float(loss.detach()) * len(b)
        hist.append(tot / len(perm))
        bar.set_postfix(loss=f"{hist[-1]:.4f}")
    net.eval()
    return net, scaler, target, hist


def as_model(
    net: TANet,
    scaler: Scaler,
    target: TargetScaler,
    table: EventTable,
    info: dict[str, Any] | None = None,
) -> TAModel:
    meta = table.meta
    return TAModel(
        net=net,
        scaler=scaler,
        target=target,
        case_id=meta.case_id,
        case_hash=meta.case_hash,
        dc_ids=list(meta.dc_ids),
        feature_names=list(table.feature_names),
        info=info or {},
        features=meta.features,
    )


def predict_table(model: TAModel, table: EventTable) -> np.ndarray:
    """S_hat [E, K] on the table's combination columns. A delay-blind model on a delay-aware
    table is given the measured features only: its pick is the same at every delay."""
    y0 = table.y0
    if table.delays is not None and not model.delay_aware:
        y0 = y0[:, :-1]
    elif model.delay_aware and table.delays is None:
        y0 = np.column_stack([y0, np.full(table.n_events, switch_delay(table.meta))])
    return model.predict_S(y0, table.combos)


def special_columns(table: EventTable, fixed_set: list[str] | None = None) -> tuple[int, int]:
    """Columns of the all-off combination and of the fixed set (default: all DCs on)."""
    n_c = len(table.meta.dc_ids)
    none = np.zeros(n_c, np.uint8)
    if fixed_set is None:
        fixed = np.ones(n_c, np.uint8)
    else:
        unknown = [d for d in fixed_set if d not in table.meta.dc_ids]
        if unknown:
            raise ConfigError(
                f"fixed set {unknown} not among the dataset's DCs {table.meta.dc_ids}"
            )
        fixed = np.array([d in fixed_set for d in table.meta.dc_ids], np.uint8)
    return table.combo_index(none), table.combo_index(fixed)


def evaluate_model(
    model: TAModel, table: EventTable, fixed_set: list[str] | None = None
) -> tuple[list[dict[str, float]], dict[str, float], np.ndarray]:
    S_hat = predict_table(model, table)
    i_none, i_fixed = special_columns(table, fixed_set)
    rows = table_metrics(table.S, S_hat, table.mask, i_none, i_fixed)
    return rows, summarize(rows), S_hat


SELECT = {  # higher is better
    "spearman": lambda s: s["mean_spearman"],
    "regret": lambda s: -s["mean_regret"],
    "mape": lambda s: -s["mean_mape"],
    "combined": lambda s: s["mean_spearman"] - s["mean_regret"] + 0.5 * s["mean_top1"],
}


def cross_validate(
    table: EventTable,
    configs: list[TrainConfig],
    folds: int = 3,
    group_by: str = "fault",
    seed: int = 0,
    select: str = "combined",
    progress: bool = True,
    device: str = "cpu",
    val_pmu: bool = False,
) -> tuple[TrainConfig, list[dict]]:
    """Grouped K-fold CV of every config on the training events; returns the best and all results.

    group_by = fault | oc | event: the validation fold holds unseen faults (or OCs, or events), so
    the selection rewards generalisation the way the held-out test measures it. If there are fewer
    groups than folds, events are used as groups. val_pmu: each fold is also scored on one draw
    of the PMU model's y0 (tac.learn.augment, seeded), and a config's score is the mean of its
    clean and PMU scores (a model must decide well from what PMUs deliver).
    """
    if select not in SELECT:
        raise ConfigError(f"select {select!r}: use one of {sorted(SELECT)}")
    groups = {"fault": table.faults, "oc": table.ocs, "event": table.event_ids}.get(group_by)
    if groups is None:
        raise ConfigError(f"group_by {group_by!r}: use fault, oc or event")
    if len(set(groups)) < max(2, folds):
        groups = table.event_ids
    splits = group_kfold(groups, folds, seed)
    results = []
    outer = tqdm(configs, desc="cv", disable=not progress or len(configs) == 1)
    for cfg in outer:
        t0 = time.perf_counter()
        fold_sums, pmu_sums = [], []
        for fi, (tr, va) in enumerate(splits):
            sub_tr, sub_va = table.subset(tr), table.subset(va)
            net, sc, tg, _ = train_net(
                sub_tr,
                cfg,
                progress=progress,
                desc=f"cv {cfg.arch} fold {fi + 1}/{len(splits)}",
                device=device,
            )
            model = as_model(net, sc, tg, sub_tr)
            _, summ, _ = evaluate_model(model, sub_va)
            fold_sums.append(summ)
            if val_pmu:
                _, summ, _ = evaluate_model(model, pmu_view(sub_va, seed + fi))
                pmu_sums.append(summ)
        mean = {k: float(np.nanmean([f[k] for f in fold_sums])) for k in fold_sums[0]}
        row = {
            "config": cfg.model_dump(),
            "label": cfg.label(),
            "val": mean,
            "score": SELECT[select](mean),
            "seconds": time.perf_counter() - t0,
        }
        if val_pmu:
            row["val_pmu"] = {k: float(np.nanmean([f[k] for f in pmu_sums])) for k in pmu_sums[0]}
            row["score"] = 0.5 * (row["score"] + SELECT[select](row["val_pmu"]))
        results.append(row)
        outer.set_postfix(best=f"{max(r['score'] for r in results):.4f}")
    best = max(range(len(results)), key=lambda i: results[i]["score"])
    return configs[best], results


def fit(
    table: EventTable,
    configs: list[TrainConfig],
    folds: int = 3,
    group_by: str = "fault",
    seed: int = 0,
    select: str = "combined",
    progress: bool = True,
    device: str = "cpu",
    extra_info: dict[str, Any] | None = None,
    ensemble: int = 1,
    val_pmu: bool = False,
) -> TAModel:
    """CV over `configs` (skipped if only one), then train the chosen config on all of `table`
    (`ensemble` > 1: that many seeds of it, averaged in log-TA space)."""
    t0 = time.perf_counter()
    cv: list[dict] = []
    if len(configs) > 1 and folds > 1:
        best, cv = cross_validate(table, configs, folds, group_by, seed, select, progress, device,
                                  val_pmu)
    else:
        best = configs[0]
    net, sc, tg, hist = train_net(
        table, best, progress=progress, desc=f"final {best.arch}", device=device
    )
    if ensemble > 1:
        members = [net]
        for i in range(1, ensemble):
            cfg_i = best.model_copy(update={"seed": best.seed + i})
            members.append(
                train_net(
                    table, cfg_i, sc, tg, progress, f"final {best.arch} seed {cfg_i.seed}", device
                )[0]
            )
        net = EnsembleNet(members)
    info = {
        "config": best.model_dump(),
        "ensemble": ensemble,
        "cv": cv,
        "cv_folds": folds,
        "cv_group_by": group_by,
        "cv_select": select,
        "cv_val_pmu": val_pmu,
        "loss_history": hist[:: max(1, len(hist) // 100)],
        "train_events": list(table.event_ids),
        "switch_delays": sorted({float(v) for v in table.delays}) if table.delays is not None
        else [switch_delay(table.meta)],
        "train_seconds": time.perf_counter() - t0,
        "versions": {"torch": torch.__version__, "numpy": np.__version__},
    }
    info.update(extra_info or {})
    model = as_model(net, sc, tg, table, info)
    _, train_summ, _ = evaluate_model(model, table)
    model.info["train_metrics"] = train_summ
    digest = hashlib.sha1(  # the plant too: models of two DC designs differ in id
        json.dumps([table.meta.case_hash, table.event_ids, best.model_dump(), ensemble]).encode()
    ).hexdigest()
    kind = best.arch + (f"x{ensemble}" if ensemble > 1 else "")
    model.model_id = f"{table.meta.case_id}-{kind}-{digest[:10]}"
    return model
