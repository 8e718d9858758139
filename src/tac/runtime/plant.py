"""The plant as the grid-sim node runs it (ROS-free): an engine stepped on a fixed grid, PMU
streams with their impairments and transport delay, fault events, and the run's Total Action.

    plant = PlantRunner(case, engine, fleet_cfgs, step_s=1/120)
    plant.schedule_fault(Fault(bus=8, t_fault=2.0, t_clear=2.05))
    while plant.t < horizon:
        out = plant.step()          # out.events (applied / cleared), out.samples (arrived now)
        plant.set_q("dc7", 1.0)     # when an agent's status says so
    plant.result()                  # t, speeds, E(t), S from clearing, q timeline
"""

from __future__ import annotations

import contextlib
import itertools
import math
from collections import deque
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from tac.config import parse_config, read_yaml
from tac.energy import oscillation_energy, total_action
from tac.errors import ConfigError
from tac.grid.fault import Fault
from tac.grid.features import FEATURES, pmu_frequency, record_until
from tac.pmu import PmuConfig, PmuFleet, PmuFleetConfig, PmuSample, PmuTruth
from tac.runtime.energy_live import EnergySample, LiveEnergy

APPLIED, CLEARED = 0, 1


@dataclass
class PlantEvent:
    event_id: int
    kind: int  # APPLIED / CLEARED
    bus: int
    t: float
    fault: Fault


@dataclass
class StepOutput:
    t: float
    events: list[PlantEvent] = field(default_factory=list)
    samples: list[PmuSample] = field(default_factory=list)
    energy: EnergySample | None = None  #: E(t) and E(t)/E(t0) after the step


def fleet_configs(case, impairments: str | Path | dict | None = None) -> list[PmuConfig]:
    """PmuConfig per PMU of the case; `impairments` = a PmuFleetConfig YAML/dict whose `pmus`
    entries (by pmu_id) override the `defaults` (the case's placement is always used)."""
    data: dict = {}
    source = "pmu impairments"
    if isinstance(impairments, str | Path) and str(impairments):
        source = str(impairments)
        data = read_yaml(impairments, "PMU config") or {}
    elif isinstance(impairments, dict):
        data = impairments
    cfg = parse_config(PmuFleetConfig, data, source=source)
    per = {p.get("pmu_id"): p for p in cfg.pmus}
    unknown = sorted(set(per) - {p.id for p in case.pmus})
    if unknown:
        raise ConfigError(f"{source}: pmus {unknown} are not PMUs of case {case.case_id!r}")
    placed = [
        {**per.get(p.id, {}), "pmu_id": p.id, "bus": p.bus, "flows": list(p.lines)}
        for p in case.pmus
    ]
    return PmuFleetConfig(seed=cfg.seed, defaults=cfg.defaults, pmus=placed).build(source)


class PlantRunner:
    def __init__(self, case, engine, pmus: list[PmuConfig], step_s: float) -> None:
        if step_s <= 0:
            raise ConfigError(f"step_s must be > 0, got {step_s}")
        self.case, self.engine, self.step_s = case, engine, step_s
        self.fleet = PmuFleet(pmus, t0=engine.t)
        self._buses = sorted({c.bus for c in pmus})
        self._last_f: dict[int, tuple[float, float]] = {}
        self._faults: list[tuple[int, Fault]] = []  # scheduled, not yet cleared
        self._announced: set[tuple[int, int]] = set()
        self._ids = itertools.count(1)
        self.q_log: list[tuple[float, str, float]] = []
        self.events: list[PlantEvent] = []
        self._truth: dict[str, PmuTruth] = {}
        self._f0 = case.spec.f_nominal
        self._T = FEATURES.window_s(self._f0)
        self._angles: deque[tuple[float, np.ndarray]] = deque()
        self._spans: list[tuple[float, float]] = []  # (t_clear, end of y02's span) per fault
        self.energy = LiveEnergy(engine.machine_H, self._f0)
        self._update_truth()

    @property
    def t(self) -> float:
        return self.engine.t

    # -- commands ----------------------------------------------------------------------------
    def schedule_fault(self, fault: Fault) -> int:
        """Table `fault` (its times must lie ahead); returns its event id."""
        if self._faults:
            raise ConfigError(f"a fault (bus {self._faults[0][1].bus}) is already scheduled or on")
        self.engine.schedule_fault(fault)  # exact times: the engine lands on its switch times
        t_c = fault.resolved(self.case).t_clear
        self._spans = [sp for sp in self._spans if sp[1] > self.t] + [
            (t_c, record_until(FEATURES, t_c, self._f0, extra_reports=1))]
        eid = next(self._ids)
        self._faults.append((eid, fault))
        return eid

    def set_q(self, dc_id: str, q: float) -> bool:
        """Apply q to a DC now; False if unchanged."""
        if self.engine.q().get(dc_id) == q:
            return False
        self.engine.set_q(dc_id, q)
        self.q_log.append((self.t, dc_id, float(q)))
        return True

    # -- stepping ----------------------------------------------------------------------------
    def _update_truth(self) -> None:
        """The true quantities now; a PMU's frequency is its estimate from the bus angle now and
        one estimator window ago (tac.grid.features.pmu_frequency, the feature's definition)."""
        m = self.engine.measure()
        self._speed = m.machine_speed
        va = np.array([m.bus_va[b] for b in self._buses], float)
        self._angles.append((m.t, va))
        while len(self._angles) > 2 and self._angles[1][0] <= m.t - self._T - 1e-9:
            self._angles.popleft()
        t_then = max(m.t - self._T, self._angles[0][0])
        (t0, a0), (t1, a1) = self._angles[0], self._angles[min(1, len(self._angles) - 1)]
        w = (t_then - t0) / (t1 - t0) if t1 > t0 else 0.0  # t_then lies in [t0, t1]
        va_then = a0 + w * (a1 - a0)
        freq = pmu_frequency(va, va_then, self._T, self._f0) if m.t > t_then else \
            np.full(len(va), self._f0)
        freq = dict(zip(self._buses, freq, strict=True))
        rocof = {}
        for b in self._buses:
            f = freq[b]
            t_prev, f_prev = self._last_f.get(b, (m.t, f))
            rocof[b] = (f - f_prev) / (m.t - t_prev) if m.t > t_prev else 0.0
            self._last_f[b] = (m.t, f)
        for pid, stream in self.fleet.streams.items():
            c = stream.cfg
            flows = [m.line_p_mw.get(fl, np.nan) for fl in c.flows]
            self._truth[pid] = PmuTruth(freq[c.bus], rocof[c.bus], m.bus_vm[c.bus],
                                        m.bus_va[c.bus], flows)

    def step(self) -> StepOutput:
        t_next = round(self.t / self.step_s + 1) * self.step_s
        # in the features' span after a clearing, every PMU reporting instant inside the step is
        # measured on the engine's state there (a report between two steps would otherwise get
        # the interpolated estimate: 5 % off y02 at 1/30 s steps and 60 fps)
        while self.fleet.streams:
            t_r = min(s.next_time for s in self.fleet.streams.values())
            if t_r >= t_next - 1e-9 or not any(lo < t_r <= hi for lo, hi in self._spans):
                break
            if t_r > self.t + 1e-9:
                self.engine.advance_to(t_r)
                self._update_truth()
            self.fleet.step(max(t_r, self.t), self._truth)
        self.engine.advance_to(t_next)
        self._update_truth()
        out = StepOutput(self.t)
        for eid, f in list(self._faults):
            for kind, tk in ((APPLIED, f.t_fault), (CLEARED, f.t_clear)):
                if self.t >= tk - 1e-9 and (eid, kind) not in self._announced:
                    self._announced.add((eid, kind))
                    ev = PlantEvent(eid, kind, f.bus, tk, f)
                    out.events.append(ev)
                    self.events.append(ev)
                    if kind == CLEARED:
                        self.energy.cleared(tk)
            if (eid, CLEARED) in self._announced:
                self._faults.remove((eid, f))
        self.fleet.step(self.t, self._truth)
        out.samples = self.fleet.deliver(self.t)
        out.energy = self.energy.update(self.t, self._speed)
        return out

    # -- results -----------------------------------------------------------------------------
    def result(self, t0: float | None = None) -> dict:
        """Speeds, E(t) and the Total Action from the last clearing (or `t0`) to now."""
        t, w = self.engine.speed_trace()
        E = oscillation_energy(w, self.engine.machine_H)
        cleared = [e.t for e in self.events if e.kind == CLEARED]
        t0 = t0 if t0 is not None else (cleared[-1] if cleared else float(t[0]))
        return {
            "t": t,
            "E": E,
            "S": float(total_action(t, E, t0=t0)),
            "t0": t0,
            "q_log": list(self.q_log),
            "events": [(e.event_id, e.kind, e.bus, e.t) for e in self.events],
        }


class PlantLoop:
    """How the plant node steps a :class:`PlantRunner`: every mutation goes through here, and
    with ``ahead`` the next step is integrated in a worker thread while the node publishes.

    ``take()`` at each pacing tick hands out the state at ``t_k`` (the step computed since the
    previous tick), applies the q changes heard meanwhile and, ahead, starts ``t_k -> t_k+1``
    in the worker: the engine's traced step releases the GIL, so publishing, DDS and callbacks
    overlap the integration (real time on 2 cores). Causality stays exact: a q heard before the
    tick at ``t_k`` acts from ``t_k`` on. Without ``ahead`` (lockstep) ``take()`` applies the
    queued q and steps at once, as a plain loop. A fault is scheduled after the step in flight."""

    def __init__(self, plant: PlantRunner, ahead: bool = True) -> None:
        self.plant, self.ahead = plant, ahead
        self._pool = ThreadPoolExecutor(1, thread_name_prefix="plant-step") if ahead else None
        self._flight: Future | None = None
        self._ready: StepOutput | None = None
        self._q: dict[str, tuple[float, object]] = {}
        self._failed: Exception | None = None
        self.t = plant.t  #: sim time of the last step handed out (the worker may be further)

    @property
    def q_log(self) -> list[tuple[float, str, float]]:
        """The q changes applied so far: (time they act from, dc, q)."""
        return list(self.plant.q_log)

    def set_q(self, dc_id: str, q: float, tag: object = None) -> None:
        """Apply q to a DC from the next step started on (``tag`` comes back with it)."""
        self._q[dc_id] = (q, tag)

    def join(self) -> None:
        """Wait for the step in flight (its output is handed out by the next :meth:`take`)."""
        if self._failed is not None:
            raise self._failed  # a failed step stays failed
        if self._flight is not None:
            fut, self._flight = self._flight, None
            try:
                self._ready = fut.result()
            except Exception as exc:
                self._failed = exc
                raise

    def next_start(self) -> float:
        """The earliest time a fault can be scheduled at now (after the step in flight)."""
        self.join()
        return self.plant.t + self.plant.step_s

    def schedule_fault(self, fault: Fault) -> int:
        self.join()
        return self.plant.schedule_fault(fault)

    def _apply_q(self) -> list[tuple[float, str, float, object]]:
        t = self.plant.t
        done = [(t, dc, q, tag) for dc, (q, tag) in self._q.items() if self.plant.set_q(dc, q)]
        self._q.clear()
        return done

    def take(self, until: float = math.inf) -> tuple[StepOutput, list[tuple[float, str, float, object]]]:
        """The next step's output and the q changes applied (time they act from, dc, q, tag);
        ahead, the following step starts in the worker unless ``until`` has been reached."""
        self.join()
        if self._ready is None:  # nothing computed ahead: step now
            applied = self._apply_q()
            out = self.plant.step()
        else:
            out, self._ready = self._ready, None
            applied = self._apply_q()
        if self.ahead and out.t < until - 1e-9:
            self._flight = self._pool.submit(self.plant.step)
        self.t = out.t
        return out, applied

    def _settle(self) -> None:
        """Wait for the step in flight; a failed step was :meth:`take`'s to raise, and the run
        up to it stands (its result is still written)."""
        with contextlib.suppress(Exception):
            self.join()

    def result(self, t0: float | None = None) -> dict:
        self._settle()
        return self.plant.result(t0)

    def close(self) -> None:
        self._settle()
        if self._pool is not None:
            self._pool.shutdown(wait=True)


def simulate_scheme(case, engine, fault: Fault, q, t_switch: float, t_end: float) -> dict:
    """One run on the plant's own stepping path (as the graph runs it, without PMUs): `fault`,
    then `q` (in case.dc_ids order) switched at `t_switch`; returns `result()`.

    Comparisons with a closed-loop run use this, so that no DC, the fixed set and the graph's
    run differ only in what was switched and when, not in how the engine was stepped."""
    engine.reset()
    plant = PlantRunner(case, engine, [], engine.dt)
    plant.schedule_fault(fault)
    switched = False
    while plant.t < t_end - 1e-9:
        if not switched and plant.t >= t_switch - 1e-9:
            for dc, v in zip(case.dc_ids, q, strict=True):
                plant.set_q(dc, float(v))
            switched = True
        plant.step()
    return plant.result()
