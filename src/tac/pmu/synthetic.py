"""A cheap synthetic 'grid' for tests and benchmarks: correlated PMU quantities, no simulator.

Every channel is ``offset + loadings @ z(t) + own(t)``: ``z`` are a few shared latent modes (sums
of sinusoids at 0.05–1.5 Hz, like inter-area swings and ambient load variation, times
``ambient``; plus, from ``fault_at`` on, a damped post-fault swing of the same modes whose phases
depend on ``fault_seed``), ``own`` a small channel-specific wiggle. So channels are strongly but not perfectly correlated, which is what
the repair methods exploit. Deterministic in ``t``.
"""

from __future__ import annotations

import math

import numpy as np

from tac.pmu.config import PmuConfig
from tac.pmu.stream import PmuTruth

__all__ = ["SyntheticGrid"]

# offset and latent scale per quantity: frequency, rocof, vm, va, p
_OFFSET = {"frequency": 60.0, "rocof": 0.0, "vm": 1.0, "va": 0.0, "p": 300.0}
_SCALE = {"frequency": 0.02, "rocof": 0.05, "vm": 0.01, "va": 0.05, "p": 20.0}


class SyntheticGrid:
    def __init__(
        self,
        n_pmus: int = 8,
        flows_per_pmu: int = 2,
        n_modes: int = 4,
        own_fraction: float = 0.05,
        seed: int = 0,
        ambient: float = 1.0,
        fault_at: float | None = None,
        fault_gain: float = 5.0,
        fault_seed: int = 0,
    ) -> None:
        rng = np.random.default_rng(seed)
        self.pmu_ids = [f"pmu{i}" for i in range(n_pmus)]
        self.buses = list(range(1, n_pmus + 1))
        self.flow_ids = [
            [f"{b}-{1000 + b * 10 + j}" for j in range(flows_per_pmu)] for b in self.buses
        ]
        nq = 4 + flows_per_pmu
        self.n_ch = n_pmus * nq
        kinds = ["frequency", "rocof", "vm", "va"] + ["p"] * flows_per_pmu
        scale = np.tile([_SCALE[k] for k in kinds], n_pmus)
        off = np.tile([_OFFSET[k] for k in kinds], n_pmus)
        spread = {"frequency": 0.0, "rocof": 0.0, "vm": 0.02, "va": 0.3, "p": 100.0}
        off = off + rng.normal(0, 1, self.n_ch) * np.tile([spread[k] for k in kinds], n_pmus)
        self._off = off
        load = rng.normal(0, 1, (self.n_ch, n_modes))
        fidx = np.arange(n_pmus) * nq  # frequencies move together (one electrical system)
        load[fidx] = load[fidx[0]] + 0.2 * rng.normal(0, 1, (n_pmus, n_modes))
        self._load = load * scale[:, None]
        self._own_amp = own_fraction * scale * np.sqrt(n_modes)
        self._own_f = rng.uniform(0.2, 3.0, self.n_ch)
        self._own_ph = rng.uniform(0, 2 * np.pi, self.n_ch)
        self._mf = rng.uniform(0.05, 1.5, (n_modes, 3))
        self._mph = rng.uniform(0, 2 * np.pi, (n_modes, 3))
        self._shape = (n_pmus, nq)
        self.ambient = ambient
        self.fault_at = fault_at
        self.fault_gain = fault_gain
        frng = np.random.default_rng([seed, fault_seed])
        self._ff = frng.uniform(0.3, 1.5, n_modes)  # post-fault swing: damped inter-area modes
        self._fph = frng.uniform(0, 2 * np.pi, n_modes)
        self._famp = frng.uniform(0.3, 1.0, n_modes)
        self._cache_t = math.nan
        self._cache: dict[str, PmuTruth] = {}

    def values(self, t: float) -> np.ndarray:
        """All channels at time ``t`` as ``[n_pmus, 4 + flows_per_pmu]``."""
        z = self.ambient * np.sin(2 * np.pi * self._mf * t + self._mph).sum(axis=1) / np.sqrt(3.0)
        if self.fault_at is not None and t >= self.fault_at:
            tau = t - self.fault_at
            z = z + self.fault_gain * self._famp * np.exp(-0.3 * tau) * np.sin(
                2 * np.pi * self._ff * tau + self._fph
            )
        own = self._own_amp * np.sin(2 * np.pi * self._own_f * t + self._own_ph)
        return (self._off + self._load @ z + own).reshape(self._shape)

    def truth(self, t: float) -> dict[str, PmuTruth]:
        v = self.values(t)
        return {
            pid: PmuTruth(row[0], row[1], row[2], row[3], row[4:])
            for pid, row in zip(self.pmu_ids, v, strict=True)
        }

    def truth_of(self, pmu_id: str, t: float) -> PmuTruth:
        """``truth(t)[pmu_id]``, computing all PMUs once per distinct ``t`` (for PmuFleet.step)."""
        if t != self._cache_t:
            self._cache_t, self._cache = t, self.truth(t)
        return self._cache[pmu_id]

    def pmu_configs(self, **impairments: object) -> list[PmuConfig]:
        """One :class:`PmuConfig` per PMU with the given impairments; seeds 0..n-1."""
        seed = int(impairments.pop("seed", 0))  # type: ignore[call-overload]
        return [
            PmuConfig.model_validate(
                {"pmu_id": pid, "bus": b, "flows": fl, "seed": seed + i, **impairments}
            )
            for i, (pid, b, fl) in enumerate(
                zip(self.pmu_ids, self.buses, self.flow_ids, strict=True)
            )
        ]
