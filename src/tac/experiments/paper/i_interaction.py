"""i. Interaction strength: how the fixed set, DIC and the best combination move as the DCs'
gains grow (independently tuned DCs, ``tac design dcs --k``), one report per DC design.

``run`` summarises this report's plant from sections a and e (the fixed set against no DC and
the events where it hurts, the headroom best - fixed, DIC against the best, MBC where computed,
DIC and the fixed set at each delay tau) and, with ``--heldout-model``, the ranking metrics of a
model trained without some OCs; ``render`` puts that beside the ``results/i.json`` of every report
named by ``--compare`` and says, from those numbers, where the fixed set starts to hurt and how
DIC's advantage compares with the paper's."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np

from tac.errors import ConfigError

from . import plots
from .config import CASE_DEFAULTS
from .context import Context
from .h_designs import heldout_metrics
from .reference import PAPER

TITLE = "Interaction strength: independently tuned DCs, gain by gain"
FIGURE = "i_interaction.png"
_HURT = 1 + 1e-12  # worse than no DC beyond float noise


def _stored(ctx: Context, key: str) -> dict | None:
    p = ctx.out / "results" / f"{key}.json"
    return json.loads(p.read_text()) if p.is_file() else None


def gain_factor(design: str) -> float | None:
    """k of an independently tuned design (``<name>-k<k>``), else None."""
    m = re.search(r"-k([0-9.]+)$", design or "")
    return float(m.group(1)) if m else None


def event_rows(rows: list[dict]) -> dict:
    """The fixed set against no DC, the headroom and DIC against the best over section a's rows."""
    red = {s: np.array([r["reduction_pct"][s] for r in rows]) for s in ("fixed set", "DIC",
                                                                      "best")}
    hurt = [{"oc": r["oc"], "fault_bus": r["fault_bus"],
             "fixed_red_pct": r["reduction_pct"]["fixed set"]} for r in rows
            if r["S"]["fixed set"] > r["S"]["no DC"] * _HURT]
    reg = np.array([r["dic_regret_pct"] for r in rows])
    return {"n": len(rows), "fixed_hurts": len(hurt), "hurt_events": hurt,
            "fixed_worst_pct": float(red["fixed set"].min()),
            "headroom_mean_pts": float(np.mean(red["best"] - red["fixed set"])),
            "headroom_max_pts": float(np.max(red["best"] - red["fixed set"])),
            "dic_minus_fixed_mean_pts": float(np.mean(red["DIC"] - red["fixed set"])),
            "dic_gap_to_best_mean_pts": float(np.mean(red["best"] - red["DIC"])),
            "dic_top1": int(sum(r["codes"]["DIC"] == r["codes"]["best"] for r in rows)),
            "dic_regret_mean_pct": float(reg.mean()), "dic_regret_max_pct": float(reg.max()),
            "dic_worse_than_fixed": int(sum(r["S"]["DIC"] > r["S"]["fixed set"] * _HURT
                                            for r in rows))}


def run(ctx: Context) -> dict:
    a = _stored(ctx, "a")
    if a is None:
        raise ConfigError("section i needs section a's results: run --sections a,e,i")
    e = _stored(ctx, "e")
    from .context import oc_key
    from .schemes import scheme_row

    every = [scheme_row(ctx, ev) for ev in sorted(ctx.events.values(),
                                                  key=lambda v: (oc_key(v.oc_name), v.bus))]
    path = ctx.cfg.heldout_model or CASE_DEFAULTS.get(ctx.case.case_id, {}).get("heldout_model")
    design = ctx.case.design or "(case file)"
    res = {"design": design, "k": gain_factor(design), "case": ctx.case.name,
           "case_hash": ctx.case.hash, "data": str(ctx.cfg.data), "model": str(ctx.cfg.model),
           "gains": {d.id: d.K for d in ctx.case.dcs}, "base_oc": a["base_oc"],
           "n_events": a["n_events"], "n_combos": 2**ctx.n_c, "ocs": sorted({r["oc"] for r in every}, key=oc_key),
           "summary_all": a["summary_all"], "summary_mbc_events": a.get("summary_mbc_events"),
           "events_all": event_rows(every), "events_base": event_rows(a["rows_base"]),
           "paper_faults": {str(r["fault_bus"]): r["reduction_pct"] for r in a["rows_paper"]},
           "delay": _delay(e), "heldout": None, "cv": _cv(ctx.model.info),
           "compare": [c.strip() for c in ctx.cfg.compare.split(",") if c.strip()],
           "figures": [FIGURE]}
    if path and Path(path).exists():
        try:
            res["heldout"] = heldout_metrics(ctx, path)
        except ConfigError:
            if ctx.cfg.heldout_model:
                raise
    designs = _designs(res)[0]
    _plot(ctx, designs)
    return res


def _cv(info: dict) -> dict | None:
    """The chosen config's cross-validation on validation events (``tac train --folds``)."""
    cv = info.get("cv") or []
    if not cv:
        return None
    best = max(cv, key=lambda r: r["score"])
    v = best["val"]
    return {"folds": info.get("cv_folds"), "group_by": info.get("cv_group_by"),
            "configs": len(cv), "label": best["label"], "spearman": v["mean_spearman"],
            "top1": v["mean_top1"], "regret_pct": 100 * v["mean_regret"],
            "max_regret_pct": 100 * v["max_regret"], "mape_pct": 100 * v["mean_mape"]}


def _delay(e: dict | None) -> dict | None:
    if not e:
        return None
    s = e["summary"]
    return {"taus": e["taus"], "n": s["loss"]["n"],
            "dic_vs_fixed_pct": {k: s[k]["mean_vs_fixed_pct"] for k in s if _is_tau(k)},
            "dic_vs_none_pct": {k: s[k]["mean_vs_none_pct"] for k in s if _is_tau(k)},
            "dic_worse_than_fixed": {k: s[k]["worse_than_fixed"] for k in s if _is_tau(k)},
            "loss_vs_fixed_pct": s["loss"]["mean_vs_fixed_pct"],
            "fixed_pre_vs_fixed_pct": s["fixed_pre"]["mean_vs_fixed_pct"]}


def _is_tau(key: str) -> bool:
    from .e_delay import is_delay

    return is_delay(key)


def _designs(res: dict) -> tuple[list[dict], list[str]]:
    """This report's result and every --compare report's, ordered by k (others last)."""
    designs, missing = [res], []
    for c in res.get("compare", []):
        p = Path(c) / "results" / "i.json"
        (designs.append(json.loads(p.read_text())) if p.is_file() else missing.append(c))
    designs.sort(key=lambda d: (d.get("k") is None, d.get("k") or 0.0, d["design"]))
    return designs, missing


def _plot(ctx: Context, designs: list[dict]) -> None:
    fig, ax = plots.plt().subplots(2, 2, figsize=(12, 8))
    labels = [d["design"] for d in designs]
    series = {s: [d["summary_all"][f"mean_red_{s}"] for d in designs]
              for s in ("fixed set", "DIC", "best")}
    plots.bar_reductions(ax[0, 0], labels, series, "every event: mean TA reduction vs no DC")
    x = np.arange(len(designs))
    ax[0, 1].bar(x - 0.2, [d["events_all"]["headroom_mean_pts"] for d in designs], 0.4,
                 label="headroom: best - fixed set")
    ax[0, 1].bar(x + 0.2, [d["events_all"]["dic_minus_fixed_mean_pts"] for d in designs], 0.4,
                 label="DIC - fixed set")
    hurts = ", ".join(f"{d['events_all']['fixed_hurts']}/{d['events_all']['n']}" for d in designs)
    plots.label_bars(ax[0, 1], labels, "mean points of TA reduction",
                     f"every event; fixed set worse than no DC on {hurts}", rotation=20)
    faults = sorted({f for d in designs for f in d["paper_faults"]}, key=int)
    series = {f"{s}, fault {f}": [d["paper_faults"].get(f, {}).get(s, np.nan) for d in designs]
              for f in faults for s in ("fixed set", "DIC")}
    plots.bar_reductions(ax[1, 0], labels, series,
                         f"the paper's faults at {designs[0]['base_oc']} (paper: DIC 73.5 / 64.9 "
                         "%, fixed 19.6 / -18.8 %)")
    for d in designs:
        dl = d.get("delay")
        if dl:
            t = [float(k) for k in dl["dic_vs_fixed_pct"]]
            ax[1, 1].plot(t, list(dl["dic_vs_fixed_pct"].values()), "o-", label=d["design"])
    pt = PAPER["delay_vs_fc_pct"]
    ax[1, 1].plot(list(pt), list(pt.values()), "s--", color="k", label="paper")
    ax[1, 1].axhline(0, color="k", lw=0.6)
    ax[1, 1].set_xlabel("delay tau after fault clearing (s)")
    ax[1, 1].set_ylabel("DIC: mean TA reduction vs fixed set (%)")
    ax[1, 1].set_title("DIC switched at t_clear + tau (delay events)", fontsize=9)
    ax[1, 1].grid(True, alpha=0.3)
    ax[1, 1].legend(fontsize=7)
    plots.save(fig, ctx.out / FIGURE)


def _pf(d: dict, f: str, s: str) -> str:
    r = d["paper_faults"].get(f)
    return f"{r[s]:+.1f}" if r and s in r else "-"


def findings(designs: list[dict]) -> list[str]:
    """What the sweep shows, said from its numbers."""
    L = []
    swept = [d for d in designs if d.get("k") is not None]
    if swept:
        first = next((d for d in swept if d["events_all"]["fixed_hurts"] > 0), None)
        if first is None:
            L.append(f"- The fixed set hurts on no event at any k up to {swept[-1]['k']:g} "
                     f"({swept[-1]['events_all']['n']} events each): with each DC tuned alone "
                     "and kept stable alone and linear, switching the fixed set on never costs "
                     "Total Action on these events.")
        else:
            ev = ", ".join(f"{h['oc']} f{h['fault_bus']} ({h['fixed_red_pct']:+.1f} %)"
                           for h in first["events_all"]["hurt_events"][:6])
            L.append(f"- The fixed set starts to hurt at k = {first['k']:g}: worse than no DC on "
                     f"{first['events_all']['fixed_hurts']}/{first['events_all']['n']} events "
                     f"({ev}).")
        L.append("- By k (" + ", ".join(f"{d['k']:g}" for d in swept) + "): events where the "
                 "fixed set is worse than no DC " + ", ".join(
                     f"{d['events_all']['fixed_hurts']}/{d['events_all']['n']}" for d in swept)
                 + "; fixed set vs no DC " + ", ".join(
                     f"{d['summary_all']['mean_red_fixed set']:+.1f}" for d in swept)
                 + " %; headroom best - fixed " + ", ".join(
                     f"{d['events_all']['headroom_mean_pts']:.1f}" for d in swept)
                 + " points; DIC - fixed " + ", ".join(
                     f"{d['events_all']['dic_minus_fixed_mean_pts']:+.1f}" for d in swept)
                 + " points (mean over every event).")
    p = PAPER["ta"]
    want = [p[f]["DIC"][1] - p[f]["fixed set"][1] for f in (157, 69)]
    adv = {d["design"]: [d["paper_faults"][f]["DIC"] - d["paper_faults"][f]["fixed set"]
                         for f in ("157", "69")]
           for d in designs if {"157", "69"} <= set(d["paper_faults"])}
    if adv:
        L.append("- DIC - fixed set at faults 157 / 69 (points of TA reduction): " + "; ".join(
            f"`{n}` {a[0]:+.1f} / {a[1]:+.1f}" for n, a in adv.items())
            + f". The paper's is {want[0]:+.1f} / {want[1]:+.1f} (DIC "
            f"{p[157]['DIC'][1]} / {p[69]['DIC'][1]} % against fixed "
            f"{p[157]['fixed set'][1]} / {p[69]['fixed set'][1]} %).")
        top = [max(a[i] for a in adv.values()) for i in (0, 1)]
        reached = all(t >= w for t, w in zip(top, want, strict=True))
        L.append(f"- DIC's advantage {'reaches' if reached else 'does not reach'} the paper's: "
                 f"at most {top[0]:+.1f} / {top[1]:+.1f} points over these designs.")
    return L


def _bullets(designs: list[dict], key: str, intro: str, line) -> list[str]:
    """A paragraph and one bullet per design that has ``key`` (``line`` of its value)."""
    got = [d for d in designs if d.get(key)]
    return ["", intro, ""] + [f"- `{d['design']}`: {line(d[key])}" for d in got] if got else []


def render(res: dict, info: dict) -> list[str]:
    designs, missing = _designs(res)
    L = ["One report per DC design (its own plant, data set and DIC model; MBC only where "
         "section a computed it). Every event of each design's data set: the fixed set against no "
         "DC and how often it is worse, the headroom (best combination minus fixed set, mean "
         "points of TA reduction), DIC against the fixed set and the best (top-1, regret); DIC's "
         "switching delay rows come from section e (DIC's combination switched at t_clear + tau, "
         "batch engine, mean reduction vs the fixed set switched at t_a).", "",
         "| DC design | k | events | fixed set vs no DC | fixed worse than no DC | worst fixed "
         "| best | headroom best - fixed (mean / max pts) | DIC vs no DC | DIC - fixed (pts) "
         "| DIC top-1 | DIC regret mean / max | DIC worse than fixed | MBC |",
         "|---|---:|---:|---:|---:|---:|---:|---|---:|---:|---:|---|---:|---|"]
    for d in designs:
        s, ev, m = d["summary_all"], d["events_all"], d.get("summary_mbc_events") or {}
        mbc = (f"{m['mean_red_MBC']:+.1f} % (DIC {m['mean_red_DIC']:+.1f} %, {m['n']} events)"
               if "mean_red_MBC" in m else "not computed")
        k = "-" if d.get("k") is None else f"{d['k']:g}"
        L.append(f"| `{d['design']}` | {k} | "
                 f"{ev['n']} | {s['mean_red_fixed set']:+.1f} % | {ev['fixed_hurts']}/{ev['n']} "
                 f"| {ev['fixed_worst_pct']:+.1f} % | {s['mean_red_best']:+.1f} % | "
                 f"{ev['headroom_mean_pts']:.1f} / {ev['headroom_max_pts']:.1f} | "
                 f"{s['mean_red_DIC']:+.1f} % | {ev['dic_minus_fixed_mean_pts']:+.1f} | "
                 f"{ev['dic_top1']}/{ev['n']} | {ev['dic_regret_mean_pct']:.2f} / "
                 f"{ev['dic_regret_max_pct']:.2f} % | {ev['dic_worse_than_fixed']}/{ev['n']} | "
                 f"{mbc} |")
    faults = sorted({f for d in designs for f in d["paper_faults"]}, key=int)
    L += ["", f"The paper's faults at {res['base_oc']} (reduction vs no DC: fixed set / DIC / "
          "best; paper: fixed 19.6 / -18.8 %, DIC 73.5 / 64.9 % on faults 157 / 69):", "",
          "| DC design | " + " | ".join(f"fault {f}" for f in faults) + " |",
          "|---|" + "---|" * len(faults)]
    for d in designs:
        L.append(f"| `{d['design']}` | " + " | ".join(
            f"{_pf(d, f, 'fixed set')} / {_pf(d, f, 'DIC')} / {_pf(d, f, 'best')} %"
            for f in faults) + " |")
    taus = sorted({t for d in designs if d.get("delay") for t in d["delay"]["dic_vs_fixed_pct"]},
                  key=float)
    if taus:
        L += ["", "Delay rows (section e, its events; mean TA reduction vs the fixed set switched "
              "at t_a; paper: +41.4 % at 0.149 s, +23.8 % at 2 s):", "",
              "| DC design | events | " + " | ".join(f"DIC, tau = {t} s" for t in taus)
              + " | communication loss | fixed set on before the fault |",
              "|---|---:|" + "---:|" * (len(taus) + 2)]
        for d in designs:
            dl = d.get("delay")
            if not dl:
                L.append(f"| `{d['design']}` | - |" + " - |" * (len(taus) + 2))
                continue
            L.append(f"| `{d['design']}` | {dl['n']} | " + " | ".join(
                f"{dl['dic_vs_fixed_pct'][t]:+.1f} % ({dl['dic_worse_than_fixed'][t]} worse)"
                if t in dl["dic_vs_fixed_pct"] else "-" for t in taus)
                + f" | {dl['loss_vs_fixed_pct']:+.1f} % | {dl['fixed_pre_vs_fixed_pct']:+.1f} % |")
    L += _bullets(designs, "cv", "Each DIC model's cross-validation (`tac train --folds`, the "
                  "chosen config, mean over the folds' validation events, which the fold's model "
                  "did not see): Spearman, top-1, regret mean / max, MAPE. DIC above is that "
                  "config retrained on every event (in-sample decisions, as the shipped model's "
                  "section a):", lambda c: (
                      f"{c['folds']} folds grouped by {c['group_by']}, {c['configs']} configs: "
                      f"Spearman {c['spearman']:.3f}, top-1 {100 * c['top1']:.0f} %, regret "
                      f"{c['regret_pct']:.2f} / {c['max_regret_pct']:.2f} %, MAPE "
                      f"{c['mape_pct']:.1f} % ({c['label']})."))
    L += _bullets(designs, "heldout", "Held-out OCs (`--heldout-model`, a model trained without "
                  "them): Spearman mean / min, top-1, regret mean / max:", lambda h: (
                      f"{h['spearman_mean']:.3f} / {h['spearman_min']:.3f}, "
                      f"{100 * h['top1']:.0f} %, {h['regret_mean_pct']:.2f} / "
                      f"{h['regret_max_pct']:.2f} % ({h['n']} events of this data set; model "
                      f"`{h['model']}`, split {h['split']})."))
    hurt = [(d["design"], h) for d in designs for h in d["events_all"]["hurt_events"]]
    if hurt:
        L += ["", "Events where the fixed set is worse than no DC: " + "; ".join(
            f"`{n}` {h['oc']} f{h['fault_bus']} {h['fixed_red_pct']:+.1f} %" for n, h in hurt)
            + "."]
    L += ["", "**What the sweep shows.**", "", *findings(designs), ""]
    L += [f"- `{d['design']}`: data `{d['data']}` ({', '.join(d['ocs'])}: {d['n_events']} events "
          f"x {d.get('n_combos', '?')} combinations), model `{d['model']}`, case hash "
          f"{d['case_hash'][:12]}." for d in designs]
    for c in missing:
        L += [f"- `{c}`: no `results/i.json` there (run `tac experiment paper --sections a,e,i` "
              "on that design first)."]
    return L
