"""The engine interface of the plant (shared by the ANDES reference engine and the batch
engine) and the record of one event of Algorithm 1. Interface only: engines are built by
:func:`tac.grid.factory.make_engine`, events run by :func:`tac.grid.combination_runs.total_action_batch`.

A steppable simulation::

    eng = make_engine("andes", case, oc)
    eng.advance(2.0); eng.apply_fault(7); eng.advance(0.05); eng.clear_fault()
    eng.set_q("dc7", 1); eng.advance(1.0); m = eng.measure(); eng.reset()
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field

import numpy as np

from tac.grid.fault import Fault
from tac.grid.oc import OperatingCondition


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


@dataclass
class BatchResult:
    combos: np.ndarray  # [K, n_c]
    S: np.ndarray  # [K] Total Action from t_clear to t_end (NaN where failed)
    ok: np.ndarray  # [K]
    reasons: list[str]
    y01: np.ndarray  # [n_tl] MW
    y02: np.ndarray  # [n_g] Hz, PMU frequency deviations after clearing (tac.grid.features)
    t_grid: np.ndarray | None = None  # [T] uniform grid of E traces
    E: np.ndarray | None = None  # [K, T]
    wall_s: float = 0.0
    info: dict = field(default_factory=dict)
    # the bus angles y02 was read from: (t [n], gen buses [n, n_g], reference bus [n]), rad
    angles: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
