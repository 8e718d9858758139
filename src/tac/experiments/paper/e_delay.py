"""e. Delay robustness, offline: DIC switched at t_clear + tau, communication loss, fixed set."""

from __future__ import annotations

import numpy as np

from tac.combos import all_combos
from tac.errors import ConfigError

from . import plots
from .config import floats
from .context import Context
from .reference import PAPER, paper_case

TITLE = "Delay robustness against the fixed set"
FIGURE = "e_delay.png"
# summary rows other than DIC at a delay
ROWS = {"loss": "communication loss (no DC)",
        "fixed_pre": "fixed set on from before the fault (as deployed)"}


def is_delay(key: str) -> bool:
    """Whether summary row `key` is DIC switched at t_clear + tau (key = tau)."""
    return key not in ROWS


def _taus(ctx: Context) -> list[float]:
    sp = ctx.case.spec
    taus = floats(ctx.cfg.delays, "--delays")
    bad = [t for t in taus if not 0 <= t < sp.t_end - sp.t_clear]
    if bad:
        raise ConfigError(f"--delays: {bad} outside [0, t_end - t_clear)")
    return taus


def _oc_rows(ctx: Context, oc: str, taus: list[float]) -> list[dict]:
    """S of no DC, the fixed set and DIC (at t_switch and at each t_clear + tau) per fault."""
    from tac.grid.batch import run_events
    from tac.grid.fault import Fault

    sp, nc = ctx.case.spec, all_combos(ctx.n_c)
    evs = [ctx.event(oc, b) for b in ctx.faults(oc)]
    faults = [Fault(**ev.fault) for ev in evs]
    dic = [ctx.coord.decide(ev.y0).code for ev in evs]
    uniq = sorted(set(dic))
    plant = ctx.plant(oc)
    ref_codes = list(dict.fromkeys([0, ctx.fixed_code] + uniq))
    ref = run_events(plant, faults, nc[ref_codes], t_switch=sp.t_switch, raise_pre=False)
    per_tau = {tau: run_events(plant, faults, nc[uniq], t_switch=sp.t_clear + tau,
                               raise_pre=False) for tau in taus}
    fixed = nc[[ctx.fixed_code]]
    pre = run_events(plant, faults, fixed, t_switch=sp.t_switch, raise_pre=False,
                     pre_combo=fixed[0])
    rows = []
    for i, ev in enumerate(evs):
        S_none = float(ref[i].S[ref_codes.index(0)])
        d = {f"{tau:g}": float(per_tau[tau][i].S[uniq.index(dic[i])]) for tau in taus}
        rows.append({"oc": oc, "fault_bus": ev.bus, "dic": dic[i], "S_none": S_none,
                     "S_fixed": float(ref[i].S[ref_codes.index(ctx.fixed_code)]),
                     "S_fixed_pre": float(pre[i].S[0]),
                     "S_dic_t_switch": float(ref[i].S[ref_codes.index(dic[i])]), "S_dic": d,
                     "S_loss": S_none})
    return rows


def _row(rows: list[dict], S) -> dict:
    """Mean reduction of S(row) against each baseline, and how often it is worse."""
    v = [(r, S(r)) for r in rows if np.isfinite(S(r))]

    def red(base: str) -> float:
        return float(np.mean([100 * (1 - s / r[base]) for r, s in v])) if v else float("nan")

    return {"mean_vs_fixed_pct": red("S_fixed"), "mean_vs_fixed_pre_pct": red("S_fixed_pre"),
            "mean_vs_none_pct": red("S_none"),
            "worse_than_fixed": int(sum(s > r["S_fixed"] for r, s in v)),
            "worse_than_fixed_pre": int(sum(s > r["S_fixed_pre"] for r, s in v)),
            "worse_than_none": int(sum(s > r["S_none"] for r, s in v)), "n": len(v)}


def _summary(rows: list[dict], taus: list[float]) -> dict:
    summ = {f"{tau:g}": _row(rows, lambda r, k=f"{tau:g}": r["S_dic"][k]) for tau in taus}
    summ["loss"] = _row(rows, lambda r: r["S_none"])
    summ["fixed_pre"] = _row(rows, lambda r: r["S_fixed_pre"])
    return summ


def run(ctx: Context) -> dict:
    from tqdm import tqdm

    sp = ctx.case.spec
    taus = _taus(ctx)
    rows = []
    for oc in tqdm(ctx.oc_set(ctx.cfg.delay_ocs, "--delay-ocs"), desc="e: delays",
                   disable=not ctx.cfg.progress):
        rows += _oc_rows(ctx, oc, taus)
    res = {"taus": taus, "rows": rows, "summary": _summary(rows, taus), "t_switch": sp.t_switch,
           "t_clear": sp.t_clear, "figures": [FIGURE]}
    _plot(ctx, res)
    return res


def _plot(ctx: Context, res: dict) -> None:
    fig, ax = plots.plt().subplots(1, 2, figsize=(12, 4.2))
    taus = res["taus"]
    s = res["summary"]
    ax[0].plot(taus, [s[f"{t:g}"]["mean_vs_fixed_pct"] for t in taus], "o-",
               label="ours: DIC at t_clear + tau")
    ax[0].axhline(s["loss"]["mean_vs_fixed_pct"], color="tab:red", ls=":",
                  label="ours: communication loss (no DC)")
    ax[0].axhline(s["fixed_pre"]["mean_vs_fixed_pct"], color="tab:green", ls="--",
                  label="ours: fixed set on from before the fault")
    if paper_case(ctx.case.case_id):
        pt = PAPER["delay_vs_fc_pct"]
        ax[0].plot(list(pt), list(pt.values()), "s--", color="k", label="paper")
    ax[0].axhline(0, color="k", lw=0.6)
    ax[0].set_xlabel("delay tau after fault clearing (s)")
    ax[0].set_ylabel("mean TA reduction vs fixed set (%)")
    ax[0].set_title("delay robustness (offline, batch engine)", fontsize=9)
    ax[0].grid(True, alpha=0.3)
    ax[0].legend(fontsize=7)
    rows = res["rows"]
    x = np.arange(len(rows))
    w = 0.8 / (len(taus) + 1)
    for i, t in enumerate(taus):
        ax[1].bar(x + (i - len(taus) / 2) * w,
                  [100 * (1 - r["S_dic"][f"{t:g}"] / r["S_fixed"]) for r in rows], w,
                  label=f"DIC, tau {t:g} s")
    ax[1].bar(x + (len(taus) / 2) * w, [100 * (1 - r["S_none"] / r["S_fixed"]) for r in rows], w,
              label="loss (no DC)", color="tab:gray")
    ax[1].plot(x, [100 * (1 - r["S_fixed_pre"] / r["S_fixed"]) for r in rows], "_", ms=14,
               mew=2, color="tab:green", label="fixed set on before the fault")
    ax[1].axhline(0, color="k", lw=0.6)
    plots.label_bars(ax[1], [f"{r['oc']} f{r['fault_bus']}" for r in rows],
                     "TA reduction vs fixed set (%)", "per event", tick_size=7, legend_size=6,
                     rotation=45)
    plots.save(fig, ctx.out / FIGURE)


def _paper_cell(k: str, wecc: bool) -> str:
    if not wecc:
        return "-"
    if k == "loss":
        return PAPER["delay_loss"]
    p = PAPER["delay_vs_fc_pct"].get(float(k)) if is_delay(k) else None
    return "-" if p is None else f"{p} %"


def render(res: dict, info: dict) -> list[str]:
    L = [f"Each event re-simulated with the batch engine: DIC's combination switched at t_clear + "
         f"tau (t_clear = {res['t_clear']} s), communication loss = nothing switched (no DC), the "
         f"fixed set switched at t_switch = {res['t_switch']} s (the paper's baseline) and, as "
         f"deployed in practice, on from before the fault; {len(res['rows'])} events.", "",
         "| scheme | mean red. vs fixed set at t_a | vs fixed set on before the fault | vs no DC "
         "| worse than fixed at t_a | worse than fixed before | worse than no DC "
         "| paper (vs fixed set) |", "|---|---:|---:|---:|---:|---:|---:|---|"]
    wecc = paper_case(info["case"])
    for k, s in res["summary"].items():
        name = f"DIC, tau = {k} s" if is_delay(k) else ROWS[k]
        pre = (f"{s['mean_vs_fixed_pre_pct']:+.1f} %" if "mean_vs_fixed_pre_pct" in s else "-")
        wpre = (f"{s['worse_than_fixed_pre']}/{s['n']}" if "worse_than_fixed_pre" in s else "-")
        L.append(f"| {name} | {s['mean_vs_fixed_pct']:+.1f} % | {pre} | "
                 f"{s['mean_vs_none_pct']:+.1f} % | {s['worse_than_fixed']}/{s['n']} | {wpre} | "
                 f"{s['worse_than_none']}/{s['n']} | {_paper_cell(k, wecc)} |")
    L += ["", f"![delay]({FIGURE})"]
    return L
