"""Operating conditions: named, reproducible scalings of the case's base dispatch.

An OC scales every load (P and Q) by ``load_scale`` and every IBR's output by ``wind_scale``
(IBR output = wind_scale * p_mw); the synchronous (thermal) dispatch is scaled uniformly so that
generation balances the new load plus the base-case losses, the slack taking the remainder. The
resulting thermal level is reported by the engine (``thermal_scale``).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np


@dataclass(frozen=True)
class OperatingCondition:
    name: str
    load_scale: float = 1.0
    wind_scale: float = 1.0
    description: str = ""
    seed: int | None = None  # set for sampled OCs

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> OperatingCondition:
        return cls(
            **{
                k: d[k]
                for k in ("name", "load_scale", "wind_scale", "description", "seed")
                if k in d
            }
        )


def resolve_oc(case, oc: OperatingCondition | str | None) -> OperatingCondition:
    if oc is None:
        return case.base_oc
    if isinstance(oc, str):
        return case.oc(oc)
    return oc


def draw_oc(case, seed: int):
    """Random OCs, reproducible from ``seed``: load and wind scalings drawn uniformly in the
    case's sampler ranges (an endless stream; :func:`tac.grid.factory.sample_oc` keeps the first
    feasible one)."""
    rng = np.random.default_rng(seed)
    lo_l, hi_l = case.spec.sampler.load_scale
    lo_w, hi_w = case.spec.sampler.wind_scale
    k = 0
    while True:
        yield OperatingCondition(
            name=f"rand{seed}" + (f"_{k}" if k else ""),
            load_scale=round(float(rng.uniform(lo_l, hi_l)), 4),
            wind_scale=round(float(rng.uniform(lo_w, hi_w)), 4),
            description=f"random OC, seed {seed}, draw {k}",
            seed=seed,
        )
        k += 1
