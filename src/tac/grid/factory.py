"""Building engines: ``make_engine(name, case, oc)``, and OCs checked by building one."""

from __future__ import annotations

from tac.errors import ConfigError, SimulationError
from tac.grid.case import Case, load_case
from tac.grid.engine import Engine
from tac.grid.oc import OperatingCondition, draw_oc, resolve_oc


def make_engine(name: str, case, oc: OperatingCondition | str | None = None, **kw) -> Engine:
    """Build an engine for ``case`` at ``oc`` (default: the case's base OC)."""

    if not isinstance(case, Case):
        case = load_case(case)
    oc = resolve_oc(case, oc)
    if name == "andes":
        from tac.grid.andes_engine import AndesEngine

        return AndesEngine(case, oc, **kw)
    if name == "batch":
        from tac.grid.batch.engine import BatchEngine

        return BatchEngine(case, oc, **kw)
    raise ConfigError(f"engine {name!r}: unknown (available: {', '.join(ENGINES)})")


ENGINES = ("andes", "batch")


def check_oc(case, oc: OperatingCondition, engine: str = "andes") -> dict:
    """Build the plant at ``oc``; raise SimulationError if infeasible. Returns the engine's OC report."""
    return make_engine(engine, case, oc).oc_report()


def sample_oc(case, seed: int, check: bool = True, max_tries: int = 20) -> OperatingCondition:
    """A random OC (load and wind scalings drawn uniformly in the case's sampler ranges).

    Reproducible from ``seed``; with ``check`` the draw is repeated (same seed stream) until the
    power flow converges, voltages stay in the case's limits and dynamic initialisation succeeds.
    """
    draws = draw_oc(case, seed)
    if not check:
        return next(draws)
    reasons = []
    for _, oc in zip(range(max_tries), draws, strict=False):
        try:
            check_oc(case, oc)
            return oc
        except SimulationError as exc:
            reasons.append(str(exc))
    raise ConfigError(
        f"case {case.case_id}: no feasible random OC in {max_tries} draws for seed {seed}: "
        + " | ".join(reasons[-3:])
    )
