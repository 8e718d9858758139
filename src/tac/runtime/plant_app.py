"""The plant's role application, ROS-free: what grid_sim does, on a tac.runtime.plant.PlantLoop.

:class:`PlantApp` takes the plant's inputs (a DC's status: any object with DcStatus's fields;
a fault request; whether the graph's readers are there) and each step, and returns effects
(tac.runtime.effects): the clock, the fault events, the step's PMU samples and E(t) to
publish, lines to log, /diagnostics statuses. At the horizon it writes the run's record
(tac.runtime.run_result.RunResult). :class:`Pace` is the real-time driver's pacing: one step
per pacing tick, up to ``CATCH_UP`` when behind, and the "falling behind" rule. Under lockstep
the node steps the same object once per completed barrier instead.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

from tac.errors import SimulationError, TacError
from tac.grid.fault import Fault
from tac.runtime import message_checks as checks
from tac.runtime import topics
from tac.runtime.auth import MessageVerifier, refusals
from tac.runtime.clock import clock_mismatch, stamp_s
from tac.runtime.effects import ClockMismatch, Dropped, Level, Log, Publish, Report
from tac.runtime.plant import PlantLoop
from tac.runtime.run_result import RunResult

BEHIND = 0.95  #: a recent real-time factor below this share of the asked one is "behind"
CATCH_UP = 2  #: most steps one pacing tick takes to make up for late ticks
REPORT_EVERY = 60  #: steps between two pace statuses on /diagnostics


@dataclass(frozen=True)
class SimClock:
    """The plant's sim time, for /clock."""

    t: float


@dataclass(frozen=True)
class StepSamples:
    """The PMU samples a step delivered (one PmuBatch; each on its PMU's topic if heard)."""

    samples: list
    t: float


class Pace:
    """Real-time pacing at ``rtf`` (0: as fast as possible), on the wall clock ``wall`` (s)."""

    def __init__(self, rtf: float, step_s: float) -> None:
        self.rtf, self.step_s = rtf, step_s
        self.wall0 = self.sim0 = 0.0
        self._wall, self._sim, self.behind = 0.0, 0.0, False

    def start(self, wall: float, t: float) -> None:
        self.wall0 = self._wall = wall
        self.sim0 = self._sim = t

    def due_steps(self, wall: float, t: float) -> int:
        """Steps to take at this tick: one, or up to CATCH_UP when the plant is behind its pace
        (a late tick is made up, not lost: the real-time factor holds over the run)."""
        if self.rtf <= 0:
            return 1
        behind = (wall - self.wall0) * self.rtf - (t - self.sim0)
        return 1 + min(max(int(behind / self.step_s), 0), CATCH_UP - 1)

    def so_far(self, wall: float, t: float) -> float:
        """The real-time factor since the start."""
        return (t - self.sim0) / (wall - self.wall0) if wall > self.wall0 else 0.0

    def check(self, wall: float, t: float, paced: bool = True) -> list:
        """/diagnostics: OK while stepping at the asked pace, WARN when behind (``paced``:
        real time was asked for, not lockstep); the first WARN of a spell is logged too."""
        recent = (t - self._sim) / max(wall - self._wall, 1e-9)
        self._sim, self._wall = t, wall
        values = {"t": f"{t:.3f}", "rtf": f"{self.so_far(wall, t):.3f}",
                  "rtf_recent": f"{recent:.3f}", "target_rtf": f"{self.rtf:g}"}
        if self.rtf > 0 and paced and recent < BEHIND * self.rtf:
            out = [] if self.behind else [Log(Level.WARN, f"t={t:.3f}s falling behind: "
                                                          f"real-time factor {recent:.2f} < "
                                                          f"{self.rtf:g} asked")]
            self.behind = True
            return [*out, Report(Level.WARN, f"falling behind: real-time factor {recent:.2f} < "
                                             f"{self.rtf:g}", values)]
        self.behind = False
        return [Report(Level.OK, "stepping", values)]


class PlantApp:
    def __init__(self, case, loop: PlantLoop, step_s: float, *, horizon_s: float,
                 real_time_factor: float, fault_duration_s: float, wait_for_graph_s: float,
                 lockstep: bool = False, result_path: str = "") -> None:
        self.case, self.loop, self.step_s = case, loop, step_s
        self.horizon_s, self.fault_duration_s = horizon_s, fault_duration_s
        self.wait_for_graph_s, self.lockstep = wait_for_graph_s, lockstep
        self.result_path = result_path
        self.pace = Pace(real_time_factor, step_s)
        self.buses = set(case.network["buses"])
        self.status_order = checks.InOrder()  # per DC: an older status never undoes a newer
        self.status_auth: MessageVerifier | None = None  #: each agent's key; None: insecure
        self.heard: set[str] = set()
        self.started = wait_for_graph_s <= 0
        self.done = False
        self.steps = self.n_samples = self.n_events = 0
        self.lockstep_summary = None  #: () -> dict, the barrier's summary for the record

    @property
    def t(self) -> float:
        return self.loop.t

    # -- inputs --------------------------------------------------------------------------------
    def on_status(self, dc: str, msg) -> tuple[bool, list]:
        """A DcStatus on ``dc``'s topic: its q (0 out of service) applies from the next step,
        if it is well formed and signed by ``dc``'s agent. (taken, effects)."""
        topic, sent = topics.dc_status(dc), stamp_s(msg.header.stamp)
        why = checks.dc_status(msg, dc, self.case.dc_ids, self.t)
        if why is not None:
            return False, [Dropped(topic, why)]
        refused = refusals(self.status_auth, dc, msg, self.t, topic)
        if refused is not None:  # not its agent's: the DC keeps what its agent last said
            return False, refused
        why = self.status_order.check(dc, sent)
        if why is not None:
            return False, [Dropped(topic, why)]
        why = clock_mismatch(sent, self.t)
        if why is not None:  # an agent on wall time: its latencies would be meaningless
            return False, [ClockMismatch(topic, why)]
        self.status_order.take(dc, sent, self.t)
        self.heard.add(dc)
        self.loop.set_q(dc, msg.applied_q if msg.in_service else 0.0, msg.decision_id)
        return True, []

    def on_inject(self, req) -> tuple[bool, str, int, list]:
        """A fault request (InjectFault's fields): (accepted, message, event id, effects);
        every refusal is said on /diagnostics."""
        if self.done:
            why = f"the plant has finished (t={self.t:.3f}s)"
            return False, why, 0, [Dropped(topics.INJECT_FAULT, why)]
        why = checks.fault_request(req, self.buses, self.horizon_s)
        if why is not None:
            return False, why, 0, [Dropped(topics.INJECT_FAULT, why)]
        dur = req.duration_s if req.duration_s > 0 else self.fault_duration_s
        try:
            start = req.at_time_s if req.at_time_s > 0 else self.loop.next_start()
            event_id = self.loop.schedule_fault(
                Fault(int(req.bus), start, start + dur, req.impedance_pu or None))
        except (TacError, ValueError) as exc:  # not now (a fault on, a time past) or not here
            return False, str(exc), 0, [Dropped(topics.INJECT_FAULT, str(exc))]
        text = f"fault at bus {req.bus} from t={start:.3f}s"
        return True, text, event_id, [Log(Level.OK, f"inject fault: {text}")]

    def graph_ready(self, readers: bool, wall_since_start: float) -> tuple[bool, list]:
        """Before stepping: every agent heard and the readers there (``readers``: events, PMU
        batch or every PMU topic, lockstep ticks), or ``wait_for_graph_s`` gone by."""
        agents = set(self.case.dc_ids) <= self.heard
        if agents and readers:
            return True, [Log(Level.OK, "graph ready: all agents heard, events and PMUs (the "
                                        "batch or every PMU topic) subscribed"
                                        + (", lockstep ticks subscribed" if self.lockstep
                                           else ""))]
        if wall_since_start > self.wait_for_graph_s:
            return True, [Log(Level.WARN, f"starting without a complete graph after "
                                          f"{self.wait_for_graph_s:.0f}s (agents heard: "
                                          f"{sorted(self.heard)}, peers subscribed: {readers})")]
        return False, []

    def clock(self) -> Publish:
        """/clock at the plant's time."""
        return Publish(topics.CLOCK, SimClock(self.t))

    def start(self, wall: float) -> None:
        self.started = True
        self.pace.start(wall, self.t)

    # -- the loop --------------------------------------------------------------------------------
    def step(self, wall: float) -> list:
        """One step: the clock, the q changes applied, the events, the samples, E(t); the pace
        every REPORT_EVERY steps; the run's record at the horizon."""
        try:
            out, applied = self.loop.take(until=self.horizon_s)
        except SimulationError as exc:
            return [Log(Level.ERROR, f"simulation failed: {exc}"),
                    Report(Level.ERROR, f"simulation failed: {exc}"),
                    *self.finish(wall, failed=str(exc))]
        self.steps += 1
        fx: list = [self.clock()]
        fx += [Log(Level.OK, f"t={t:.3f}s {dc} q={q:g} (decision {decision})")
               for t, dc, q, decision in applied]
        for ev in out.events:
            fx += [Publish(topics.EVENTS, ev),
                   Log(Level.OK, f"t={ev.t:.3f}s fault "
                                 f"{'applied' if ev.kind == 0 else 'cleared'} at bus {ev.bus}")]
        self.n_events += len(out.events)
        if out.samples:
            fx.append(Publish(topics.PMU_BATCH, StepSamples(out.samples, self.t)))
            self.n_samples += len(out.samples)
        if out.energy is not None:
            fx.append(Publish(topics.ENERGY, out.energy))
        if self.steps % REPORT_EVERY == 0:
            fx += self.pace.check(wall, self.t, paced=not self.lockstep)
        if self.t >= self.horizon_s - 1e-9:
            fx += self.finish(wall)
        return fx

    def finish(self, wall: float, failed: str = "") -> list:
        """The run is over: its record written (``result_path``), the engine closed."""
        self.done = True
        res = self.loop.result()
        self.loop.close()
        rtf = self.pace.so_far(wall, self.t)
        if self.result_path:
            lockstep = self.lockstep_summary() if self.lockstep_summary is not None else None
            RunResult.of_plant(res, self.case.case_id, rtf, failed, lockstep).write(
                Path(self.result_path))
        return [Log(Level.OK, f"horizon reached: t={self.t:.3f}s S={res['S']:.6g} "
                              f"(from t0={res['t0']:.3f}s), real-time factor {rtf:.2f}")]


def wall_clock() -> float:
    return time.perf_counter()


class PacedStepping:
    """The real-time driver of a :class:`PlantApp`: at each pacing tick, one step, or up to
    CATCH_UP when behind (``step()`` takes one and runs its effects)."""

    def __init__(self, app: PlantApp, step) -> None:
        self.app, self.step = app, step

    def started(self) -> None:
        self.tick()  # the first step at once

    def tick(self) -> None:
        for _ in range(self.app.pace.due_steps(wall_clock(), self.app.t)):
            if self.app.done:
                break
            self.step()

    def status_heard(self, dc: str, decision_id: int) -> None:
        pass  # a q applies from the next step, whenever the pace takes it

    def readers(self) -> bool:
        return True  # nobody else to wait for

    def finished(self) -> None:
        pass
