"""`tac train` and `tac evaluate`."""

from __future__ import annotations

import argparse
import shlex
import sys
import time
from pathlib import Path

import numpy as np
import torch

from tac.errors import ConfigError
from tac.grid.features import check_features

from .artifact import load_model, save_model
from .augment import pmu_view
from .data import DELAY_FEATURE, load_table
from .report import breakdown, plot_curve, plot_events, write_event_csv, write_json, write_markdown
from .splits import make_split
from .studies import learning_curve
from .training import TrainConfig, evaluate_model, fit, grid


def _layers(text: str) -> list[int]:
    """'256x3' -> [256, 256, 256]; '128,64' -> [128, 64]; 'none' or '0' -> []."""
    text = text.strip().lower()
    if text in ("none", "0", "-", ""):
        return []
    try:
        if "x" in text:
            w, n = text.split("x")
            return [int(w)] * int(n)
        return [int(v) for v in text.split(",")]
    except ValueError as exc:
        raise ConfigError(f"layer spec {text!r}: use e.g. 256x3, 128,64 or none") from exc


def _configs(a: argparse.Namespace) -> list[TrainConfig]:
    common = {
        "lr": a.lr,
        "epochs": a.epochs,
        "batch_size": a.batch_size,
        "rank_weight": a.rank_weight,
        "augment": a.augment,
    }
    base = {"seed": a.seed, "act": a.act, "optimizer": a.optimizer, "weight_decay": a.weight_decay,
            "augment_clean": a.augment_clean}
    out: list[TrainConfig] = []
    for arch in a.arch:
        if arch == "mlp":
            axes = {"hidden": [_layers(h) for h in a.hidden], **common}
        elif arch == "structured":
            axes = {
                "width": a.width,
                "enc_hidden": [_layers(h) for h in a.enc_hidden],
                "combo_hidden": [_layers(h) for h in a.combo_hidden],
                "head_hidden": [_layers(h) for h in a.head_hidden],
                **common,
            }
        else:
            raise ConfigError(f"--arch {arch!r}: use mlp or structured")
        out += grid({**base, "arch": arch}, axes)
    return out


def cmd_train(a: argparse.Namespace) -> int:
    if a.threads:
        torch.set_num_threads(a.threads)
    t0 = time.perf_counter()
    table = load_table(a.data)
    check_features(table.meta.features, f"data set {a.data[0]}")  # a model must be usable online
    if table.delays is not None:
        print(f"delay-aware: {len(a.data)} data sets, switching delays "
              f"{sorted({float(v) for v in table.delays})} s (input {DELAY_FEATURE})")
    split = make_split(table, a.split, a.seed)
    print(split.describe(table))
    train = table.subset(split.train)
    configs = _configs(a)
    print(
        f"{len(configs)} config(s) x {a.folds} folds (grouped by {a.group_by}); "
        f"{train.n_events} training events x {table.combos.shape[0]} combinations"
    )
    command = "tac " + " ".join(shlex.quote(v) for v in sys.argv[1:])
    model = fit(
        train,
        configs,
        a.folds,
        a.group_by,
        a.seed,
        a.select,
        not a.quiet,
        a.device,
        ensemble=a.ensemble,
        val_pmu=a.val_pmu,
        extra_info={
            "split": split.spec,
            "dataset": ",".join(str(d) for d in a.data),
            "test_events": [table.event_ids[i] for i in split.test],
            "command": command,
        },
    )
    model.net.cpu()
    if model.info["cv"]:
        print("cross-validation (mean over folds, validation events):")
        for r in sorted(model.info["cv"], key=lambda r: -r["score"]):
            v = r["val"]
            pv = r.get("val_pmu")
            pmu = (f" | pmu y0: spearman={pv['mean_spearman']:.4f} "
                   f"regret={100 * pv['mean_regret']:.2f}% fold-max={100 * pv['max_regret']:.2f}%"
                   if pv else "")
            print(
                f"  {r['score']:+.4f}  spearman={v['mean_spearman']:.4f} "
                f"regret={100 * v['mean_regret']:.2f}% top1={100 * v['mean_top1']:.0f}% "
                f"mape={100 * v['mean_mape']:.1f}%{pmu}  {r['label']}  ({r['seconds']:.1f}s)"
            )
    print(f"chosen: {TrainConfig(**model.info['config']).label()}")
    if len(split.test):
        test = table.subset(split.test)
        _, summ, _ = evaluate_model(model, test, a.fixed_set)
        model.info["test_metrics"] = summ
        print(
            f"test ({len(split.test)} events): spearman={summ['mean_spearman']:.4f} "
            f"kendall={summ['mean_kendall']:.4f} top1={100 * summ['mean_top1']:.1f}% "
            f"regret median={100 * summ['median_regret']:.2f}% mean={100 * summ['mean_regret']:.2f}% "
            f"mape={100 * summ['mean_mape']:.1f}%"
        )
        if test.angles and all(x is not None for x in test.angles):
            _, summ, _ = evaluate_model(model, pmu_view(test, a.seed), a.fixed_set)
            model.info["test_metrics_pmu"] = summ
            print(
                f"test on the PMU model's y0 (one draw; tac.learn.augment): "
                f"spearman={summ['mean_spearman']:.4f} top1={100 * summ['mean_top1']:.1f}% "
                f"regret mean={100 * summ['mean_regret']:.2f}% max={100 * summ['max_regret']:.2f}%"
            )
    out = save_model(model, a.out)
    print(f"saved {out} ({model.model_id}) in {time.perf_counter() - t0:.1f}s")
    return 0


def cmd_evaluate(a: argparse.Namespace) -> int:
    if a.threads:
        torch.set_num_threads(a.threads)
    table = load_table(a.data)
    model = load_model(
        a.model,
        features=table.meta.features,  # the model's y0 must be the data's
        case_hash=table.meta.case_hash,
        dc_ids=table.meta.dc_ids,
        feature_names=table.meta.feature_names,
    )
    spec = a.split or model.info.get("split", "none")
    split = make_split(table, spec, a.seed)
    trained_on = set(model.info.get("train_events", []))
    if len(split.test):
        test_idx = split.test
    else:
        test_idx = np.arange(table.n_events)
        print("warning: split has no test events; evaluating on every event", file=sys.stderr)
    overlap = sum(table.event_ids[i] in trained_on for i in test_idx)
    if overlap:
        print(
            f"warning: {overlap} of {len(test_idx)} evaluation events were in the model's training "
            "set",
            file=sys.stderr,
        )
    test = table.subset(test_idx)
    rows, summ, S_hat = evaluate_model(model, test, a.fixed_set)
    out = Path(a.out or Path("reports/learn") / Path(a.model).name)
    out.mkdir(parents=True, exist_ok=True)
    title = f"{model.model_id} on {len(test_idx)} events, split {spec!r}"
    figs = plot_events(out, test, rows, S_hat, title)
    write_event_csv(out / "events.csv", test, rows)
    curve = None
    if a.learning_curve:
        cfg = TrainConfig(**model.info["config"])
        if a.curve_epochs:
            cfg = cfg.model_copy(update={"epochs": a.curve_epochs})
        n_ocs = len({table.ocs[i] for i in split.train})
        counts = (
            [int(v) for v in a.oc_counts.split(",")]
            if a.oc_counts
            else sorted({int(round(v)) for v in np.geomspace(1, n_ocs, min(n_ocs, 8))})
        )
        print(f"learning curve over {counts} training OCs (of {n_ocs}):")
        curve = learning_curve(
            table, split.train, test_idx, cfg, counts, a.seed, a.fixed_set, not a.quiet
        )
        if curve:
            figs.append(plot_curve(out, curve))
    header = {
        "model": model.model_id,
        "model path": str(a.model),
        "dataset": ", ".join(str(d) for d in a.data),
        "delay-aware": f"yes, trained on switching delays {model.switch_delays} s"
        if model.delay_aware else "no (trained for one switching delay"
        + (f", {model.switch_delays[0]:g} s)" if model.switch_delays else ")"),
        "case": f"{table.meta.case_id} ({table.meta.case_hash})",
        "split": spec,
        "fixed set": ",".join(a.fixed_set) if a.fixed_set else "all DCs on",
        "structure": model.net.structure(),
        "parameters": sum(p.numel() for p in model.net.parameters()),
        "evaluation events also in training": overlap,
    }
    write_json(out / "summary.json", {"header": header, "summary": summ, "curve": curve})
    command = "tac " + " ".join(shlex.quote(v) for v in sys.argv[1:])
    md = write_markdown(out, header, summ, figs, curve, command, breakdown(test, rows))
    print(
        f"{len(test_idx)} events: spearman={summ['mean_spearman']:.4f} kendall={summ['mean_kendall']:.4f} "
        f"top1={100 * summ['mean_top1']:.1f}% regret median={100 * summ['median_regret']:.2f}% "
        f"mean={100 * summ['mean_regret']:.2f}% max={100 * summ['max_regret']:.2f}% "
        f"mape={100 * summ['mean_mape']:.1f}% red_vs_none={100 * summ['mean_red_vs_none']:.1f}% "
        f"red_vs_fixed={100 * summ['mean_red_vs_fixed']:.1f}% beats_fixed={100 * summ['mean_beats_fixed']:.0f}%"
    )
    print(f"report: {md}")
    return 0


def _fixed(text: str | None) -> list[str] | None:
    return [v.strip() for v in text.split(",") if v.strip()] if text else None


def register(cli) -> None:
    p = cli.command(
        "train",
        help="train a Total-Action approximator (CV over a grid) and save it",
        func=cmd_train,
    )
    p.add_argument("--data", required=True, nargs="+",
                   help="dataset folder (tac data generate); several that differ only in "
                   "--t-switch: a delay-aware model (the switching delay is an input)")
    p.add_argument(
        "--out", required=True, help="model folder to write, e.g. models/<case>/structured"
    )
    p.add_argument(
        "--split",
        default="none",
        help="held-out events: none | faults:a,b | ocs:x,y | faults:..;ocs:.. | corridor | "
        "random:0.2 | events:id,.. (default none)",
    )
    p.add_argument("--arch", nargs="+", default=["structured"], help="mlp and/or structured")
    p.add_argument("--hidden", nargs="+", default=["256x3"], help="mlp hidden layers, e.g. 256x3")
    p.add_argument("--width", nargs="+", type=int, default=[64], help="structured embedding width")
    p.add_argument(
        "--enc-hidden", nargs="+", default=["128x2"], help="structured y0 encoder layers"
    )
    p.add_argument("--combo-hidden", nargs="+", default=["64"], help="structured combination tower")
    p.add_argument(
        "--head-hidden", nargs="+", default=["64"], help="structured head layers (none = bilinear)"
    )
    p.add_argument("--lr", nargs="+", type=float, default=[3e-3])
    p.add_argument("--epochs", nargs="+", type=int, default=[200])
    p.add_argument("--batch-size", nargs="+", type=int, default=[16], help="events per batch")
    p.add_argument(
        "--rank-weight",
        nargs="+",
        type=float,
        default=[1.0],
        help="weight of the listwise ranking loss (0 = MSE on log TA only)",
    )
    p.add_argument(
        "--augment",
        nargs="+",
        default=["none"],
        choices=["none", "pmu"],
        help="pmu: train on y0 drawn from the PMU model (noise, span +-1 report; the data set "
        "must keep its bus angles), as `tac validate features` measures it",
    )
    p.add_argument("--augment-clean", type=float, default=0.25,
                   help="with --augment pmu: share of samples kept clean")
    p.add_argument("--val-pmu", action="store_true",
                   help="CV also scores each fold on the PMU model's y0; the score is the mean")
    p.add_argument("--act", default="silu")
    p.add_argument("--optimizer", default="adam", choices=["adam", "sgd"])
    p.add_argument("--weight-decay", type=float, default=1e-5)
    p.add_argument("--folds", type=int, default=3, help="K of the K-fold CV (1 = no CV)")
    p.add_argument(
        "--ensemble",
        type=int,
        default=1,
        help="train the chosen config with this many seeds and average them",
    )
    p.add_argument(
        "--group-by",
        default="fault",
        choices=["fault", "oc", "event"],
        help="CV folds hold out whole faults / OCs / events",
    )
    p.add_argument(
        "--select", default="combined", choices=["combined", "spearman", "regret", "mape"]
    )
    p.add_argument(
        "--fixed-set",
        type=_fixed,
        default=None,
        help="DC ids of the fixed set for the test summary (default all on)",
    )
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--device", default="cpu")
    p.add_argument("--threads", type=int, default=0, help="torch CPU threads (0 = torch default)")
    p.add_argument("--quiet", action="store_true", help="no progress bars")

    p = cli.command(
        "evaluate",
        help="evaluate a TA model on held-out events: metrics, plots, Markdown",
        func=cmd_evaluate,
    )
    p.add_argument("--model", required=True, help="model folder")
    p.add_argument("--data", required=True, nargs="+",
                   help="dataset folder; several (differing in t_switch): scored per delay")
    p.add_argument(
        "--split", default=None, help="split spec (default: the one the model was trained with)"
    )
    p.add_argument(
        "--fixed-set", type=_fixed, default=None, help="DC ids of the fixed set (default all on)"
    )
    p.add_argument("--out", default=None, help="report folder (default reports/learn/<model name>)")
    p.add_argument(
        "--learning-curve",
        action="store_true",
        help="retrain the model's config on 1..n training OCs and plot test MAPE",
    )
    p.add_argument("--oc-counts", default=None, help="comma list of OC counts for the curve")
    p.add_argument(
        "--curve-epochs", type=int, default=0, help="epochs for the curve runs (0 = model's)"
    )
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--threads", type=int, default=0)
    p.add_argument("--quiet", action="store_true")
