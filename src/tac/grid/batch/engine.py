"""The batch engine behind the :class:`tac.grid.engine.Engine` interface: one sample, steppable.

Same model and integrator as :func:`tac.grid.batch.run.run_events` with a batch of one, so the
plant node (``tac_grid_sim``) can run on it; events (fault on / off) are applied on step
boundaries, at the instant they are due.
"""

from __future__ import annotations

import math

import numpy as np
import torch

from tac.errors import SimulationError
from tac.grid.andes_engine import line_flows_mw
from tac.grid.batch.devices.base import Ctx
from tac.grid.batch.integrate import Stepper
from tac.grid.batch.run import DEFAULT_H, BatchPlant
from tac.grid.engine import Engine, Measurements
from tac.grid.fault import Fault


class BatchEngine(Engine):
    def __init__(self, case, oc, h: float = DEFAULT_H, device: str | None = "cpu",
                 jit: str = "trace", **_):
        self.plant = BatchPlant.build(case, oc, device=device, all_measurements=True)
        self.case, self.oc = self.plant.case, self.plant.oc
        self.m = self.plant.model
        self.h = h
        self.dt = case.spec.dt  # the plant node's default step (as the ANDES engine)
        ss = self.plant.andes.ss
        self.machine_buses = [int(b) for b in ss.GENROU.bus.v]
        self._H = np.asarray(self.m.H, float)
        self._dc = {d: i for i, d in enumerate(self.m.pd.dev["IBRDC"].link["_idx"])}
        bf_bus = self.m.pd.dev["BusFreq"].link["bus"]
        self._bf_of_bus = {}
        for k, uid in enumerate(bf_bus):
            self._bf_of_bus.setdefault(self.m.pd.bus_idx[uid], k)
        self.jit = jit  # see Stepper._jitted
        self._jit_cache: dict = {}
        self.reset()
        self.st.warm_up()

    # -- Engine API ---------------------------------------------------------------------------------
    @property
    def t(self) -> float:
        return self.st.t

    @property
    def machine_H(self) -> np.ndarray:
        return self._H.copy()

    def reset(self) -> None:
        self.st = Stepper(self.m, 1, self.h, cache=self._jit_cache, jit=self.jit)
        self._events: list[tuple[float, str, Fault | None]] = []
        self._fault_bus: int | None = None
        self._trace_t = [0.0]
        self._trace_w = [self._omega()]
        self._va = np.angle(self.m.pd.V0)

    def _omega(self) -> np.ndarray:
        return self.st.x[self.m.pos_of[("GENROU", "omega")]][:, 0].cpu().numpy().copy()

    def _fault_on(self, bus: int, xf: float, rf: float = 0.0) -> None:
        if bus not in self.m.fault_buses:
            raise SimulationError(f"batch engine: bus {bus} is not a fault bus "
                                  f"({self.m.fault_buses})")
        k = self.m.fault_buses.index(bus)
        self.m.fault_yk[k] = 1.0 / complex(rf, xf)
        self.st.set_fault(torch.tensor([k], device=self.m.device))
        self._fault_bus = bus

    def _fault_off(self) -> None:
        self.st.set_fault(None)
        self._fault_bus = None

    def schedule_fault(self, fault: Fault) -> None:
        fault = fault.resolved(self.case)
        if fault.t_fault <= self.t + 1e-9:
            raise SimulationError(f"batch engine: fault at t={fault.t_fault} is not after now "
                                  f"(t={self.t})")
        self._events += [(fault.t_fault, "on", fault), (fault.t_clear, "off", None)]
        self._events.sort(key=lambda e: e[0])

    def apply_fault(self, bus: int, xf: float | None = None) -> None:
        if self._fault_bus is not None:
            raise SimulationError(f"batch engine: a fault is already on (bus {self._fault_bus})")
        self._fault_on(bus, self.case.xf(bus) if xf is None else xf)

    def clear_fault(self) -> None:
        if self._fault_bus is None:
            raise SimulationError("batch engine: no fault to clear")
        self._fault_off()

    def set_q(self, dc_id: str, q: int | float) -> None:
        if dc_id not in self._dc:
            raise SimulationError(f"batch engine: unknown DC {dc_id!r} (DCs: {list(self._dc)})")
        self.st.q[self._dc[dc_id], 0] = float(q)

    def q(self) -> dict[str, float]:
        return {d: float(self.st.q[i, 0]) for d, i in self._dc.items()}

    def _due(self) -> None:
        while self._events and self._events[0][0] <= self.t + 1e-9:
            _, kind, f = self._events.pop(0)
            if kind == "on":
                self._fault_on(f.bus, f.xf, f.rf)
            elif self._fault_bus is not None:
                self._fault_off()

    def advance(self, dt: float) -> None:
        if dt <= 0:
            return
        target = self.t + dt
        while self.t < target - 1e-9:
            self._due()
            stop = min([target] + [e[0] for e in self._events if e[0] > self.t + 1e-9])
            n = max(1, math.ceil((stop - self.t) / self.h - 1e-9))
            self.st.h = (stop - self.t) / n
            for _ in range(n):
                self.st.step()
                if bool(self.st.bad[0]):
                    raise SimulationError(
                        f"batch engine: case {self.case.case_id}, OC {self.oc.name}: diverged "
                        f"(|w-1| > 0.1 or non-finite) at t={self.t:.4f}")
                self._trace_t.append(self.st.t)
                self._trace_w.append(self._omega())
            self.st.t = stop
            self._trace_t[-1] = stop

    def measure(self) -> Measurements:
        m, st = self.m, self.st
        with torch.inference_mode():  # as the step (tac.grid.batch.integrate.Stepper.step)
            c = Ctx(st.x, st.q, st.fault, st.a_ref, None, st.v_guess)
            V = m.network(c, full=True).complex()[:, 0].cpu().numpy()
        b = m.p["BusFreq"]
        Ly, Wx = m.get(st.x, "BusFreq", "L_y"), m.get(st.x, "BusFreq", "WO_x")
        f = (1 + b.iwn * (Ly - Wx) / b.Tw)[:, 0].cpu().numpy()
        f_n = self.case.spec.f_nominal
        freq = {bus: float(f[k]) * f_n for bus, k in self._bf_of_bus.items()}
        va = self._va + np.angle(V * np.exp(-1j * self._va))  # unwrapped like ANDES's bus angles
        self._va = va
        vm = np.abs(V)
        buses = m.pd.bus_idx
        bus_vm = {bus: float(vm[i]) for i, bus in enumerate(buses)}
        bus_va = {bus: float(va[i]) for i, bus in enumerate(buses)}
        andes = self.plant.andes  # its line table (tie + metered lines) and Line equations
        return Measurements(
            t=self.t,
            bus_freq_hz=freq,
            bus_vm=bus_vm,
            bus_va=bus_va,
            line_p_mw=line_flows_mw(andes.ss, andes._lines, bus_vm, bus_va),
            machine_speed=self._omega(),
            machine_H=self._H.copy(),
        )

    def speed_trace(self) -> tuple[np.ndarray, np.ndarray]:
        return np.asarray(self._trace_t), np.stack(self._trace_w)

    def oc_report(self) -> dict:
        return self.plant.andes.oc_report()
