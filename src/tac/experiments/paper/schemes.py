"""Each scheme's pick and simulated S per event, and summaries over events (sections a, b)."""

from __future__ import annotations

from typing import Any

import numpy as np

from .context import Context, EventView

SCHEMES = ("no DC", "fixed set", "DIC", "MBC", "best")
_TOL = 1 + 1e-12  # "no worse than" allows float noise


def scheme_row(ctx: Context, ev: EventView) -> dict:
    """Codes, simulated S (from the dataset) and reduction vs no DC of every scheme."""
    d = ctx.coord.decide(ev.y0)
    S = ev.S
    codes = {"no DC": 0, "fixed set": ctx.fixed_code, "DIC": d.code,
             "best": int(np.nanargmin(S))}
    mbc = ctx.mbc_rows.get(ev.event_id)
    if mbc is not None and "mbc" in mbc:
        codes["MBC"] = int(mbc["mbc"])
    S_of = {k: float(S[c]) for k, c in codes.items()}
    red = {k: float(100 * (1 - v / S_of["no DC"])) for k, v in S_of.items()}
    return {
        "event_id": ev.event_id, "oc": ev.oc_name, "fault_bus": ev.bus, "codes": codes,
        "S": S_of, "reduction_pct": red,
        "dic_regret_pct": float(100 * (S_of["DIC"] / S_of["best"] - 1)),
        "dic_vs_fixed_pct": float(100 * (1 - S_of["DIC"] / S_of["fixed set"])),
        "S_hat": [float(v) for v in d.S_hat_all],
    }


def worse(r: dict, a: str, b: str) -> bool:
    """Scheme a's S is above scheme b's in row r."""
    return r["S"][a] > r["S"][b] * _TOL


def no_worse(r: dict, a: str, b: str) -> bool:
    """Scheme a's S is at most scheme b's in row r (False where either is NaN)."""
    return r["S"][a] <= r["S"][b] * _TOL


def summarise(rows: list[dict]) -> dict:
    """Mean reductions, DIC's (and MBC's) top-1 counts, wins and regrets over scheme rows."""
    if not rows:
        return {}
    out: dict[str, Any] = {"n": len(rows)}
    for s in SCHEMES:
        if all(s in r["reduction_pct"] for r in rows):  # a mean over a subset would mislead
            out[f"mean_red_{s}"] = float(np.mean([r["reduction_pct"][s] for r in rows]))
    out["dic_top1"] = int(sum(r["codes"]["DIC"] == r["codes"]["best"] for r in rows))
    out["dic_beats_fixed"] = int(sum(no_worse(r, "DIC", "fixed set") for r in rows))
    out["dic_worse_than_none"] = int(sum(worse(r, "DIC", "no DC") for r in rows))
    out["fixed_worse_than_none"] = int(sum(worse(r, "fixed set", "no DC") for r in rows))
    reg = [r["dic_regret_pct"] for r in rows]
    out["dic_mean_regret_pct"] = float(np.mean(reg))
    out["dic_median_regret_pct"] = float(np.median(reg))
    out["dic_max_regret_pct"] = float(np.max(reg))
    m = [r for r in rows if "MBC" in r["codes"]]
    if m and len(m) == len(rows):
        out["n_mbc"] = len(m)
        out["mbc_top1"] = int(sum(r["codes"]["MBC"] == r["codes"]["best"] for r in m))
        out["dic_beats_mbc"] = int(sum(no_worse(r, "DIC", "MBC") for r in m))
        out["mbc_mean_regret_pct"] = float(np.mean([100 * (r["S"]["MBC"] / r["S"]["best"] - 1)
                                                    for r in m]))
    return out
