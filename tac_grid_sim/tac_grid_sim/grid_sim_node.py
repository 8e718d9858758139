"""`grid_sim` node: the plant. Steps the simulation on a fixed grid at a real-time factor,
publishes /clock, impaired PMU samples when they arrive (all of a step in one PmuBatch; on each
PMU's own topic too while someone listens there), and FaultEvents (applied / cleared: the
protection signal); applies each DC's q when that agent's DcStatus arrives (signed by that agent: tac.runtime.auth;
the events and batches are signed with the plant's key). The policy is
tac.runtime.plant_app.PlantApp's (over tac.runtime.PlantLoop); this node wires its inputs,
runs its effects, and drives it with the stepping chosen at wiring: paced in real time
(PacedStepping) or one step per completed lockstep barrier (tac_ros.lockstep.LockstepStepping)."""

from __future__ import annotations

import functools
import sys
import threading
import time

from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.node import Node
from rosgraph_msgs.msg import Clock

from tac.errors import ConfigError
from tac.grid import load_case, make_engine
from tac.grid.fault import Fault
from tac.runtime import pmu_batch, topics
from tac.runtime.auth import DC_STATUS, FAULT_EVENT, KEY_PLANT, PMU_BATCH, sign_message
from tac.runtime.plant import PlantLoop, PlantRunner, fleet_configs
from tac.runtime.plant_app import PacedStepping, PlantApp, StepSamples
from tac_msgs.msg import DcStatus, FaultEvent, PlantEnergy, PmuBatch, PmuSample
from tac_msgs.srv import InjectFault
from tac_ros import qos
from tac_ros.diagnostics import Diagnostics
from tac_ros.effects import EffectRunner, publish_as
from tac_ros.lockstep import LockstepPlant, LockstepStepping
from tac_ros.messages import clock_msg, energy_msg, event_msg, sample_msg
from tac_ros.node import declare_params, run_node
from tac_ros.params import GridSimParams
from tac_ros.security import keys_for, signed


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
        step_s = p.step_s or engine.dt
        runner = PlantRunner(self.case, engine, fleet_configs(self.case, p.pmu_config), step_s)
        self.plant = PlantLoop(runner, ahead=not p.lockstep)  # lockstep: step by step
        self.app = PlantApp(self.case, self.plant, step_s, horizon_s=p.horizon_s,
                            real_time_factor=p.real_time_factor,
                            fault_duration_s=p.fault_duration_s,
                            wait_for_graph_s=p.wait_for_graph_s, lockstep=p.lockstep,
                            result_path=p.result_path)
        self.get_logger().info(f"{p.engine} engine ready in {time.perf_counter() - t0:.1f}s "
                               f"({self.case.case_id}, OC {engine.oc.name}, "
                               f"{len(runner.fleet.streams)} PMUs, DCs {self.case.dc_ids})")
        self.diag = Diagnostics(self)
        self.keys = keys_for(self, self.diag, p, KEY_PLANT, list(self.case.dc_ids),
                             "fault events and PMU batches go unsigned and any node on the "
                             "domain can switch a DC with a DcStatus")
        if self.keys is not None:
            self.app.status_auth = self.keys.verifier(DC_STATUS, list(self.case.dc_ids))
        self.clock_pub = self.create_publisher(Clock, topics.CLOCK, qos.CLOCK)
        self.event_pub = self.create_publisher(FaultEvent, topics.EVENTS, qos.RELIABLE)
        self.batch_pub = self.create_publisher(PmuBatch, topics.PMU_BATCH, qos.pmu(p.lockstep))
        self.pmu_pubs = {pid: self.create_publisher(PmuSample, topics.pmu(pid), qos.pmu(p.lockstep))
                         for pid in runner.fleet.streams}
        self.run = EffectRunner(self, self.diag, {
            topics.CLOCK: publish_as(self.clock_pub, clock_msg),
            topics.EVENTS: publish_as(self.event_pub, signed(event_msg, self.keys, FAULT_EVENT)),
            topics.PMU_BATCH: self._publish_samples,
            topics.ENERGY: publish_as(self.create_publisher(PlantEnergy, topics.ENERGY,
                                                            qos.RELIABLE), energy_msg)})
        # inputs in a callback group of their own, so that a multi-threaded executor serves them
        # while the plant is behind real time (its step timer always due); the plant is shared
        # under a lock
        self._lock = threading.RLock()
        inputs = MutuallyExclusiveCallbackGroup()
        for dc in self.case.dc_ids:  # each topic knows its DC: another DC's id on it is refused
            self.create_subscription(DcStatus, topics.dc_status(dc),
                                     functools.partial(self._on_status, dc), qos.RELIABLE,
                                     callback_group=inputs)
        self.create_service(InjectFault, topics.INJECT_FAULT, self._on_inject,
                            callback_group=inputs)
        if p.fault_bus:
            self.plant.schedule_fault(Fault(p.fault_bus, p.fault_time_s,
                                            p.fault_time_s + p.fault_duration_s))
        self._created = time.perf_counter()
        period = self.app.step_s / p.real_time_factor if p.real_time_factor > 0 else 0.0
        self.lockstep: LockstepPlant | None = None  #: the barrier, under lockstep
        if p.lockstep:  # the second driver: one step per completed barrier
            self.stepping = LockstepStepping(self, self.app, self.diag, p.lockstep_timeout_s,
                                             self._lock, self._step)
            self.lockstep = self.stepping.barrier
            period = period or 0.05  # as fast as the acks allow: they drive the steps
        else:
            self.stepping = PacedStepping(self.app, self._step)
        self.timer = self.create_timer(period, self._on_timer)
        self.run([self.app.clock()])
        self.get_logger().info(f"grid_sim up: {p.model_dump()}")

    done = property(lambda self: self.app.done)
    started = property(lambda self: self.app.started)

    @_locked
    def _on_status(self, dc: str, msg: DcStatus) -> None:
        taken, fx = self.app.on_status(dc, msg)
        self.run(fx)
        if taken:
            self.stepping.status_heard(dc, msg.decision_id)

    @_locked
    def _on_inject(self, req: InjectFault.Request, res: InjectFault.Response):
        res.accepted, res.message, res.event_id, fx = self.app.on_inject(req)
        self.run(fx)
        return res

    def _readers(self) -> bool:
        pmus = self.batch_pub.get_subscription_count() > 0 or all(
            p.get_subscription_count() > 0 for p in self.pmu_pubs.values())
        return self.event_pub.get_subscription_count() > 0 and pmus and self.stepping.readers()

    @_locked
    def _on_timer(self) -> None:
        if self.app.done:
            return
        if self.app.started:
            return self.stepping.tick()
        ready, fx = self.app.graph_ready(self._readers(), time.perf_counter() - self._created)
        self.run(fx)
        if ready:
            self.app.start(time.perf_counter())
            self.stepping.started()

    def _step(self) -> None:
        self.run(self.app.step(time.perf_counter()))
        if self.app.done:
            self.timer.cancel()
            self.stepping.finished()

    def _publish_samples(self, s: StepSamples) -> None:
        """The step's samples: one PmuBatch, and each on its PMU's topic if that has a
        subscriber (a recorder, a viewer, a per-PMU supervisor): an unread topic costs nothing
        (3,300 messages a second on WECC-179)."""
        self.batch_pub.publish(sign_message(self.keys and self.keys.signer, PMU_BATCH,
                                            pmu_batch.pack(s.samples, s.t, PmuBatch())))
        for sample in s.samples:
            pub = self.pmu_pubs[sample.pmu_id]
            if pub.get_subscription_count() > 0:
                pub.publish(sample_msg(sample))


NODE_CLASS = GridSimNode


def main(args: list[str] | None = None) -> int:
    return run_node(GridSimNode, args if args is not None else sys.argv)


if __name__ == "__main__":
    sys.exit(main())
