"""Oscillation energy and Total Action (paper eqs. 1-2), speeds relative to the centre of inertia.

    w_COI(t) = sum_j H_j w_j(t) / sum_j H_j
    E(t)     = sum_j H_j * w_s * (w_j(t) - w_COI(t))^2        (w in pu, w_s = 2*pi*f_n rad/s)
    S(tau)   = int_{t0}^{tau} E(t) dt,    S_inf = lim_{tau->inf} S(tau)

Everything is vectorised over time (axis 0 = time, axis 1 = machine) and over a leading batch axis
when present (``[..., T, p]``).
"""

from __future__ import annotations

import numpy as np

W_S_60HZ = 2.0 * np.pi * 60.0


def coi_speed(w: np.ndarray, H: np.ndarray) -> np.ndarray:
    """Centre-of-inertia speed ``[..., T]`` from machine speeds ``[..., T, p]`` and inertias ``[p]``."""
    w = np.asarray(w, float)
    H = np.asarray(H, float)
    return (w * H).sum(axis=-1) / H.sum()


def oscillation_energy(w: np.ndarray, H: np.ndarray, w_s: float = W_S_60HZ) -> np.ndarray:
    """E(t) ``[..., T]`` for speeds ``w`` ``[..., T, p]`` (pu) and inertia constants ``H`` ``[p]`` (s)."""
    w = np.asarray(w, float)
    H = np.asarray(H, float)
    if w.shape[-1] != H.shape[-1]:
        raise ValueError(f"speeds have {w.shape[-1]} machines, H has {H.shape[-1]}")
    dw = w - coi_speed(w, H)[..., None]
    return (H * w_s * dw**2).sum(axis=-1)


def action(t: np.ndarray, E: np.ndarray, t0: float | None = None) -> np.ndarray:
    """Running action S(tau) ``[..., T]``: trapezoidal integral of E from ``t0`` (default t[0]).

    S is 0 at samples with t <= t0; the interval containing ``t0`` is split at ``t0`` with E
    interpolated linearly, so the result does not depend on where the samples fall.
    """
    t = np.asarray(t, float)
    E = np.asarray(E, float)
    if t0 is None:
        t0 = float(t[0])
    # clip each interval [t_i, t_{i+1}] to [t0, inf)
    ta, tb = np.maximum(t[:-1], t0), np.maximum(t[1:], t0)
    frac_a = np.where(
        t[1:] > t[:-1], (ta - t[:-1]) / np.where(t[1:] > t[:-1], t[1:] - t[:-1], 1), 0
    )
    Ea = E[..., :-1] + frac_a * (E[..., 1:] - E[..., :-1])
    inc = 0.5 * (Ea + E[..., 1:]) * (tb - ta)
    S = np.zeros_like(E)
    S[..., 1:] = np.cumsum(inc, axis=-1)
    return S


def total_action(
    t: np.ndarray, E: np.ndarray, t0: float | None = None, t_end: float | None = None
) -> np.ndarray:
    """S at ``t_end`` (default: last sample) integrated from ``t0``: the finite-horizon S_inf."""
    t = np.asarray(t, float)
    E = np.asarray(E, float)
    if t_end is not None:
        keep = t <= t_end + 1e-12
        t, E = t[keep], E[..., keep]
    S = action(t, E, t0)
    return S[..., -1]


def total_action_from_speeds(
    t: np.ndarray,
    w: np.ndarray,
    H: np.ndarray,
    t0: float | None = None,
    t_end: float | None = None,
    w_s: float = W_S_60HZ,
) -> np.ndarray:
    """Convenience: S from speed trajectories ``[..., T, p]``."""
    return total_action(t, oscillation_energy(w, H, w_s), t0, t_end)


def total_action_inf_exponential(S_tau: float, E_tau: float, sigma: float) -> float:
    """Tail-corrected S_inf assuming E decays like exp(-2*sigma*t) after tau (sigma > 0, 1/s).

    E ~ |z|^2 exp(2*Re(lambda) t) for the slowest mode, so int_tau^inf E = E(tau) / (2 sigma).
    """
    if sigma <= 0:
        return float("inf")
    return float(S_tau + E_tau / (2.0 * sigma))
