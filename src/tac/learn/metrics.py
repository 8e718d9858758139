"""Per-event ranking and coordination metrics of a TA approximator.

For one event with valid combinations k (true S_k, estimate S_hat_k):
- spearman, kendall: rank correlation of S_hat and S over the event's combinations
- top1: the chosen combination argmin S_hat is the true best argmin S
- regret: S(chosen) / S(best) - 1
- mape: mean |S_hat - S| / S
- red_vs_none: 1 - S(chosen) / S(all DCs off); red_fixed_vs_none: the same for the fixed set
- red_vs_fixed: 1 - S(chosen) / S(fixed set); beats_fixed: S(chosen) <= S(fixed set)
"""

from __future__ import annotations

import warnings

import numpy as np
from scipy import stats

KEYS = (
    "spearman",
    "kendall",
    "top1",
    "regret",
    "mape",
    "red_vs_none",
    "red_fixed_vs_none",
    "red_best_vs_none",
    "red_vs_fixed",
    "beats_fixed",
)


def event_metrics(
    S: np.ndarray, S_hat: np.ndarray, mask: np.ndarray, i_none: int = -1, i_fixed: int = -1
) -> dict[str, float]:
    """Metrics of one event (1-D arrays over the same combination columns)."""
    m = mask & np.isfinite(S) & np.isfinite(S_hat)
    s, sh = S[m], S_hat[m]
    nan = float("nan")
    out = dict.fromkeys(KEYS, nan)
    if s.size < 2:
        return out
    cols = np.nonzero(m)[0]
    chosen, best = int(np.argmin(sh)), int(np.argmin(s))
    with warnings.catch_warnings():  # a constant prediction has no defined rank correlation: 0
        warnings.simplefilter("ignore", stats.ConstantInputWarning)
        rho = stats.spearmanr(sh, s).statistic
        tau = stats.kendalltau(sh, s).statistic
    out.update(
        spearman=float(rho) if np.isfinite(rho) else 0.0,
        kendall=float(tau) if np.isfinite(tau) else 0.0,
        top1=float(chosen == best),
        regret=float(s[chosen] / s[best] - 1.0),
        mape=float(np.mean(np.abs(sh - s) / s)),
    )
    out["chosen_col"] = float(cols[chosen])
    out["best_col"] = float(cols[best])
    if i_none >= 0 and m[i_none]:
        out["red_vs_none"] = float(1.0 - s[chosen] / S[i_none])
        out["red_best_vs_none"] = float(1.0 - s[best] / S[i_none])
        if i_fixed >= 0 and m[i_fixed]:
            out["red_fixed_vs_none"] = float(1.0 - S[i_fixed] / S[i_none])
    if i_fixed >= 0 and m[i_fixed]:
        out["red_vs_fixed"] = float(1.0 - s[chosen] / S[i_fixed])
        out["beats_fixed"] = float(s[chosen] <= S[i_fixed] * (1 + 1e-12))
    return out


def table_metrics(
    S: np.ndarray, S_hat: np.ndarray, mask: np.ndarray, i_none: int = -1, i_fixed: int = -1
) -> list[dict[str, float]]:
    return [event_metrics(S[e], S_hat[e], mask[e], i_none, i_fixed) for e in range(S.shape[0])]


def summarize(rows: list[dict[str, float]]) -> dict[str, float]:
    """Means (and the median regret) over events, ignoring NaN."""
    out: dict[str, float] = {"n_events": float(len(rows))}
    for k in KEYS:
        v = np.array([r.get(k, np.nan) for r in rows], float)
        v = v[np.isfinite(v)]
        out[f"mean_{k}"] = float(v.mean()) if v.size else float("nan")
    reg = np.array([r["regret"] for r in rows], float)
    reg = reg[np.isfinite(reg)]
    out["median_regret"] = float(np.median(reg)) if reg.size else float("nan")
    out["max_regret"] = float(reg.max()) if reg.size else float("nan")
    sp = np.array([r["spearman"] for r in rows], float)
    sp = sp[np.isfinite(sp)]
    out["min_spearman"] = float(sp.min()) if sp.size else float("nan")
    return out


def spearman(a: np.ndarray, b: np.ndarray) -> float:
    """Spearman of a and b over the entries finite in both; NaN where it is undefined (constant
    input), unlike event_metrics, which scores a constant prediction 0."""
    m = np.isfinite(a) & np.isfinite(b)
    return float(stats.spearmanr(np.asarray(a)[m], np.asarray(b)[m]).statistic)
