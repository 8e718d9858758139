"""b. Case studies: E(t) of each scheme re-simulated, and the TA of every combination."""

from __future__ import annotations

import numpy as np

from tac.combos import all_combos

from . import plots
from .config import CASE_DEFAULTS, cases
from .context import Context, EventView
from .mbc_cache import ensure_mbc
from .reference import PAPER, paper_case
from .schemes import scheme_row

TITLE = "Case studies: oscillation energy and the TA of every combination"


def _default_cases(ctx: Context) -> list[tuple[str, int]]:
    want = CASE_DEFAULTS.get(ctx.case.case_id, {}).get("cases_b")
    if want and all(k in ctx.events for k in want):
        return list(want)
    fl = ctx.faults()
    picks = [("OC2", fl[min(1, len(fl) - 1)]), ("OC10", fl[len(fl) // 2]), ("OC6", fl[-1])]
    out = [k for k in picks if k in ctx.events]
    return out or sorted(ctx.events)[:3]


def run(ctx: Context) -> dict:
    from tqdm import tqdm

    from tac.grid.batch import run_events
    from tac.grid.fault import Fault

    keys = cases(ctx.cfg.cases_b) if ctx.cfg.cases_b else _default_cases(ctx)
    for oc, bus in keys:
        ctx.event(oc, bus)
    ensure_mbc(ctx, keys)
    out_cases = []
    for i, (oc, bus) in enumerate(tqdm(keys, desc="b: case studies", disable=not ctx.cfg.progress)):
        ev = ctx.event(oc, bus)
        row = scheme_row(ctx, ev)
        codes = list(dict.fromkeys(row["codes"].values()))
        plant = ctx.plant(oc)
        r = run_events(plant, [Fault(**ev.fault)], all_combos(ctx.n_c)[codes], keep_traces=True)[0]
        sim = {s: float(r.S[codes.index(c)]) for s, c in row["codes"].items()}
        traces = {s: r.E[codes.index(c)].tolist() for s, c in row["codes"].items()}
        png = f"b_case{i + 1}_{oc}_f{bus}.png"
        case = {"label": f"Case-{i + 1}", "oc": oc, "fault_bus": bus, "row": row,
                "S_resim": sim, "t": r.t_grid.tolist(), "E": traces, "figure": png,
                "paper": PAPER["cases"].get((oc, bus)) if paper_case(ctx.case.case_id) else None,
                "rank_dic": int(np.sum(ev.S[np.isfinite(ev.S)] < ev.S[row["codes"]["DIC"]])) + 1,
                "n_valid": int(np.isfinite(ev.S).sum())}
        _plot(ctx, ev, case)
        out_cases.append(case)
    return {"cases": out_cases, "figures": [c["figure"] for c in out_cases]}


_MARKS = {"best": ("*", "tab:green", 180), "DIC": ("o", "tab:red", 90),
          "MBC": ("^", "tab:purple", 80), "fixed set": ("s", "tab:orange", 70)}


def _plot(ctx: Context, ev: EventView, c: dict) -> None:
    fig, ax = plots.plt().subplots(1, 2, figsize=(12, 4.2))
    t = np.asarray(c["t"])
    for s, E in c["E"].items():
        ax[0].plot(t, E, lw=1.4 if s in ("DIC", "best") else 1.0,
                   ls="--" if s == "best" else "-", label=f"{s}: S={c['S_resim'][s]:.4g}")
    ax[0].set_yscale("log")
    ax[0].set_xlabel("time (s)")
    ax[0].set_ylabel("oscillation energy E(t)")
    ax[0].set_title(f"{c['label']}: {c['oc']}, fault {c['fault_bus']} (re-simulated, batch engine)",
                    fontsize=9)
    ax[0].grid(True, which="both", alpha=0.3)
    ax[0].legend(fontsize=7)
    S = ev.S / ev.S[0]
    k = np.arange(len(S))
    Sh = np.asarray(c["row"]["S_hat"])
    ax[1].scatter(k, S, s=14, c="tab:gray", label="simulated S / S(no DC)")
    ax[1].scatter(k, Sh / Sh[0], s=8, marker="x", c="tab:cyan", alpha=0.7,
                  label="predicted S / S(no DC)")
    for s, (m, col, size) in _MARKS.items():
        if s in c["row"]["codes"]:
            kk = c["row"]["codes"][s]
            ax[1].scatter([kk], [S[kk]], marker=m, s=size, facecolors="none" if s != "best" else col,
                          edgecolors=col, linewidths=1.6, label=f"{s} (code {kk})")
    ax[1].set_xlabel("combination code (bit l = DC l)")
    ax[1].set_ylabel("normalised Total Action")
    ax[1].set_title("every combination", fontsize=9)
    ax[1].grid(True, alpha=0.3)
    ax[1].legend(fontsize=7)
    plots.save(fig, ctx.out / c["figure"])


def render(res: dict, info: dict) -> list[str]:
    L = ["E(t) re-simulated with the batch engine (`run_events`, keep_traces) at each case's OC "
         "and fault; the scatter is the dataset's S of every combination over S(no DC), the "
         "model's estimate beside it.", "",
         "| case | event | DIC pick (rank of n) | best | DIC regret | red. DIC / fixed / best "
         "| MBC pick | paper |", "|---|---|---|---|---:|---|---|---|"]
    for c in res["cases"]:
        r = c["row"]
        red = r["reduction_pct"]
        mbc = r["codes"].get("MBC", "n/a")
        L.append(f"| {c['label']} | {c['oc']}, fault {c['fault_bus']} | {r['codes']['DIC']} "
                 f"({c['rank_dic']} of {c['n_valid']}) | {r['codes']['best']} | "
                 f"{r['dic_regret_pct']:.1f} % | {red['DIC']:+.1f} / {red['fixed set']:+.1f} / "
                 f"{red['best']:+.1f} % | {mbc} | {c['paper'] or '-'} |")
    dev = [abs(c["S_resim"][s] / c["row"]["S"][s] - 1) for c in res["cases"] for s in c["S_resim"]]
    if dev:
        L += ["", f"Re-simulated S vs the dataset's S of the same combinations: max deviation "
              f"{100 * max(dev):.2f} % (dataset engine: {info['engine']})."]
    for c in res["cases"]:
        L += ["", f"![{c['label']}]({c['figure']})"]
    return L
