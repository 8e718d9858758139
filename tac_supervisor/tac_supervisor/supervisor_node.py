"""`supervisor` node: PMU intake (one PmuBatch per plant step, or one topic per PMU), alignment
into frames with a wait deadline, repair of dropped / late / NaN samples, quality flags,
/diagnostics. Logic: tac.repair.Supervisor."""

from __future__ import annotations

import math
import sys
from functools import partial

from rclpy.node import Node

from tac.grid import load_case
from tac.pmu import PmuSample as CoreSample
from tac.repair import Supervisor, SupervisorConfig
from tac.runtime.lockstep import SUPERVISOR, Tick
from tac.runtime.plant import fleet_configs
from tac_msgs.msg import PmuBatch, PmuFrame, PmuSample
from tac_ros import pmu_batch, qos, topics, validate
from tac_ros.convert import now_s, to_seconds, to_stamp
from tac_ros.diagnostics import Diagnostics
from tac_ros.lockstep import LockstepPeer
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
        self.pmus = {c.pmu_id: c for c in pmus}
        if p.pmu_intake == "batch":
            self.create_subscription(PmuBatch, topics.PMU_BATCH, self._on_batch,
                                     qos.pmu(p.lockstep))
        else:  # each topic knows its PMU: a sample naming another one is malformed
            for c in pmus:
                self.create_subscription(PmuSample, topics.pmu(c.pmu_id),
                                         partial(self._on_sample, c), qos.pmu(p.lockstep))
        self._n_frames = 0
        self.samples_in = 0
        self._before_clock = 0  # samples received before this node's first /clock
        # lockstep: samples are held until the plant's tick is complete, taken at its time
        self.lockstep: LockstepPeer | None = None
        if p.lockstep:
            self.lockstep = LockstepPeer(
                self, SUPERVISOR, self.diag, handle=self._on_tick,
                need=lambda tick: {"samples": tick.samples},
                report=lambda: {"frames_sent": self._n_frames})
        else:
            self.create_timer(p.poll_period_s, self._poll)
        self.create_timer(p.diagnostics_period_s, self._diagnostics)
        self.get_logger().info(f"supervisor up: {len(pmus)} PMUs, {len(self.sup.channels)} "
                               f"channels at {pmus[0].fps} fps, {p.model_dump()}")

    def _on_sample(self, pmu, msg: PmuSample) -> None:
        self.samples_in += 1  # every PMU message that arrived, whatever became of it
        if self.lockstep is not None:  # every message counts: the plant counts what it sent
            return self.lockstep.received("samples", self._sample(pmu, msg))
        now = now_s(self)  # the arrival time: read once (3,300 samples/s on WECC-179)
        if not self._on_clock(now, 1):
            return
        s = self._sample(pmu, msg, now)
        if s is not None:
            self._push(s, now)

    def _on_batch(self, msg: PmuBatch) -> None:
        n = len(msg.pmu_ids)
        self.samples_in += n  # every sample that arrived, whatever became of it
        if self.lockstep is not None:  # the plant counts every sample it sent
            return self.lockstep.received_many("samples", self._batch_samples(msg), n)
        now = now_s(self)
        if not self._on_clock(now, n):
            return
        for s in self._batch_samples(msg, now):
            self._push(s, now)

    def _on_clock(self, now: float, n: int) -> bool:
        """False before this node's first /clock (sim time reads 0 while the plant has stepped:
        a supervisor started into a running graph): those ``n`` samples are not taken, counted
        and said once when the clock comes, not each reported as "ahead" of t = 0."""
        if now > 0.0:
            if self._before_clock:
                self.get_logger().info(f"on the graph's clock from t={now:.3f}s: "
                                       f"{self._before_clock} PMU samples received before it "
                                       "were not taken")
                self._before_clock = 0
            return True
        self._before_clock += n
        return False

    def _batch_samples(self, msg: PmuBatch, now: float | None = None) -> list[CoreSample]:
        """The batch's samples; each one dropped is said so (tac_ros.validate), or the whole
        batch (a broken layout; ``now``, not under lockstep: a stamp on another time base,
        checked once, since the plant stamps the batch and its samples on one clock)."""
        why = validate.pmu_batch(msg, now)
        if why is not None:
            self.diag.dropped_message(topics.PMU_BATCH, why)
            return []
        if now is not None and not self.diag.stamp_ok(topics.PMU_BATCH,
                                                      to_seconds(msg.header.stamp), now):
            return []
        taken = []
        for _, s, why in pmu_batch.unpack(msg, self.pmus):
            if s is None:
                self.diag.dropped_message(topics.PMU_BATCH, why)
            else:
                taken.append(s)
        return taken

    def _sample(self, pmu, msg: PmuSample, now: float | None = None) -> CoreSample | None:
        """The core sample of PMU ``pmu`` (the topic's), or None (dropped, with a diagnostic):
        ids, lengths, values and stamp are checked first (tac_ros.validate); ``now`` (not
        under lockstep): the arrival time, against which the stamp's time base is checked."""
        why = validate.pmu_sample(msg, pmu.pmu_id, pmu.bus, pmu.flows)
        if why is not None:
            self.diag.dropped_message(topics.pmu(pmu.pmu_id), why)
            return None
        stamp = to_seconds(msg.header.stamp)
        if now is not None and not self.diag.stamp_ok(topics.pmu(pmu.pmu_id), stamp, now):
            return None
        return CoreSample(pmu_id=msg.header.frame_id, seq=msg.seq, bus=msg.bus, stamp=stamp,
                          frequency=msg.frequency_hz, rocof=msg.rocof_hz_s, vm=msg.voltage_pu,
                          va=msg.voltage_angle_rad, flow_ids=tuple(msg.flow_ids),
                          flows=list(msg.flow_mw), stat=msg.stat)

    def _push(self, s: CoreSample, now: float) -> None:
        verdict = self.sup.push(s, now=now)
        if verdict in ("unknown", "malformed", "future", "duplicate"):  # not taken: dropped
            topic = topics.PMU_BATCH if self.params.pmu_intake == "batch" else topics.pmu(s.pmu_id)
            self.diag.dropped_message(topic, self.sup.last_reject or verdict)

    # -- lockstep: samples are received at the plant's tick, frames emitted per tick -----------
    def _on_tick(self, tick: Tick, held: dict[str, list]) -> None:
        # arrival order varies from run to run: push in (stamp, PMU, seq) order
        for s in sorted(held["samples"], key=lambda s: (s.stamp, s.pmu_id, s.seq)):
            self._push(s, tick.t)
        self._poll(tick.t)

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
        self.diag.ok("supervisor", {**self.sup.diagnostics(), "samples_in": self.samples_in})


NODE_CLASS = SupervisorNode


def main(args: list[str] | None = None) -> int:
    return run_node(SupervisorNode, args if args is not None else sys.argv)


if __name__ == "__main__":
    sys.exit(main())
