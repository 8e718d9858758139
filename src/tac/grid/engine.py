"""The engine interface of the plant, shared by the ANDES reference engine and batched engines.

A steppable simulation::

    eng = make_engine("andes", case, oc)
    eng.advance(2.0); eng.apply_fault(7); eng.advance(0.05); eng.clear_fault()
    eng.set_q("dc7", 1); eng.advance(1.0); m = eng.measure(); eng.reset()

and one batch call per (case, OC, fault) returning the Total Action of every combination:
:func:`total_action_batch`.
"""

from __future__ import annotations

import time
from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from tac.combos import all_combos  # noqa: F401  (re-exported by tac.grid)
from tac.energy import W_S_60HZ, oscillation_energy, total_action
from tac.errors import ConfigError, SimulationError
from tac.grid.fault import Fault
from tac.grid.oc import OperatingCondition, resolve_oc

CLEAR_EPS = 1e-4


@dataclass
class Measurements:
    t: float
    bus_freq_hz: dict[int, float]
    bus_vm: dict[int, float]  # pu
    bus_va: dict[int, float]  # rad
    line_p_mw: dict[str, float]  # tie-lines and metered lines, "a-b": from a to b, all circuits
    machine_speed: np.ndarray  # pu, [p], in case.gen order (engine.machine_buses)
    machine_H: np.ndarray  # s, on the system base, [p]


class Engine(ABC):
    """A steppable plant. Times are simulation seconds."""

    case: object
    oc: OperatingCondition

    @property
    @abstractmethod
    def t(self) -> float: ...

    @abstractmethod
    def advance(self, dt: float) -> None: ...

    def advance_to(self, t: float) -> None:
        if t > self.t + 1e-9:
            self.advance(t - self.t)

    @abstractmethod
    def apply_fault(self, bus: int, xf: float | None = None) -> None: ...

    @abstractmethod
    def clear_fault(self) -> None: ...

    @abstractmethod
    def schedule_fault(self, fault: Fault) -> None:
        """Table a fault to be applied at fault.t_fault and cleared at fault.t_clear (both > t)."""

    @abstractmethod
    def set_q(self, dc_id: str, q: int | float) -> None: ...

    @abstractmethod
    def q(self) -> dict[str, float]: ...

    @abstractmethod
    def measure(self) -> Measurements:
        """Measurements at the current time. At an event instant (fault applied/cleared at
        exactly ``t``) they are the solution *before* the event takes effect."""

    @abstractmethod
    def reset(self) -> None:
        """Back to the initial (pre-fault steady) state at t = 0, all q = 0, no fault tabled."""

    @abstractmethod
    def speed_trace(self) -> tuple[np.ndarray, np.ndarray]:
        """(t [T], machine speeds [T, p]) since the last reset."""

    @property
    @abstractmethod
    def machine_H(self) -> np.ndarray: ...

    def oc_report(self) -> dict:
        return {}


def make_engine(name: str, case, oc: OperatingCondition | str | None = None, **kw) -> Engine:
    """Build an engine for ``case`` at ``oc`` (default: the case's base OC)."""
    from tac.grid.case import Case, load_case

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


# ------------------------------------------------------------------------------------------------
@dataclass
class BatchResult:
    combos: np.ndarray  # [K, n_c]
    S: np.ndarray  # [K] Total Action from t_clear to t_end (NaN where failed)
    ok: np.ndarray  # [K]
    reasons: list[str]
    y01: np.ndarray  # [n_tl] MW
    y02: np.ndarray  # [n_g] Hz, gen-bus frequency minus reference-bus frequency at clearing
    t_grid: np.ndarray | None = None  # [T] uniform grid of E traces
    E: np.ndarray | None = None  # [K, T]
    wall_s: float = 0.0
    info: dict = field(default_factory=dict)


def pre_fault_features(case, eng: Engine) -> np.ndarray:
    m = eng.measure()
    return np.array([m.line_p_mw[tl] for tl in case.tie_lines], float)


def clearing_features(case, m: Measurements) -> np.ndarray:
    ref = m.bus_freq_hz[case.reference_bus]
    return np.array([m.bus_freq_hz[b] - ref for b in case.gen_buses], float)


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
    from tac.grid.case import Case, load_case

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
    y01 = y02 = None
    t_grid = np.arange(fault.t_clear, t_end + 1e-9, trace_dt) if keep_traces else None
    E_all = np.full((K, len(t_grid)), np.nan) if keep_traces else None
    H = eng.machine_H
    w_s = 2 * np.pi * case.spec.f_nominal if case.spec.f_nominal else W_S_60HZ
    for k, combo in enumerate(combos):
        eng.reset()
        if y01 is None:
            y01 = pre_fault_features(case, eng)
        eng.schedule_fault(fault)
        # y02 is read at the clearing instant, just before the breaker opens: at t_clear - CLEAR_EPS
        # (an ANDES event-table point; tac.runtime samples there too)
        eng.advance_to(fault.t_clear - CLEAR_EPS)  # raises SimulationError: the whole event fails
        yk = clearing_features(case, eng.measure())
        if y02 is None:
            y02 = yk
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
        t_grid=t_grid,
        E=E_all,
        wall_s=time.time() - t0,
        info={"oc": eng.oc.to_dict(), "fault": fault.to_dict(), **eng.oc_report()},
    )
