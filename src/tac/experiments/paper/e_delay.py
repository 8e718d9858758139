"""e. Delay robustness, offline: DIC switched at t_clear + tau, communication loss, fixed set;
with a delay-aware model (``--delay-model``), its decision for each tau beside delay-blind DIC."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from tac.combos import all_combos
from tac.errors import ConfigError
from tac.learn.data import switch_delay

from . import plots
from .config import CASE_DEFAULTS, floats, ints
from .context import Context
from .reference import PAPER, paper_case

TITLE = "Delay robustness against the fixed set"
FIGURE = "e_delay.png"
# summary rows other than DIC at a delay
ROWS = {"loss": "communication loss (no DC)",
        "fixed_pre": "fixed set on from before the fault (as deployed)"}


AWARE = "aware:"  #: summary key prefix of delay-aware DIC at a delay (aware:<tau>)
BEST = "best:"  #: summary key prefix of the best combination for a delay (best:<tau>)


def is_delay(key: str) -> bool:
    """Whether summary row `key` is delay-blind DIC switched at t_clear + tau (key = tau)."""
    return key not in ROWS and not key.startswith((AWARE, BEST))


def row_name(key: str) -> str:
    if key.startswith(AWARE):
        return f"delay-aware DIC, tau = {key[len(AWARE):]} s"
    if key.startswith(BEST):
        return f"best combination for tau = {key[len(BEST):]} s (oracle)"
    return f"DIC, tau = {key} s" if is_delay(key) else ROWS[key]


def delay_model(ctx: Context):
    """The delay-aware model of section e (--delay-model, else the case's default if present),
    or None (also for ``--delay-model none``)."""
    if ctx.cfg.delay_model == "none":
        return None
    path = ctx.cfg.delay_model or CASE_DEFAULTS.get(ctx.case.case_id, {}).get("delay_model")
    if not path or (not ctx.cfg.delay_model and not Path(path).exists()):
        return None
    model = ctx.other_model(path, "--delay-model")
    if not model.delay_aware:
        raise ConfigError(f"--delay-model {path}: model {model.model_id!r} does not take the "
                          "switching delay (train it on data sets of several --t-switch)")
    return path, model


def _taus(ctx: Context) -> list[float]:
    sp = ctx.case.spec
    taus = floats(ctx.cfg.delays, "--delays")
    bad = [t for t in taus if not 0 <= t < sp.t_end - sp.t_clear]
    if bad:
        raise ConfigError(f"--delays: {bad} outside [0, t_end - t_clear)")
    return taus


def _oc_rows(ctx: Context, oc: str, taus: list[float], aware=None) -> list[dict]:
    """S of no DC, the fixed set and DIC (at t_switch and at each t_clear + tau) per fault;
    with ``aware`` (a Coordinator of a delay-aware model) its pick for each tau too."""
    from tac.grid.batch import run_events
    from tac.grid.fault import Fault

    sp, nc = ctx.case.spec, all_combos(ctx.n_c)
    only = ints(ctx.cfg.delay_faults, "--delay-faults")
    evs = [ctx.event(oc, b) for b in (only or ctx.faults(oc))]
    faults = [Fault(**ev.fault) for ev in evs]
    dic = [ctx.coord.decide(ev.y0).code for ev in evs]
    uniq = sorted(set(dic))
    picks = {tau: [aware.decide(ev.y0, delay=tau).code for ev in evs] for tau in taus} \
        if aware is not None else {}
    plant = ctx.plant(oc)
    ref_codes = list(dict.fromkeys([0, ctx.fixed_code] + uniq))
    ref = run_events(plant, faults, nc[ref_codes], t_switch=sp.t_switch, raise_pre=False)
    # every combination at each tau: DIC's picks and the best combination for that delay
    per_tau = {tau: run_events(plant, faults, nc, t_switch=sp.t_clear + tau, raise_pre=False)
               for tau in taus}
    fixed = nc[[ctx.fixed_code]]
    pre = run_events(plant, faults, fixed, t_switch=sp.t_switch, raise_pre=False,
                     pre_combo=fixed[0])
    rows = []
    for i, ev in enumerate(evs):
        S_none = float(ref[i].S[ref_codes.index(0)])
        d = {f"{tau:g}": float(per_tau[tau][i].S[dic[i]]) for tau in taus}
        extra = {"S_best": {f"{tau:g}": float(np.nanmin(per_tau[tau][i].S)) for tau in taus}}
        if picks:
            extra.update(aware={f"{tau:g}": picks[tau][i] for tau in taus},
                         S_aware={f"{tau:g}": float(per_tau[tau][i].S[picks[tau][i]])
                                  for tau in taus})
        rows.append({**extra, "oc": oc, "fault_bus": ev.bus, "dic": dic[i], "S_none": S_none,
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
    if rows and "S_aware" in rows[0]:
        summ.update({f"{AWARE}{tau:g}": _row(rows, lambda r, k=f"{tau:g}": r["S_aware"][k])
                     for tau in taus})
    if rows and "S_best" in rows[0]:
        summ.update({f"{BEST}{tau:g}": _row(rows, lambda r, k=f"{tau:g}": r["S_best"][k])
                     for tau in taus})
    summ["loss"] = _row(rows, lambda r: r["S_none"])
    summ["fixed_pre"] = _row(rows, lambda r: r["S_fixed_pre"])
    return summ


def run(ctx: Context) -> dict:
    from tqdm import tqdm

    sp = ctx.case.spec
    from tac.coordinate import Coordinator

    taus = _taus(ctx)
    dm = delay_model(ctx)
    aware = Coordinator(dm[1], threads=1) if dm else None
    rows = []
    for oc in tqdm(ctx.oc_set(ctx.cfg.delay_ocs, "--delay-ocs"), desc="e: delays",
                   disable=not ctx.cfg.progress):
        rows += _oc_rows(ctx, oc, taus, aware)
    res = {"taus": taus, "rows": rows, "summary": _summary(rows, taus), "t_switch": sp.t_switch,
           "t_clear": sp.t_clear, "figures": [FIGURE],
           "model": {"id": ctx.model.model_id,  # (models made before the record: their set's)
                     "switch_delays": ctx.model.switch_delays or [switch_delay(ctx.ds.meta)]},
           "delay_model": {"path": dm[0], "id": dm[1].model_id,
                           "switch_delays": dm[1].switch_delays} if dm else None}
    _plot(ctx, res)
    return res


def _plot(ctx: Context, res: dict) -> None:
    fig, ax = plots.plt().subplots(1, 2, figsize=(12, 4.2))
    taus = res["taus"]
    s = res["summary"]
    ax[0].plot(taus, [s[f"{t:g}"]["mean_vs_fixed_pct"] for t in taus], "o-",
               label="ours: DIC at t_clear + tau")
    if res.get("delay_model"):
        ax[0].plot(taus, [s[f"{AWARE}{t:g}"]["mean_vs_fixed_pct"] for t in taus], "^-",
                   color="tab:purple", label="ours: delay-aware DIC at t_clear + tau")
    if f"{BEST}{taus[0]:g}" in s:
        ax[0].plot(taus, [s[f"{BEST}{t:g}"]["mean_vs_fixed_pct"] for t in taus], "v:",
                   color="tab:gray", label="ours: best combination for tau (oracle)")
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
    L = [f"Each event re-simulated with the batch engine, every combination at each tau: DIC's "
         f"combination switched at t_clear + tau (t_clear = {res['t_clear']} s), the best "
         f"combination for that tau (oracle), communication loss = nothing switched (no DC), the "
         f"fixed set switched at t_switch = {res['t_switch']} s (the paper's baseline) and, as "
         f"deployed in practice, on from before the fault; {len(res['rows'])} events.", "",
         "| scheme | mean red. vs fixed set at t_a | vs fixed set on before the fault | vs no DC "
         "| worse than fixed at t_a | worse than fixed before | worse than no DC "
         "| paper (vs fixed set) |", "|---|---:|---:|---:|---:|---:|---:|---|"]
    wecc = paper_case(info["case"])
    dm = res.get("delay_model")
    if dm:
        L[0] += (f" Delay-blind DIC is `{res['model']['id']}` (trained for switching at "
                 f"{res['model']['switch_delays']} s after clearing: one pick per event); "
                 f"delay-aware DIC is `{dm['id']}` (`{dm['path']}`, trained on switching delays "
                 f"{dm['switch_delays']} s), asked for each tau (clipped to that range).")
    for k, s in res["summary"].items():
        name = row_name(k)
        pre = (f"{s['mean_vs_fixed_pre_pct']:+.1f} %" if "mean_vs_fixed_pre_pct" in s else "-")
        wpre = (f"{s['worse_than_fixed_pre']}/{s['n']}" if "worse_than_fixed_pre" in s else "-")
        L.append(f"| {name} | {s['mean_vs_fixed_pct']:+.1f} % | {pre} | "
                 f"{s['mean_vs_none_pct']:+.1f} % | {s['worse_than_fixed']}/{s['n']} | {wpre} | "
                 f"{s['worse_than_none']}/{s['n']} | {_paper_cell(k, wecc)} |")
    L += ["", f"![delay]({FIGURE})"]
    return L
