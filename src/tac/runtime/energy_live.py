"""E(t) of the running plant and E(t)/E(t0), step by step (what `grid_sim` publishes on
``grid/energy`` for a live view; offline plots normalise the same way, tac.experiments.report).

t0 is the last fault clearing (the protection signal); E(t0) is the energy of the first plant
measurement at or after it (exact where the clearing falls on a step; else up to one step later).
Before any clearing, and at an E(t0) of zero, the ratio is NaN (plots leave a gap).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tac.energy import oscillation_energy


@dataclass(frozen=True)
class EnergySample:
    t: float  #: sim s
    energy: float  #: E(t), eq. 1
    energy_t0: float  #: E(t0); NaN before any clearing
    ratio: float  #: E(t) / E(t0); NaN before any clearing
    t0: float  #: the clearing time t0; NaN before any


class LiveEnergy:
    """Energy of one plant: :meth:`cleared` at each protection signal, :meth:`update` per step."""

    def __init__(self, H: np.ndarray, f_nominal: float) -> None:
        self.H = np.asarray(H, float)
        self.w_s = 2.0 * math.pi * f_nominal
        self.t0 = math.nan
        self.e0 = math.nan
        self._armed = False

    def cleared(self, t_clear: float) -> None:
        """A fault was cleared at ``t_clear``: the next :meth:`update` at or after it is E(t0)."""
        self.t0, self.e0, self._armed = float(t_clear), math.nan, True

    def update(self, t: float, speeds: np.ndarray) -> EnergySample:
        e = float(oscillation_energy(np.asarray(speeds, float)[None, :], self.H, self.w_s)[0])
        if self._armed and t >= self.t0 - 1e-9:
            self.e0, self._armed = e, False
        ratio = e / self.e0 if self.e0 > 0 else math.nan
        return EnergySample(float(t), e, self.e0, ratio, self.t0)
