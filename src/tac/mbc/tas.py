"""Total Action Sensitivities (paper eq. 4) and the MBC switching law.

The switching variables are relaxed to q_k in [0, 1] (q scales P_osc in the DC model, so A(q) is
defined for any real q) and dS/dq_k is the derivative of eq. 3 at the current status q0, here by a
one-sided finite difference of step ``h`` on the linearised model (forward from q_k = 0, backward
from q_k = 1). ``discrete_sensitivities`` gives the status-to-status difference instead.
Law: switch on (0 -> 1) where dS/dq_k < 0, off (1 -> 0) where dS/dq_k > 0, else keep.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

SFun = Callable[[np.ndarray], float]  # S(q) for a relaxed status vector


def sensitivities(S_of_q: SFun, q0: np.ndarray, h: float = 0.02,
                  S0: float | None = None) -> np.ndarray:
    """dS/dq_k [n_c] at ``q0`` by one-sided finite differences inside [0, 1]."""
    q0 = np.asarray(q0, float)
    S0 = S_of_q(q0) if S0 is None else S0
    out = np.empty(q0.size)
    for k in range(q0.size):
        step = h if q0[k] + h <= 1.0 else -h
        q = q0.copy()
        q[k] += step
        out[k] = (S_of_q(q) - S0) / step
    return out


def discrete_sensitivities(S_of_q: SFun, q0: np.ndarray,
                           S0: float | None = None) -> np.ndarray:
    """S(q_k = 1) - S(q_k = 0), the others at q0: the finite difference between statuses."""
    q0 = np.asarray(q0, float)
    S0 = S_of_q(q0) if S0 is None else S0
    out = np.empty(q0.size)
    for k in range(q0.size):
        q = q0.copy()
        q[k] = 1.0 - np.round(q0[k])
        d = S_of_q(q) - S0
        out[k] = d if q[k] == 1.0 else -d
    return out


def switching_law(tas: np.ndarray, q0: np.ndarray) -> np.ndarray:
    """On where the TAS is negative, off where positive, unchanged where zero (uint8)."""
    q = np.round(np.asarray(q0, float)).astype(np.uint8)
    tas = np.asarray(tas, float)
    q[tas < 0] = 1
    q[tas > 0] = 0
    return q
