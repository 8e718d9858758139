"""Evaluation report of a TA model: per-event CSV, summary JSON, Markdown, PNG plots."""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Any

import numpy as np

from .data import EventTable
from .metrics import KEYS


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def write_event_csv(path: Path, table: EventTable, rows: list[dict[str, float]]) -> None:
    keys = [*KEYS, "chosen_col", "best_col"]
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["event_id", "oc", "fault", "chosen", "best"] + keys)
        for i, r in enumerate(rows):

            def combo(col):
                return "".join(map(str, table.combos[int(col)])) if np.isfinite(col) else ""

            w.writerow(
                [
                    table.event_ids[i],
                    table.ocs[i],
                    table.faults[i],
                    combo(r.get("chosen_col", np.nan)),
                    combo(r.get("best_col", np.nan)),
                ]
                + [f"{r.get(k, np.nan):.6g}" for k in keys]
            )


def plot_events(
    out: Path, table: EventTable, rows: list[dict[str, float]], S_hat: np.ndarray, title: str
) -> list[str]:
    plt = _plt()
    files = []
    E = table.n_events
    sp = np.array([r["spearman"] for r in rows])
    reg = np.array([r["regret"] for r in rows]) * 100
    fig, ax = plt.subplots(2, 1, figsize=(max(6, 0.18 * E + 2), 6), sharex=True)
    ax[0].bar(range(E), sp, color="tab:blue")
    ax[0].set_ylabel("Spearman")
    ax[0].set_ylim(min(0.0, np.nanmin(sp)) if E else 0, 1.0)
    ax[0].set_title(title)
    ax[1].bar(range(E), reg, color="tab:red")
    ax[1].set_ylabel("regret (%)")
    ax[1].set_xlabel("test event")
    if E <= 40:
        ax[1].set_xticks(range(E), table.event_ids, rotation=90, fontsize=6)
    fig.tight_layout()
    fig.savefig(out / "per_event.png", dpi=110)
    plt.close(fig)
    files.append("per_event.png")

    fig, ax = plt.subplots(figsize=(5, 5))
    m = table.mask
    ax.loglog(table.S[m], S_hat[m], ".", ms=2, alpha=0.4)
    lo, hi = np.nanmin(table.S[m]), np.nanmax(table.S[m])
    ax.plot([lo, hi], [lo, hi], "k--", lw=0.8)
    ax.set_xlabel("S (simulated)")
    ax.set_ylabel("S_hat (model)")
    ax.set_title("estimated vs actual Total Action")
    fig.tight_layout()
    fig.savefig(out / "scatter.png", dpi=110)
    plt.close(fig)
    files.append("scatter.png")

    red = (
        np.array([[r["red_vs_none"], r["red_fixed_vs_none"], r["red_best_vs_none"]] for r in rows])
        * 100
    )
    if np.isfinite(red).any():
        fig, ax = plt.subplots(figsize=(max(6, 0.22 * E + 2), 3.5))
        w = 0.28
        x = np.arange(E)
        ax.bar(x - w, red[:, 0], w, label="DIC (model's choice)")
        ax.bar(x, red[:, 1], w, label="fixed set")
        ax.bar(x + w, red[:, 2], w, label="best (oracle)")
        ax.axhline(0, color="k", lw=0.5)
        ax.set_ylabel("TA reduction vs no DC (%)")
        ax.legend(fontsize=7)
        if E <= 40:
            ax.set_xticks(x, table.event_ids, rotation=90, fontsize=6)
        fig.tight_layout()
        fig.savefig(out / "reduction.png", dpi=110)
        plt.close(fig)
        files.append("reduction.png")

    # a few events as in the paper's figure: normalised TA over combinations, actual vs estimated
    pick = np.argsort(sp)[:: max(1, E // 6)][:6] if E else []
    if len(pick):
        fig, axs = plt.subplots(len(pick), 1, figsize=(8, 1.6 * len(pick)), squeeze=False)
        for a, e in zip(axs[:, 0], pick, strict=False):
            mm = table.mask[e]
            k = np.nonzero(mm)[0]
            a.plot(
                k,
                table.S[e, mm] / np.nanmax(table.S[e, mm]),
                "-",
                color="tab:blue",
                lw=1,
                label="actual",
            )
            a.plot(
                k,
                S_hat[e, mm] / np.nanmax(table.S[e, mm]),
                "-",
                color="tab:red",
                lw=1,
                label="estimated",
            )
            a.set_title(
                f"{table.event_ids[e]}  Spearman {sp[e]:.3f}  regret {reg[e]:.2f} %", fontsize=8
            )
            a.tick_params(labelsize=6)
        axs[0, 0].legend(fontsize=6)
        axs[-1, 0].set_xlabel("combination index")
        fig.tight_layout()
        fig.savefig(out / "combinations.png", dpi=110)
        plt.close(fig)
        files.append("combinations.png")
    return files


def plot_curve(out: Path, curve: list[dict[str, Any]]) -> str:
    plt = _plt()
    n = [c["n_ocs"] for c in curve]
    fig, ax = plt.subplots(1, 2, figsize=(9, 3.5))
    ax[0].plot(n, [100 * c["mean_mape"] for c in curve], "o-")
    ax[0].set_xlabel("training OCs")
    ax[0].set_ylabel("MAPE (%)")
    ax[0].set_title("learning curve (test events)")
    ax[1].plot(n, [c["mean_spearman"] for c in curve], "o-", label="mean Spearman")
    ax[1].plot(n, [1 - c["mean_regret"] for c in curve], "s-", label="1 - mean regret")
    ax[1].set_xlabel("training OCs")
    ax[1].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "learning_curve.png", dpi=110)
    plt.close(fig)
    return "learning_curve.png"


def fmt(v: float, pct: bool = False) -> str:
    if v is None or not np.isfinite(v):
        return "n/a"
    return f"{100 * v:.2f} %" if pct else f"{v:.4f}"


def breakdown(table: EventTable, rows: list[dict[str, float]]) -> list[str]:
    """Markdown tables: per fault bus and per OC means, then per event (up to 60 events)."""
    from .metrics import summarize

    lines = []
    by = [("fault bus", table.faults), ("OC", table.ocs)]
    if table.delays is not None:
        by.insert(0, ("switching delay (s)", [f"{v:g}" for v in table.delays]))
    for name, keys in by:
        groups = sorted(set(keys), key=lambda v: (float(v),) if name.startswith("switching")
                        else (len(v), v))
        if len(groups) < 2:
            continue
        lines += [
            f"### By {name}",
            "",
            f"| {name} | events | Spearman | top-1 | mean regret | DIC red. vs none "
            "| best red. vs none | fixed red. vs none |",
            "|---|---|---|---|---|---|---|---|",
        ]
        for g in groups:
            s = summarize([r for r, k in zip(rows, keys, strict=True) if k == g])
            lines.append(
                f"| {g} | {int(s['n_events'])} | {fmt(s['mean_spearman'])} | "
                f"{fmt(s['mean_top1'], True)} | {fmt(s['mean_regret'], True)} | "
                f"{fmt(s['mean_red_vs_none'], True)} | {fmt(s['mean_red_best_vs_none'], True)} | "
                f"{fmt(s['mean_red_fixed_vs_none'], True)} |"
            )
        lines.append("")
    if table.n_events <= 60:
        dc = ",".join(table.meta.dc_ids)
        lines += [
            "### Per event",
            "",
            f"Combinations are written as on/off bits in DC order ({dc}).",
            "",
            "| event | chosen | best | Spearman | Kendall | regret | DIC red. vs none | fixed red. vs none |",
            "|---|---|---|---|---|---|---|---|",
        ]
        for i, r in enumerate(rows):

            def combo(col):
                return "".join(map(str, table.combos[int(col)])) if np.isfinite(col) else "n/a"

            lines.append(
                f"| {table.event_ids[i]} | {combo(r.get('chosen_col', np.nan))} | "
                f"{combo(r.get('best_col', np.nan))} | {fmt(r['spearman'])} | {fmt(r['kendall'])} | "
                f"{fmt(r['regret'], True)} | {fmt(r['red_vs_none'], True)} | "
                f"{fmt(r['red_fixed_vs_none'], True)} |"
            )
        lines.append("")
    return lines


def write_markdown(
    out: Path,
    header: dict[str, Any],
    summary: dict[str, float],
    figures: list[str],
    curve: list[dict[str, Any]] | None,
    command: str,
    extra: list[str] | None = None,
) -> Path:
    s = summary
    lines = [
        f"# TA model evaluation: {header['model']}",
        "",
        f"- command: `{command}`",
        *(f"- {k}: {v}" for k, v in header.items() if k != "model"),
        "",
        "| metric | value |",
        "|---|---|",
        f"| test events | {int(s['n_events'])} |",
        f"| mean Spearman (min) | {fmt(s['mean_spearman'])} ({fmt(s['min_spearman'])}) |",
        f"| mean Kendall | {fmt(s['mean_kendall'])} |",
        f"| top-1 hit rate | {fmt(s['mean_top1'], True)} |",
        f"| regret median / mean / max | {fmt(s['median_regret'], True)} / "
        f"{fmt(s['mean_regret'], True)} / {fmt(s['max_regret'], True)} |",
        f"| MAPE | {fmt(s['mean_mape'], True)} |",
        f"| TA reduction vs no DC: DIC / fixed / oracle | {fmt(s['mean_red_vs_none'], True)} / "
        f"{fmt(s['mean_red_fixed_vs_none'], True)} / {fmt(s['mean_red_best_vs_none'], True)} |",
        f"| TA reduction vs fixed set | {fmt(s['mean_red_vs_fixed'], True)} |",
        f"| events where DIC <= fixed set | {fmt(s['mean_beats_fixed'], True)} |",
        "",
    ]
    if curve:
        lines += [
            "## Learning curve (MAPE vs number of training OCs, same test events)",
            "",
            "| training OCs | events | MAPE | mean Spearman | mean regret |",
            "|---|---|---|---|---|",
        ]
        lines += [
            f"| {c['n_ocs']} | {c['n_train_events']} | {fmt(c['mean_mape'], True)} | "
            f"{fmt(c['mean_spearman'])} | {fmt(c['mean_regret'], True)} |"
            for c in curve
        ]
        lines.append("")
    lines += [f"![{f}]({f})" for f in figures]
    if extra:
        lines += [""] + extra
    p = out / "README.md"
    p.write_text("\n".join(lines) + "\n")
    return p


def write_json(path: Path, obj: Any) -> None:
    path.write_text(json.dumps(obj, indent=1, default=float))
