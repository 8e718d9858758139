"""Phase compensation and gain of a washout + lead-lag damping controller (the residue method).

The DC is ``P_mod = H(s) sig`` with ``H(s) = -K W(s) L1(s) L2(s)``, ``W = s Tw / (1 + s Tw)`` and
``L = (1 + s T1) / (1 + s T2)``; a mode with residue ``R`` moves by ``R H(lambda)`` to first order.
Compensation makes that shift point straight into the left half-plane; the sign of ``K`` covers
a rotation by 180 degrees, so a stage never has to give more than 45 degrees (two stages: 90).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

MAX_STAGE_DEG = 45.0


@dataclass(frozen=True)
class Compensation:
    sign: float  # sign of K
    phi_deg: float  # phase the lead-lag stages add at the mode's frequency
    stages: tuple[tuple[float, float], ...]  # (T1, T2) per stage, 0, 1 or 2 of them

    def T(self) -> dict[str, float]:
        """``T1..T4`` of the DC (unused stages 0: a pass-through)."""
        st = list(self.stages) + [(0.0, 0.0)] * (2 - len(self.stages))
        return {"T1": st[0][0], "T2": st[0][1], "T3": st[1][0], "T4": st[1][1]}


def washout(s: complex, Tw: float) -> complex:
    return s * Tw / (1 + s * Tw)


def leadlag(s: complex, stages) -> complex:
    out = 1.0 + 0j
    for T1, T2 in stages:
        out *= (1 + s * T1) / (1 + s * T2)
    return out


def transfer(s: complex, K: float, Tw: float, stages) -> complex:
    """``H(s)`` of the DC (P_mod per unit input signal)."""
    return -K * washout(s, Tw) * leadlag(s, stages)


def _wrap(deg: float) -> float:
    return (deg + 180.0) % 360.0 - 180.0


def stage(phi_deg: float, omega: float) -> tuple[float, float]:
    """One lead (phi > 0) or lag (phi < 0) stage giving ``phi`` at ``omega`` (rad/s)."""
    s = math.sin(math.radians(phi_deg))
    alpha = (1 + s) / (1 - s)
    T2 = 1.0 / (omega * math.sqrt(alpha))
    return alpha * T2, T2


def compensate(R: complex, mu: complex, Tw: float) -> Compensation:
    """Sign and stages that turn ``R H(mu)`` towards -180 degrees (pure damping)."""
    theta = math.degrees(np.angle(R * washout(mu, Tw)))  # angle of R W for K = +1 (shift -R W)
    phi = _wrap(-theta)
    sign = 1.0
    if abs(phi) > 90.0:
        sign, phi = -1.0, _wrap(phi + 180.0)
    omega = abs(mu.imag)
    n = 0 if abs(phi) < 1.0 else (1 if abs(phi) <= MAX_STAGE_DEG else 2)
    stages = tuple(stage(phi / n, omega) for _ in range(n)) if n else ()
    return Compensation(sign, phi, stages)


def shift(R: complex, mu: complex, K: float, Tw: float, stages) -> complex:
    """First-order eigenvalue shift of the mode."""
    return R * transfer(mu, K, Tw, stages)


def gain_for_damping(R: complex, mu: complex, comp: Compensation, Tw: float,
                     zeta_target: float, k_max: float = 1e9) -> float:
    """|K| that brings the mode to ``zeta_target`` on the first-order shift (``k_max`` if it
    cannot be reached below it)."""
    d = shift(R, mu, comp.sign, Tw, comp.stages)

    def err(k: float) -> float:
        lam = mu + k * d
        return -lam.real / abs(lam) - zeta_target

    if err(0.0) >= 0:
        return 0.0
    hi = 1.0
    while err(hi) < 0 and hi < k_max:
        hi *= 2.0
    if err(min(hi, k_max)) < 0:
        return k_max
    return float(brentq(err, 0.0, min(hi, k_max), xtol=1e-9 * hi))
