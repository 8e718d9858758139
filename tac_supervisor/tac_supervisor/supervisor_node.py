"""`supervisor` node: per-PMU intake, alignment into frames with a wait deadline, repair of
dropped / late / NaN samples, quality flags, /diagnostics. Logic: tac.repair.Supervisor."""

from __future__ import annotations

import math
import sys

from rclpy.node import Node
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from tac.grid import load_case
from tac.pmu import PmuSample as CoreSample
from tac.repair import Supervisor, SupervisorConfig
from tac.runtime.lockstep import SUPERVISOR, Tick, TickGate
from tac.runtime.plant import fleet_configs
from tac_msgs.msg import PmuFrame, PmuSample
from tac_ros import qos, topics
from tac_ros.convert import now_s, to_seconds, to_stamp
from tac_ros.diagnostics import Diagnostics
from tac_ros.node import declare_params, run_node
from tac_ros.params import SupervisorParams


class SupervisorNode(Node):
    def __init__(self, node_name: str = "supervisor", **kwargs) -> None:
        super().__init__(node_name, **kwargs)
        p = self.params = declare_params(self, SupervisorParams, self._on_params)
        case = load_case(p.case)
        pmus = fleet_configs(case, p.pmu_config)
        self.sup = Supervisor(SupervisorConfig.for_pmus(
            pmus, fps=pmus[0].fps, lag=p.lag_time_s, method=p.repair_method))
        self.diag = Diagnostics(self)
        self.frame_pub = self.create_publisher(PmuFrame, topics.FRAMES, qos.RELIABLE)
        for c in pmus:
            self.create_subscription(PmuSample, topics.pmu(c.pmu_id), self._on_sample, qos.PMU)
        self.gate: TickGate | None = None
        self._held: list[CoreSample] = []  # lockstep: samples of the tick not yet handled
        self._n_samples = self._n_frames = 0
        if p.lockstep:
            self.gate = TickGate()
            self.ack_pub = self.create_publisher(Float64MultiArray, topics.LOCKSTEP_ACK, qos.ACK)
            self.create_subscription(Float64MultiArray, topics.LOCKSTEP_TICK, self._on_tick,
                                     qos.TICK)
        else:
            self.create_timer(p.poll_period_s, self._poll)
        self.create_timer(p.diagnostics_period_s, self._diagnostics)
        self.get_logger().info(f"supervisor up: {len(pmus)} PMUs, {len(self.sup.channels)} "
                               f"channels at {pmus[0].fps} fps, {p.model_dump()}")

    def _on_sample(self, msg: PmuSample) -> None:
        topic = topics.pmu(msg.header.frame_id)
        if self.gate is not None:
            self._n_samples += 1  # every message counts: the plant counts what it published
        if len(msg.flow_ids) != len(msg.flow_mw):
            self.diag.dropped_message(
                topic, f"{len(msg.flow_mw)} flows for {len(msg.flow_ids)} flow ids")
            return self._try_tick() if self.gate is not None else None
        stamp = to_seconds(msg.header.stamp)
        if not math.isfinite(stamp):
            self.diag.dropped_message(topic, "non-finite stamp")
            return self._try_tick() if self.gate is not None else None
        if self.gate is None and not self.diag.stamp_ok(topic, stamp, now_s(self)):
            return None
        s = CoreSample(pmu_id=msg.header.frame_id, seq=msg.seq, bus=msg.bus, stamp=stamp,
                       frequency=msg.frequency_hz, rocof=msg.rocof_hz_s, vm=msg.voltage_pu,
                       va=msg.voltage_angle_rad, flow_ids=tuple(msg.flow_ids),
                       flows=list(msg.flow_mw), stat=msg.stat)
        if self.gate is not None:
            self._held.append(s)
            return self._try_tick()
        self._push(s, now_s(self))

    def _push(self, s: CoreSample, now: float) -> None:
        verdict = self.sup.push(s, now=now)
        if verdict in ("unknown", "malformed"):
            self.diag.dropped_message(topics.pmu(s.pmu_id), self.sup.last_reject or verdict)

    # -- lockstep: samples are received at the plant's tick, frames emitted per tick -----------
    def _on_tick(self, msg: Float64MultiArray) -> None:
        tick = Tick.parse(msg.data)
        if tick is None:
            return self.diag.dropped_message(topics.LOCKSTEP_TICK, "malformed tick")
        if self.gate.offer(tick):
            return self._ack()
        self._try_tick()

    def _try_tick(self) -> None:
        tick = self.gate.take(self.gate.tick is not None and self._n_samples >= self.gate.tick.samples)
        if tick is None:
            return
        held, self._held = self._held, []
        for s in sorted(held, key=lambda s: (s.stamp, s.pmu_id, s.seq)):  # arrival order varies
            self._push(s, tick.t)
        self._poll(tick.t)
        self._ack()

    def _ack(self) -> None:
        msg = Float64MultiArray(data=[self.gate.handled_t, float(self._n_samples),
                                      float(self._n_frames)])
        msg.layout.dim = [MultiArrayDimension(label=SUPERVISOR)]
        self.ack_pub.publish(msg)

    def _poll(self, now: float | None = None) -> None:
        for f in self.sup.poll(now_s(self) if now is None else now):
            m = PmuFrame(frame_index=f.index, channel_names=list(f.channels),
                         values=[float(v) for v in f.values],
                         quality=[int(q) for q in f.quality], repair_count=f.repair_count,
                         worst_latency_s=0.0 if math.isnan(f.worst_latency) else f.worst_latency)
            m.header.stamp, m.header.frame_id = to_stamp(f.time), "supervisor"
            self.frame_pub.publish(m)
            self._n_frames += 1

    def _on_params(self, p: SupervisorParams, changed: set[str]) -> None:
        """Tunable while running: the lag time."""
        if "lag_time_s" in changed:
            self.sup.set_lag(p.lag_time_s)
        self.params = p

    def _diagnostics(self) -> None:
        self.diag.ok("supervisor", self.sup.diagnostics())


NODE_CLASS = SupervisorNode


def main(args: list[str] | None = None) -> int:
    return run_node(SupervisorNode, args if args is not None else sys.argv)


if __name__ == "__main__":
    sys.exit(main())
