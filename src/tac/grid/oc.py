"""Operating conditions: named, reproducible scalings of the case's base dispatch.

An OC scales every load (P and Q) by ``load_scale`` and every IBR's output by ``wind_scale``
(IBR output = wind_scale * p_mw); the synchronous (thermal) dispatch is scaled uniformly so that
generation balances the new load plus the base-case losses, the slack taking the remainder. The
resulting thermal level is reported by the engine (``thermal_scale``).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from tac.errors import ConfigError, SimulationError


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


def sample_oc(case, seed: int, check: bool = True, max_tries: int = 20) -> OperatingCondition:
    """A random OC (load and wind scalings drawn uniformly in the case's sampler ranges).

    Reproducible from ``seed``; with ``check`` the draw is repeated (same seed stream) until the
    power flow converges, voltages stay in the case's limits and dynamic initialisation succeeds.
    """
    rng = np.random.default_rng(seed)
    lo_l, hi_l = case.spec.sampler.load_scale
    lo_w, hi_w = case.spec.sampler.wind_scale
    reasons = []
    for k in range(max_tries):
        oc = OperatingCondition(
            name=f"rand{seed}" + (f"_{k}" if k else ""),
            load_scale=round(float(rng.uniform(lo_l, hi_l)), 4),
            wind_scale=round(float(rng.uniform(lo_w, hi_w)), 4),
            description=f"random OC, seed {seed}, draw {k}",
            seed=seed,
        )
        if not check:
            return oc
        try:
            check_oc(case, oc)
            return oc
        except SimulationError as exc:
            reasons.append(str(exc))
    raise ConfigError(
        f"case {case.case_id}: no feasible random OC in {max_tries} draws for seed {seed}: "
        + " | ".join(reasons[-3:])
    )


def check_oc(case, oc: OperatingCondition, engine: str = "andes") -> dict:
    """Build the plant at ``oc``; raise SimulationError if infeasible. Returns the engine's OC report."""
    from tac.grid.engine import make_engine

    eng = make_engine(engine, case, oc)
    return eng.oc_report()
