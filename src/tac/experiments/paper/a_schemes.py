"""a. Total Action and reduction vs no DC per scheme: the paper's faults, every fault, summaries."""

from __future__ import annotations

import numpy as np

from . import plots
from .config import CASE_DEFAULTS, ints
from .context import Context, oc_key
from .mbc_cache import ensure_mbc
from .reference import PAPER, paper_case
from .schemes import SCHEMES, scheme_row, summarise

TITLE = "Total Action and reduction per scheme"
FIGURE = "a_ta_schemes.png"


def _faults(ctx: Context) -> list[int]:
    """--faults-a, else the paper's faults present at the base OC, else its first two."""
    base = ctx.base_oc
    if ctx.cfg.faults_a:
        faults = ints(ctx.cfg.faults_a, "--faults-a")
    else:
        faults = [f for f in CASE_DEFAULTS.get(ctx.case.case_id, {}).get("faults_a", [])
                  if (base, f) in ctx.events] or ctx.faults(base)[:2]
    for f in faults:
        ctx.event(base, f)
    return faults


def run(ctx: Context) -> dict:
    from tqdm import tqdm

    cfg, base = ctx.cfg, ctx.base_oc
    faults = _faults(ctx)
    mbc_keys = [(o, f) for o in ctx.oc_set(cfg.mbc_ocs, "--mbc-ocs") for f in ctx.faults(o)]
    ensure_mbc(ctx, list(dict.fromkeys([(base, f) for f in faults] + mbc_keys)))
    rows = [scheme_row(ctx, ev) for ev in tqdm(
        sorted(ctx.events.values(), key=lambda e: (oc_key(e.oc_name), e.bus)),
        desc="a: schemes per event", disable=not cfg.progress, leave=False)]
    base_rows = [r for r in rows if r["oc"] == base]
    test_ids = set(ctx.model.info.get("test_events", []) or [])
    held = [r for r in rows if r["event_id"] in test_ids]
    res = {
        "base_oc": base, "paper_faults": faults, "rows_base": base_rows,
        "rows_paper": [r for f in faults for r in base_rows if r["fault_bus"] == f],
        "summary_all": summarise(rows), "summary_held_out": summarise(held) if held else None,
        "n_events": len(rows), "model_split": ctx.model.info.get("split", "?"),
        "mbc_ocs": cfg.mbc_ocs if cfg.mbc else "skipped",
        "mbc_linearisation": cfg.mbc_linearisation,
        "figures": [FIGURE],
    }
    res["summary_mbc_events"] = summarise([r for r in rows if "MBC" in r["codes"]])
    asked = {ctx.event(o, f).event_id for o, f in mbc_keys} if cfg.mbc else set()
    res["mbc_gaps"] = {e: ctx.mbc_rows.get(e, {}).get("failed", "not computed")
                       for e in sorted(asked) if "mbc" not in ctx.mbc_rows.get(e, {})}
    _plot(ctx, res)
    return res


def _plot(ctx: Context, res: dict) -> None:
    fig, ax = plots.plt().subplots(1, 2, figsize=(12, 4.2), gridspec_kw={"width_ratios": [1, 2]})
    schemes = [s for s in SCHEMES[1:] if any(s in r["codes"] for r in res["rows_base"])]
    labels = [f"fault {r['fault_bus']}" for r in res["rows_paper"]]
    series: dict[str, list[float]] = {}
    for s in schemes:
        series[f"ours: {s}"] = [r["reduction_pct"].get(s, np.nan) for r in res["rows_paper"]]
        pv = [PAPER["ta"].get(r["fault_bus"], {}).get(s, (None, None))[1]
              for r in res["rows_paper"]]
        if paper_case(ctx.case.case_id) and any(v is not None for v in pv):
            series[f"paper: {s}"] = [np.nan if v is None else v for v in pv]
    plots.bar_reductions(ax[0], labels, series, f"{ctx.case.case_id} {res['base_oc']}: the "
                         "paper's faults")
    rb = res["rows_base"]
    plots.bar_reductions(ax[1], [str(r["fault_bus"]) for r in rb],
                         {s: [r["reduction_pct"].get(s, np.nan) for r in rb] for s in schemes},
                         f"{ctx.case.case_id} {res['base_oc']}: every fault (bus)")
    plots.save(fig, ctx.out / FIGURE)


def _paper_faults_table(res: dict, sch: list[str], wecc: bool) -> list[str]:
    L = ["| fault | " + " | ".join(f"{s} TA (red.)" for s in sch) + " | DIC pick | best |",
         "|---|" + "---:|" * len(sch) + "---|---|"]
    for r in res["rows_paper"]:
        cells = []
        for s in sch:
            if s not in r["S"]:
                cells.append("n/a")
                continue
            c = f"{r['S'][s]:.4g} ({r['reduction_pct'][s]:+.1f} %)"
            p = PAPER["ta"].get(r["fault_bus"], {}).get(s) if wecc else None
            if p:
                c += f" [{p[0] if p[0] is not None else '-'}, {p[1]:+.1f} %]"
            cells.append(c)
        L.append(f"| {r['fault_bus']} | " + " | ".join(cells) +
                 f" | {r['codes']['DIC']} | {r['codes']['best']} |")
    return L


def _every_fault_table(res: dict, sch: list[str]) -> list[str]:
    L = ["| fault | S no DC | " + " | ".join(sch[1:]) + " | DIC regret |",
         "|---|---:|" + "---:|" * (len(sch) - 1) + "---:|"]
    for r in res["rows_base"]:
        L.append(f"| {r['fault_bus']} | {r['S']['no DC']:.4g} | " + " | ".join(
            f"{r['reduction_pct'][s]:+.1f} %" if s in r["S"] else "n/a" for s in sch[1:]) +
            f" | {r['dic_regret_pct']:.1f} % |")
    return L


def _summary_line(title: str, s: dict) -> str:
    means = ", ".join(f"{k} {s[f'mean_red_{k}']:+.1f} %" for k in SCHEMES
                      if f"mean_red_{k}" in s and k != "no DC")
    line = (f"- **{title}** ({s['n']}): mean reduction vs no DC {means}; DIC picks the best "
            f"in {s['dic_top1']}, is no worse than the fixed set in {s['dic_beats_fixed']}, "
            f"worse than no DC in {s['dic_worse_than_none']} (fixed set: "
            f"{s['fixed_worse_than_none']}); DIC regret mean {s['dic_mean_regret_pct']:.1f} %,"
            f" median {s['dic_median_regret_pct']:.1f} %, max {s['dic_max_regret_pct']:.1f} %")
    if "n_mbc" in s:
        line += (f"; MBC picks the best in {s['mbc_top1']}/{s['n_mbc']} (mean regret "
                 f"{s['mbc_mean_regret_pct']:.1f} %), DIC no worse than MBC in "
                 f"{s['dic_beats_mbc']}/{s['n_mbc']}")
    return line + "."


def _other_paper_faults(shown: list[int]) -> list[str]:
    """The paper's reductions at faults it reports that the tables above do not show."""
    L = []
    for bus, by in PAPER["ta"].items():
        red = [f"{s} {by[s][1]} %" for s in ("DIC", "fixed set", "MBC") if s in by]
        if bus not in shown and red:
            L.append(f"- Paper (fault {bus}): {', '.join(red)} reduction.")
    return L


_LIN = {"batch": "A(q) and x0 from the batch engine: its autograd Jacobian, its own fault run",
        "andes": "A(q) from ANDES EIG, x0 from an ANDES run"}


def render(res: dict, info: dict) -> list[str]:
    sch = [s for s in SCHEMES if any(s in r["codes"] for r in res["rows_base"])]
    wecc = paper_case(info["case"])
    L = [f"Base OC {res['base_oc']}; S = the dataset's simulated Total Action of the combination "
         "each scheme picks; DIC = the model's argmin from the event's y01/y02; MBC = tac.mbc's "
         f"switching law ({res['mbc_ocs']}"
         + ("" if res["mbc_ocs"] == "skipped"
            else f"; {_LIN.get(res.get('mbc_linearisation', 'andes'))}") + "); "
         "best = the argmin over all combinations.",
         "", "**The paper's faults** (ours; the paper's in brackets where it gives them):", ""]
    L += _paper_faults_table(res, sch, wecc)
    L += ["", f"**Every fault at {res['base_oc']}** (reduction vs no DC; DIC regret = "
          "S(DIC)/S(best) - 1):", ""]
    L += _every_fault_table(res, sch)
    L.append("")
    for title, s in (("every event", res["summary_all"]),
                     ("events with an MBC pick", res.get("summary_mbc_events")),
                     ("held-out events of the model", res.get("summary_held_out"))):
        if s:
            L.append(_summary_line(title, s))
    if res.get("mbc_gaps") is not None and res["mbc_ocs"] != "skipped":
        gaps = res["mbc_gaps"]
        n_mbc = res["summary_mbc_events"].get("n", 0) if res.get("summary_mbc_events") else 0
        L.append(f"- MBC has a pick on {n_mbc} of {res['n_events']} events (asked for: OCs "
                 f"`{res['mbc_ocs']}`)" + (": no gap." if not gaps else "; no pick at " + "; ".join(
                     f"{e} ({why})" for e, why in gaps.items()) + "."))
    if res.get("model_split") == "none":
        L.append("- The model was trained on every event of this dataset (split `none`): these "
                 "are in-sample decisions; section c holds out whole faults.")
    if wecc:
        L += _other_paper_faults([r["fault_bus"] for r in res["rows_paper"]])
    return L
