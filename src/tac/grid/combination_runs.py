"""One event of Algorithm 1: the Total Action of every combination for one (case, OC, fault).

On the ANDES engine one simulation per combination (reset, fault, clear, switch, integrate);
on the batch engine every combination in one batched integration (:mod:`tac.grid.batch.run`).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence

import numpy as np

from tac.combos import all_combos
from tac.energy import W_S_60HZ, oscillation_energy, total_action
from tac.errors import ConfigError, SimulationError
from tac.grid.case import Case, load_case
from tac.grid.engine import BatchResult, Engine
from tac.grid.factory import make_engine
from tac.grid.fault import Fault
from tac.grid.features import (
    FEATURES,
    pre_fault_features,
    record_angles,
    record_until,
    y02_from_angles,
)
from tac.grid.oc import OperatingCondition


def total_action_batch(
    case,
    oc: OperatingCondition | str | None,
    fault: Fault | int,
    combos: np.ndarray | Sequence[Sequence[int]] | None = None,
    t_switch: float | None = None,
    t_end: float | None = None,
    engine: str | Engine = "andes",
    progress: Callable[[int], None] | bool = False,
    keep_traces: bool = False,
    trace_dt: float = 0.05,
) -> BatchResult:
    """Total Action of every combination for one (case, OC, fault): one event of Algorithm 1.

    For each combination: reset, fault at t_fault, cleared at t_clear (y02 read there), the
    combination switched at t_switch, S = int_{t_clear}^{t_end} E dt. A failing combination is
    marked ``ok=False`` with its reason; a failure before switching raises SimulationError (the
    event has no valid features).
    """
    if not isinstance(case, Case):
        case = load_case(case)
    t_switch = case.spec.t_switch if t_switch is None else t_switch
    t_end = case.spec.t_end if t_end is None else t_end
    fault = Fault.for_case(case, fault) if isinstance(fault, int) else fault.resolved(case)
    if not fault.t_clear <= t_switch < t_end:
        raise ConfigError(
            f"total_action_batch: need t_clear <= t_switch < t_end "
            f"({fault.t_clear}, {t_switch}, {t_end})"
        )
    span_ok = record_until(FEATURES, fault.t_clear, case.spec.f_nominal) <= t_switch + 1e-9
    n_c = len(case.dc_ids)
    combos = all_combos(n_c) if combos is None else np.asarray(combos, np.uint8).reshape(-1, n_c)
    from tac.grid.batch.engine import BatchEngine

    if engine == "batch" or isinstance(engine, BatchEngine):
        # every combination in one batched integration (tac.grid.batch)
        from tac.grid.batch.run import BatchPlant, run_events

        plant = engine.plant if not isinstance(engine, str) else BatchPlant.build(case, oc)
        return run_events(plant, [fault], combos, t_switch, t_end, keep_traces=keep_traces,
                          trace_dt=trace_dt)[0]
    eng = make_engine(engine, case, oc) if isinstance(engine, str) else engine
    bar = None
    if progress is True:
        from tqdm import tqdm

        bar = tqdm(total=len(combos), desc=f"{eng.oc.name} f{fault.bus}", leave=False)
    t0 = time.time()
    K = len(combos)
    S = np.full(K, np.nan)
    ok = np.zeros(K, bool)
    reasons = [""] * K
    y01 = y02 = angles = None
    t_grid = np.arange(fault.t_clear, t_end + 1e-9, trace_dt) if keep_traces else None
    E_all = np.full((K, len(t_grid)), np.nan) if keep_traces else None
    H = eng.machine_H
    w_s = 2 * np.pi * case.spec.f_nominal if case.spec.f_nominal else W_S_60HZ
    for k, combo in enumerate(combos):
        eng.reset()
        if y01 is None:
            y01 = pre_fault_features(case, eng)
        eng.schedule_fault(fault)
        eng.advance_to(fault.t_clear)  # raises SimulationError: the whole event fails
        if y02 is None:  # the PMU reports of the span after clearing (tac.grid.features)
            if span_ok:
                angles = record_angles(case, eng, FEATURES)
                y02 = y02_from_angles(FEATURES, fault.t_clear, case.spec.f_nominal, *angles)
            else:  # switched before the span ends: y02 would depend on the combination
                y02 = np.full(len(case.gen_buses), np.nan)
        eng.advance_to(t_switch)
        try:
            for dc, q in zip(case.dc_ids, combo, strict=True):
                eng.set_q(dc, int(q))
            eng.advance_to(t_end)
            t, w = eng.speed_trace()
            E = oscillation_energy(w, H, w_s)
            S[k] = float(total_action(t, E, t0=fault.t_clear, t_end=t_end))
            if not np.isfinite(S[k]):
                raise SimulationError("non-finite Total Action")
            ok[k] = True
            if keep_traces:
                E_all[k] = np.interp(t_grid, t, E)
        except SimulationError as exc:
            reasons[k] = str(exc)
            S[k] = np.nan
        if bar is not None:
            bar.update(1)
        elif callable(progress):
            progress(1)
    if bar is not None:
        bar.close()
    return BatchResult(
        combos=combos,
        S=S,
        ok=ok,
        reasons=reasons,
        y01=y01,
        y02=y02,
        angles=angles,
        t_grid=t_grid,
        E=E_all,
        wall_s=time.time() - t0,
        info={"oc": eng.oc.to_dict(), "fault": fault.to_dict(), **eng.oc_report()},
    )
