"""`grid_sim` node: the plant. Steps the simulation on a fixed grid at a real-time factor,
publishes /clock, impaired PMU samples when they arrive (all of a step in one PmuBatch; on each
PMU's own topic too while someone listens there), and FaultEvents (applied / cleared: the
protection signal); applies each DC's q when that agent's DcStatus arrives.
Logic: tac.runtime.PlantRunner over a tac.grid engine."""

from __future__ import annotations

import functools
import json
import sys
import threading
import time
from pathlib import Path

import numpy as np
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.node import Node
from rosgraph_msgs.msg import Clock

from tac.errors import ConfigError, SimulationError, TacError
from tac.grid import load_case, make_engine
from tac.grid.fault import Fault
from tac.runtime.plant import PlantLoop, PlantRunner, fleet_configs
from tac_msgs.msg import DcStatus, FaultEvent, PlantEnergy, PmuBatch, PmuSample
from tac_msgs.srv import InjectFault
from tac_ros import pmu_batch, qos, topics, validate
from tac_ros.convert import to_seconds, to_stamp
from tac_ros.diagnostics import Diagnostics
from tac_ros.lockstep import LockstepPlant
from tac_ros.node import declare_params, run_node
from tac_ros.params import GridSimParams

BEHIND = 0.95  #: a recent real-time factor below this share of the asked one is "behind"
CATCH_UP = 2  #: most steps one pacing tick takes to make up for late ticks


def _locked(method):
    """Run a callback under the node's plant lock (callbacks may come from several threads)."""
    @functools.wraps(method)
    def wrapper(self, *args):
        with self._lock:
            return method(self, *args)
    return wrapper


class GridSimNode(Node):
    def __init__(self, node_name: str = "grid_sim", **kwargs) -> None:
        super().__init__(node_name, **kwargs)
        p = self.params = declare_params(self, GridSimParams)
        if self.get_parameter("use_sim_time").value:
            raise ConfigError("grid_sim publishes /clock: run it with use_sim_time false")
        self.case = load_case(p.case)
        t0 = time.perf_counter()
        engine = make_engine(p.engine, self.case, p.operating_condition or None)
        self.step_s = p.step_s or engine.dt
        runner = PlantRunner(self.case, engine, fleet_configs(self.case, p.pmu_config),
                             self.step_s)
        self.plant = PlantLoop(runner, ahead=not p.lockstep)  # lockstep: step by step
        self.get_logger().info(f"{p.engine} engine ready in {time.perf_counter() - t0:.1f}s "
                               f"({self.case.case_id}, OC {engine.oc.name}, "
                               f"{len(runner.fleet.streams)} PMUs, DCs {self.case.dc_ids})")
        self.diag = Diagnostics(self)
        self.clock_pub = self.create_publisher(Clock, topics.CLOCK, qos.CLOCK)
        self.event_pub = self.create_publisher(FaultEvent, topics.EVENTS, qos.RELIABLE)
        self.energy_pub = self.create_publisher(PlantEnergy, topics.ENERGY, qos.RELIABLE)
        self.batch_pub = self.create_publisher(PmuBatch, topics.PMU_BATCH, qos.pmu(p.lockstep))
        self.pmu_pubs = {pid: self.create_publisher(PmuSample, topics.pmu(pid), qos.pmu(p.lockstep))
                         for pid in runner.fleet.streams}
        # inputs in a callback group of their own, so that a multi-threaded executor serves them
        # while the plant is behind real time (its step timer always due); the plant is shared
        # under a lock
        self._lock = threading.RLock()
        inputs = MutuallyExclusiveCallbackGroup()
        for dc in self.case.dc_ids:  # each topic knows its DC: another DC's id on it is refused
            self.create_subscription(DcStatus, topics.dc_status(dc),
                                     functools.partial(self._on_status, dc), qos.RELIABLE,
                                     callback_group=inputs)
        self._status_order = validate.InOrder()  # per DC: an older status never undoes a newer
        self._buses = set(self.case.network["buses"])
        self.create_service(InjectFault, topics.INJECT_FAULT, self._on_inject,
                            callback_group=inputs)
        if p.fault_bus:
            self.plant.schedule_fault(Fault(p.fault_bus, p.fault_time_s,
                                            p.fault_time_s + p.fault_duration_s))
        self.done = False
        self.started = p.wait_for_graph_s <= 0
        self._heard: set[str] = set()
        self._created = time.perf_counter()
        self._wall0, self._sim0, self._steps = time.perf_counter(), self.plant.t, 0
        self._pace_wall, self._pace_sim, self._behind = self._wall0, self._sim0, False
        period = self.step_s / p.real_time_factor if p.real_time_factor > 0 else 0.0
        self.lockstep: LockstepPlant | None = None
        self._n_samples = self._n_events = 0
        self._owed = False  # lockstep: the pacing timer fired while the barrier was closed
        if p.lockstep:  # tick/ack wiring, retransmission and the silent-peer timeout
            self.lockstep = LockstepPlant(self, self.case.dc_ids, self.diag, p.lockstep_timeout_s,
                                          self._maybe_step, self._lock)
            if period == 0.0:
                period = 0.05  # as fast as the acks allow: they drive the steps, not the timer
        self.timer = self.create_timer(period, self._step)
        self._publish_clock()
        self.get_logger().info(f"grid_sim up: {p.model_dump()}")

    # -- inputs ------------------------------------------------------------------------------
    @_locked
    def _on_status(self, dc: str, msg: DcStatus) -> None:
        topic, sent = topics.dc_status(dc), to_seconds(msg.header.stamp)
        why = (validate.dc_status(msg, dc, self.case.dc_ids, self.plant.t)
               or self._status_order.check(dc, sent))
        if why is not None:
            return self.diag.dropped_message(topic, why)
        if not self.diag.stamp_ok(topic, sent, self.plant.t):
            return None  # an agent on wall time: its latencies would be meaningless
        self._status_order.take(dc, sent, self.plant.t)
        self._heard.add(dc)
        self.plant.set_q(dc, msg.applied_q if msg.in_service else 0.0, msg.decision_id)
        if self.lockstep is not None:
            self.lockstep.status_heard(dc, msg.decision_id)
            self._maybe_step()

    # -- lockstep (tac_ros.lockstep.LockstepPlant) ---------------------------------------------
    def _maybe_step(self) -> None:
        """An ack or a dropped peer may have opened the barrier: take the step owed, if any."""
        if self._owed and self.started and not self.done and self.lockstep.is_open():
            self._owed = False
            self._step()

    @_locked
    def _on_inject(self, req: InjectFault.Request, res: InjectFault.Response):
        p = self.params
        if self.done:
            res.accepted, res.message = False, f"the plant has finished (t={self.plant.t:.3f}s)"
            self.diag.dropped_message(topics.INJECT_FAULT, res.message)  # every refusal: WARN
            return res
        why = validate.fault_request(req, self._buses, p.horizon_s)
        if why is not None:  # malformed: refused, WARN on /diagnostics
            res.accepted, res.message = False, why
            self.diag.dropped_message(topics.INJECT_FAULT, why)
            return res
        dur = req.duration_s if req.duration_s > 0 else p.fault_duration_s
        try:
            start = req.at_time_s if req.at_time_s > 0 else self.plant.next_start()
            fault = Fault(int(req.bus), start, start + dur, req.impedance_pu or None)
            res.event_id = self.plant.schedule_fault(fault)
            res.accepted, res.message = True, f"fault at bus {req.bus} from t={start:.3f}s"
            self.get_logger().info(f"inject fault: {res.message}")
        except (TacError, ValueError) as exc:  # not now (a fault on, a time past) or not here
            res.accepted, res.message = False, str(exc)
            self.diag.dropped_message(topics.INJECT_FAULT, res.message)
        return res

    # -- the loop ----------------------------------------------------------------------------
    def _publish_clock(self) -> None:
        self.clock_pub.publish(Clock(clock=to_stamp(self.plant.t)))

    def _graph_ready(self) -> bool:
        agents = set(self.case.dc_ids) <= self._heard
        pmus = self.batch_pub.get_subscription_count() > 0 or all(
            p.get_subscription_count() > 0 for p in self.pmu_pubs.values())
        peers = self.event_pub.get_subscription_count() > 0 and pmus and (
            self.lockstep is None or self.lockstep.peers_subscribed())
        if agents and peers:
            self.get_logger().info("graph ready: all agents heard, events and PMUs (the batch or "
                                   "every PMU topic) subscribed"
                                   + (", lockstep ticks subscribed" if self.lockstep else ""))
            return True
        if time.perf_counter() - self._created > self.params.wait_for_graph_s:
            self.get_logger().warning(
                f"starting without a complete graph after {self.params.wait_for_graph_s:.0f}s "
                f"(agents heard: {sorted(self._heard)}, peers subscribed: {peers})")
            return True
        return False

    @_locked
    def _step(self) -> None:
        if self.done:
            return
        if not self.started:
            if not self._graph_ready():
                return
            self.started = True
            self._wall0 = self._pace_wall = time.perf_counter()
            if self.lockstep is not None:
                self.lockstep.start(self.plant.t, self._n_samples, self._n_events)
                self._owed = True
                return self._maybe_step()
        if self.lockstep is not None and not self.lockstep.is_open():
            self._owed = True
            return
        for _ in range(self._due_steps()):
            if self.done:
                break
            self._step_once()

    def _due_steps(self) -> int:
        """Steps to take at this tick: one, or up to CATCH_UP when the plant is behind its pace
        (a late tick is made up, not lost: the real-time factor holds over the run)."""
        rtf = self.params.real_time_factor
        if self.lockstep is not None or rtf <= 0:
            return 1
        behind = (time.perf_counter() - self._wall0) * rtf - (self.plant.t - self._sim0)
        return 1 + min(max(int(behind / self.step_s), 0), CATCH_UP - 1)

    def _step_once(self) -> None:
        try:
            out, applied = self.plant.take(until=self.params.horizon_s)
        except SimulationError as exc:
            self.get_logger().error(f"simulation failed: {exc}")
            self.diag.publish(2, f"simulation failed: {exc}")
            return self._finish(failed=str(exc))
        self._steps += 1
        self._publish_clock()
        for t, dc, q, decision in applied:
            self.get_logger().info(f"t={t:.3f}s {dc} q={q:g} (decision {decision})")
        for ev in out.events:
            msg = FaultEvent(event_id=ev.event_id, kind=ev.kind, bus=ev.bus,
                             fault_time_s=ev.fault.t_fault, clear_time_s=ev.fault.t_clear)
            msg.header.stamp, msg.header.frame_id = to_stamp(ev.t), "grid"
            self.event_pub.publish(msg)
            self._n_events += 1
            self.get_logger().info(f"t={ev.t:.3f}s fault {'applied' if ev.kind == 0 else 'cleared'}"
                                   f" at bus {ev.bus}")
        self._publish_samples(out.samples)
        if out.energy is not None:
            self.energy_pub.publish(_energy_msg(out.energy))
        if self._steps % 60 == 0:
            self._report_pace()
        if self.plant.t >= self.params.horizon_s - 1e-9:
            return self._finish()
        if self.lockstep is not None:
            self.lockstep.tick(self.plant.t, self._n_samples, self._n_events)
            if self.params.real_time_factor == 0:
                self._owed = True  # as fast as possible: the next ack completing steps on

    def _publish_samples(self, samples) -> None:
        """The step's samples: one PmuBatch (none when empty), and each on its PMU's topic if
        that has a subscriber (a recorder, a viewer, a supervisor taking per-PMU topics); an
        unread topic costs no message (3,300 a second on WECC-179)."""
        if not samples:
            return
        self.batch_pub.publish(pmu_batch.pack(samples, self.plant.t))
        for s in samples:
            pub = self.pmu_pubs[s.pmu_id]
            if pub.get_subscription_count() > 0:
                pub.publish(_to_msg(s))
        self._n_samples += len(samples)

    def _report_pace(self) -> None:
        """/diagnostics: OK while stepping at the asked pace, WARN when behind (real time lost)."""
        want = self.params.real_time_factor
        now = time.perf_counter()
        recent = (self.plant.t - self._pace_sim) / max(now - self._pace_wall, 1e-9)
        self._pace_sim, self._pace_wall = self.plant.t, now
        values = {"t": f"{self.plant.t:.3f}", "rtf": f"{self.rtf():.3f}",
                  "rtf_recent": f"{recent:.3f}", "target_rtf": f"{want:g}"}
        if want > 0 and self.lockstep is None and recent < BEHIND * want:
            if not self._behind:
                self.get_logger().warning(f"t={self.plant.t:.3f}s falling behind: real-time "
                                          f"factor {recent:.2f} < {want:g} asked")
            self._behind = True
            return self.diag.publish(1, f"falling behind: real-time factor {recent:.2f} < "
                                        f"{want:g}", values)
        self._behind = False
        self.diag.ok("stepping", values)

    def rtf(self) -> float:
        wall = time.perf_counter() - self._wall0
        return (self.plant.t - self._sim0) / wall if wall > 0 else 0.0

    def _finish(self, failed: str = "") -> None:
        self.done = True
        self.timer.cancel()
        if self.lockstep is not None:
            self.lockstep.stop()
        res = self.plant.result()
        self.plant.close()
        self.get_logger().info(f"horizon reached: t={self.plant.t:.3f}s S={res['S']:.6g} "
                               f"(from t0={res['t0']:.3f}s), real-time factor {self.rtf():.2f}")
        if self.params.result_path:
            lockstep = self.lockstep.summary() if self.lockstep is not None else None
            write_result(Path(self.params.result_path), res, self.rtf(), failed,
                         self.case.case_id, lockstep)


def _to_msg(s) -> PmuSample:
    m = PmuSample(seq=s.seq, bus=s.bus, frequency_hz=s.frequency, rocof_hz_s=s.rocof,
                  voltage_pu=s.vm, voltage_angle_rad=s.va, flow_ids=list(s.flow_ids),
                  flow_mw=[float(v) for v in s.flows], stat=s.stat)
    m.header.stamp, m.header.frame_id = to_stamp(max(s.stamp, 0.0)), s.pmu_id
    return m


def _energy_msg(e) -> PlantEnergy:
    m = PlantEnergy(energy=e.energy, energy_t0=e.energy_t0, ratio=e.ratio, t0_s=e.t0)
    m.header.stamp, m.header.frame_id = to_stamp(e.t), "grid"
    return m


def write_result(path: Path, res: dict, rtf: float, failed: str, case_id: str,
                 lockstep: dict | None = None) -> None:
    """The run: E(t) trace (npz) and a JSON summary beside it, written atomically."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp.npz")
    np.savez_compressed(tmp, t=res["t"], E=res["E"])
    tmp.replace(path.with_suffix(".npz"))
    summary = {"case": case_id, "S": res["S"], "t0": res["t0"], "q_log": res["q_log"],
               "events": res["events"], "real_time_factor": rtf, "failed": failed,
               "lockstep": lockstep}
    tmpj = path.with_suffix(".tmp.json")
    tmpj.write_text(json.dumps(summary, indent=2))
    tmpj.replace(path.with_suffix(".json"))


NODE_CLASS = GridSimNode


def main(args: list[str] | None = None) -> int:
    return run_node(GridSimNode, args if args is not None else sys.argv)


if __name__ == "__main__":
    sys.exit(main())
