"""The post-fault initial condition x0 of eq. 3, from a nonlinear run: ANDES's, or the batch
engine's (:func:`batch_initial_condition`, for the batch linearisation).

``x0 = x(t0) - x_eq``: the state deviation from the pre-fault equilibrium at ``t0``, with every DC
off until then. ``t0 = "clear"`` (the paper: the DCs act from fault clearing) or ``"switch"`` (the
project's data protocol: the combination is switched at ``case.spec.t_switch``; the action from
clearing to the switch, common to every combination, is then taken from the nonlinear run).
The features of the event (y01 pre-fault tie-line flows, y02 clearing frequency deviations) are
read on the same run, as :func:`tac.grid.engine.total_action_batch` reads them (the batch
engine's: as its data sets do, :func:`tac.grid.batch.run.pre_switch`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tac.energy import oscillation_energy, total_action
from tac.errors import ConfigError, SimulationError
from tac.grid.fault import Fault
from tac.grid.features import CLEAR_EPS, clearing_features, pre_fault_features

T0_CHOICES = ("clear", "switch")


@dataclass(frozen=True)
class InitialCondition:
    fault: Fault
    t0: float  # s, the instant x0 refers to
    x0: np.ndarray  # [n_full] full state deviation at t0 (ANDES's, or the batch model's)
    y01: np.ndarray  # [n_tl] MW
    y02: np.ndarray  # [n_g] Hz
    S_pre: float  # nonlinear action from t_clear to t0 (0 when t0 is the clearing)


def resolve_fault(case, fault: Fault | int) -> Fault:
    """A Fault of the case; ConfigError naming the bus when it is not one of the case's."""
    bus = fault.bus if isinstance(fault, Fault) else fault
    try:
        bus = int(bus)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"case {case.case_id}: fault bus {bus!r} is not an integer") from exc
    if bus not in case.all_fault_buses:
        raise ConfigError(
            f"case {case.case_id}: fault bus {bus} is not a fault bus of the case "
            f"(fault_buses + generalisation_fault_buses: {case.all_fault_buses})"
        )
    if isinstance(fault, Fault):
        return fault.resolved(case)
    return Fault.for_case(case, bus)


def _t_at(case, fault: Fault, t0: str) -> float:
    if t0 not in T0_CHOICES:
        raise ConfigError(f"MBC: t0 {t0!r} must be one of {T0_CHOICES}")
    return fault.t_clear if t0 == "clear" else max(case.spec.t_switch, fault.t_clear)


def initial_condition(engine, case, fault: Fault | int, t0: str = "clear") -> InitialCondition:
    """Simulate the fault with every DC off up to ``t0`` and return x0 and the features."""
    fault = resolve_fault(case, fault)
    t_at = _t_at(case, fault, t0)
    engine.reset()
    x_eq = np.array(engine.ss.dae.x, float)
    y01 = pre_fault_features(case, engine)
    engine.schedule_fault(fault)
    engine.advance_to(fault.t_clear - CLEAR_EPS)
    y02 = clearing_features(case, engine.measure())
    engine.advance_to(t_at)
    x, _ = engine._state()  # the converged solution at t_at (states are continuous at clearing)
    S_pre = 0.0
    if t_at > fault.t_clear + 1e-9:
        t, w = engine.speed_trace()
        E = oscillation_energy(w, engine.machine_H, 2 * np.pi * case.spec.f_nominal)
        S_pre = float(total_action(t, E, t0=fault.t_clear, t_end=t_at))
    x0 = np.array(x, float) - x_eq
    engine.reset()
    return InitialCondition(fault, float(t_at), x0, y01, y02, S_pre)


def batch_initial_conditions(plant, case, faults, t0: str = "clear") -> list:
    """The same from the batch engine (``plant``: :class:`tac.grid.batch.run.BatchPlant`), for
    several faults sharing t_fault / t_clear in one batch: per fault an InitialCondition (x0 in
    the batch model's flat states, y02 as its data sets read it: from a run to the case's
    t_switch when x0 is taken before the feature's span ends), or the SimulationError of a fault
    whose run diverges before t0."""
    from tac.grid.batch.linearise import flat
    from tac.grid.batch.run import pre_switch

    faults = [resolve_fault(case, f) for f in faults]
    t_at = {_t_at(case, f, t0) for f in faults}
    if len(t_at) != 1:
        raise ConfigError(f"MBC: faults of one batch share t0 (got {sorted(t_at)})")
    t_at = t_at.pop()
    pre = pre_switch(plant, faults, t_at)
    y02 = pre.y02
    if np.isnan(y02).any() and t_at < case.spec.t_switch:
        y02 = pre_switch(plant, faults, case.spec.t_switch).y02
    m = plant.model
    x_eq = flat(m, m.x0)
    out = []
    for i, f in enumerate(faults):
        if bool(pre.st.bad[i]):
            out.append(SimulationError(
                f"batch engine: case {case.case_id}, OC {plant.oc.name}, fault bus {f.bus}: "
                f"diverged before t0 (t={float(pre.st.bad_t[i]):.3f})"))
            continue
        x0 = flat(m, [x[:, i:i + 1] for x in pre.st.x]) - x_eq
        S_pre = float(pre.S[i]) if t_at > f.t_clear + 1e-9 else 0.0
        out.append(InitialCondition(f, float(t_at), x0, plant.y01.copy(), y02[i], S_pre))
    return out


def batch_initial_condition(plant, case, fault: Fault | int, t0: str = "clear") -> InitialCondition:
    """:func:`batch_initial_conditions` of one fault (SimulationError when it diverges)."""
    ic = batch_initial_conditions(plant, case, [fault], t0)[0]
    if isinstance(ic, SimulationError):
        raise ic
    return ic
