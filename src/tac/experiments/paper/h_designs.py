"""h. DC designs side by side: this report's plant against the reports of other DC designs.

``run`` summarises this report's plant (its DC design, section a's schemes over every event and
at the paper's faults, section e's fixed set on before the fault, and the ranking metrics of a
model trained without some OCs, ``--heldout-model``, on those held-out OCs); ``render`` puts that
beside the ``results/h.json`` of every report named by ``--compare``."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from tac.errors import ConfigError

from . import plots
from .config import CASE_DEFAULTS
from .context import Context

TITLE = "DC designs side by side"
FIGURE = "h_designs.png"
_SCHEMES = ("fixed set", "DIC", "MBC", "best")


def _stored(ctx: Context, key: str) -> dict | None:
    p = ctx.out / "results" / f"{key}.json"
    return json.loads(p.read_text()) if p.is_file() else None


def heldout_metrics(ctx: Context, path: str) -> dict:
    """Spearman, top-1 and regret of the model at ``path`` on the events it was not trained on
    (:func:`tac.learn.evaluate_model` on those events of the data set)."""
    from tac.learn.training import evaluate_model

    model = ctx.other_model(path, "--heldout-model")
    test = set(model.info.get("test_events") or [])
    table = ctx.table()
    idx = [i for i, e in enumerate(table.event_ids) if e in test]
    if not idx:
        raise ConfigError(f"--heldout-model {path}: none of its test events (split "
                          f"{model.info.get('split')!r}) is in {ctx.cfg.data}")
    rows, s, _ = evaluate_model(model, table.subset(idx), list(ctx.case.spec.fixed_set))
    regret = [100 * r["regret"] for r in rows if np.isfinite(r["regret"])]
    return {"model": path, "split": model.info.get("split"), "n": len(idx),
            "spearman_mean": s["mean_spearman"], "spearman_min": s["min_spearman"],
            "top1": s["mean_top1"], "regret_mean_pct": float(np.mean(regret)),
            "regret_max_pct": float(np.max(regret))}


def run(ctx: Context) -> dict:
    a = _stored(ctx, "a")
    if a is None:
        raise ConfigError("section h needs section a's results: run --sections a,h")
    e = _stored(ctx, "e")
    path = ctx.cfg.heldout_model or CASE_DEFAULTS.get(ctx.case.case_id, {}).get("heldout_model")
    res = {"design": ctx.case.design or "(case file)", "case": ctx.case.name,
           "case_hash": ctx.case.hash, "data": str(ctx.cfg.data), "model": str(ctx.cfg.model),
           "summary_all": a["summary_all"], "summary_mbc_events": a.get("summary_mbc_events"),
           "paper_faults": {str(r["fault_bus"]): r["reduction_pct"] for r in a["rows_paper"]},
           "base_oc": a["base_oc"],
           "fixed_pre": (e or {}).get("summary", {}).get("fixed_pre"),
           "delay_ocs": ctx.cfg.delay_ocs if e else None,
           "heldout": heldout_metrics(ctx, path) if path and Path(path).exists() else None,
           "compare": [c for c in ctx.cfg.compare.split(",") if c.strip()],
           "figures": [FIGURE]}
    others = [_other(c) for c in res["compare"]]
    _plot(ctx, [res] + [o for o in others if o])
    return res


def _other(report: str) -> dict | None:
    p = Path(report) / "results" / "h.json"
    return json.loads(p.read_text()) if p.is_file() else None


def _plot(ctx: Context, designs: list[dict]) -> None:
    fig, ax = plots.plt().subplots(1, 2, figsize=(12, 4.2))
    labels = [d["design"] for d in designs]
    series = {s: [d["summary_all"].get(f"mean_red_{s}", np.nan) for d in designs]
              for s in _SCHEMES}
    series["MBC"] = [(d.get("summary_mbc_events") or {}).get("mean_red_MBC", np.nan)
                     for d in designs]  # over the events MBC decides (its own subset)
    series = {("MBC (its events)" if k == "MBC" else k): v for k, v in series.items()}
    plots.bar_reductions(ax[0], labels, series, "every event: mean TA reduction vs no DC")
    faults = sorted({f for d in designs for f in d["paper_faults"]}, key=int)
    series = {f"{d['design']}: {s}": [d["paper_faults"].get(f, {}).get(s, np.nan) for f in faults]
              for d in designs for s in ("fixed set", "DIC")}
    plots.bar_reductions(ax[1], [f"fault {f}" for f in faults], series,
                         f"the paper's faults at {designs[0]['base_oc']}")
    plots.save(fig, ctx.out / FIGURE)


def _cells(d: dict) -> list[str]:
    s, m = d["summary_all"], d.get("summary_mbc_events") or {}
    red = [f"{s[f'mean_red_{k}']:+.1f} %" if f"mean_red_{k}" in s else "-"
           for k in ("fixed set", "DIC")]
    mbc = (f"{m['mean_red_MBC']:+.1f} % (DIC {m['mean_red_DIC']:+.1f} %, {m['n']} events)"
           if "mean_red_MBC" in m else "-")
    pre = d.get("fixed_pre")
    h = d.get("heldout")
    return [f"`{d['design']}`", *red, mbc, f"{s['mean_red_best']:+.1f} %",
            f"{s['fixed_worse_than_none']}/{s['n']}", f"{s['dic_worse_than_none']}/{s['n']}",
            f"{s['dic_top1']}/{s['n']}",
            f"{pre['mean_vs_none_pct']:+.1f} % ({pre['n']})" if pre else "-",
            (f"{h['spearman_mean']:.3f} / {h['spearman_min']:.3f} / {100 * h['top1']:.0f} % / "
             f"{h['regret_mean_pct']:.2f} % ({h['n']})") if h else "-"]


def render(res: dict, info: dict) -> list[str]:
    designs, missing = [res], []
    for c in res.get("compare", []):
        o = _other(c)
        (designs.append(o) if o else missing.append(c))
    L = ["Every event of each design's own data set (its plant, its DIC model); MBC over the "
         "events with an MBC pick (DIC on the same events beside it); the fixed set on before the fault "
         "from section e (its events in brackets); held-out = the model trained without some OCs "
         "(`--heldout-model`), scored on them: Spearman mean / min, top-1, regret mean.", "",
         "| DC design | fixed set | DIC | MBC | best | fixed worse than no DC | DIC worse than "
         "no DC | DIC picks the best | fixed set on before the fault | held-out OCs: Spearman "
         "mean / min / top-1 / regret |", "|---|---:|---:|---:|---:|---:|---:|---:|---:|---|"]
    L += ["| " + " | ".join(_cells(d)) + " |" for d in designs]
    faults = sorted({f for d in designs for f in d["paper_faults"]}, key=int)
    L += ["", f"The paper's faults at {res['base_oc']} (reduction vs no DC, fixed set / DIC / "
          "best):", "", "| DC design | " + " | ".join(f"fault {f}" for f in faults) + " |",
          "|---|" + "---|" * len(faults)]
    for d in designs:
        cells = []
        for f in faults:
            r = d["paper_faults"].get(f)
            cells.append(f"{r['fixed set']:+.1f} / {r['DIC']:+.1f} / {r['best']:+.1f} %"
                         if r else "-")
        L.append(f"| `{d['design']}` | " + " | ".join(cells) + " |")
    for d in designs[1:]:
        L.append("")
        L.append(f"- `{d['design']}`: data `{d['data']}`, model `{d['model']}`, case hash "
                 f"{d['case_hash'][:12]}.")
    for c in missing:
        L += ["", f"- `{c}`: no `results/h.json` there (run `tac experiment paper` with "
              "`--sections a,e,h` on that design first)."]
    return L
