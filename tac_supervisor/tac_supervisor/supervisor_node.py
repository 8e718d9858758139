"""`supervisor` node: PMU intake (one PmuBatch per plant step, or one topic per PMU), alignment
into frames with a wait deadline, repair of dropped / late / NaN samples, quality flags,
/diagnostics. The policy is tac.repair.app.SupervisorApp's (over tac.repair.Supervisor); this
node wires its inputs and runs its effects."""

from __future__ import annotations

import sys
from functools import partial

from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.node import Node

from tac.grid import load_case
from tac.repair import Supervisor, SupervisorConfig
from tac.repair.app import SupervisorApp
from tac.runtime import topics
from tac.runtime.auth import KEY_PLANT, KEY_SUPERVISOR, PMU_BATCH, PMU_FRAME
from tac.runtime.lockstep import SUPERVISOR, Tick
from tac.runtime.plant import fleet_configs
from tac_msgs.msg import PmuBatch, PmuFrame, PmuSample
from tac_ros import qos
from tac_ros.convert import now_s
from tac_ros.diagnostics import Diagnostics
from tac_ros.effects import EffectRunner, publish_as
from tac_ros.lockstep import LockstepPeer
from tac_ros.messages import frame_msg
from tac_ros.node import declare_params, run_node
from tac_ros.params import SupervisorParams
from tac_ros.security import keys_for, signed

UNSIGNED_SAMPLES = ("pmu_intake per_pmu: PmuSamples are not signed (only grid/pmu_batch is): "
                    "any node on the domain can feed this supervisor forged samples")


class SupervisorNode(Node):
    def __init__(self, node_name: str = "supervisor", **kwargs) -> None:
        super().__init__(node_name, **kwargs)
        p = self.params = declare_params(self, SupervisorParams, self._on_params)
        pmus = fleet_configs(load_case(p.case), p.pmu_config)
        self.pmus = {c.pmu_id: c for c in pmus}
        self.sup = Supervisor(SupervisorConfig.for_pmus(
            pmus, fps=pmus[0].fps, lag=p.lag_time_s, method=p.repair_method))
        self.app = SupervisorApp(self.sup, self.pmus, p.pmu_intake)
        self.diag = Diagnostics(self)
        self.keys = keys_for(self, self.diag, p, KEY_SUPERVISOR, [KEY_PLANT],
                             "frames go unsigned (a coordinator holding keys refuses them) and "
                             "PMU batches are taken unchecked")
        if self.keys is not None:
            self.app.batch_auth = self.keys.verifier(PMU_BATCH, [KEY_PLANT])
            if p.pmu_intake == "per_pmu":
                self.get_logger().warning(UNSIGNED_SAMPLES)
                self.diag.publish(DiagnosticStatus.WARN, UNSIGNED_SAMPLES)
        self.frame_pub = self.create_publisher(PmuFrame, topics.FRAMES, qos.RELIABLE)
        self.run = EffectRunner(self, self.diag, {
            topics.FRAMES: publish_as(self.frame_pub, signed(frame_msg, self.keys, PMU_FRAME))})
        self.lockstep: LockstepPeer | None = None
        on_batch, on_sample = self._on_batch, self._on_sample
        if p.lockstep:  # the second driver: samples held until the plant's tick is complete
            self.lockstep = LockstepPeer(
                self, SUPERVISOR, self.diag, handle=self._on_tick,
                need=lambda tick: {"samples": tick.samples},
                report=lambda: {"frames_sent": self.app.frames_sent})
            on_batch, on_sample = self._hold_batch, self._hold_sample
        else:
            self.create_timer(p.poll_period_s, lambda: self.run(self.app.poll(now_s(self))))
        if p.pmu_intake == "batch":
            self.create_subscription(PmuBatch, topics.PMU_BATCH, on_batch, qos.pmu(p.lockstep))
        else:  # each topic knows its PMU: a sample naming another one is malformed
            for c in pmus:
                self.create_subscription(PmuSample, topics.pmu(c.pmu_id), partial(on_sample, c),
                                         qos.pmu(p.lockstep))
        self.create_timer(p.diagnostics_period_s, lambda: self.run([self.app.diagnostics()]))
        self.get_logger().info(f"supervisor up: {len(pmus)} PMUs, {len(self.sup.channels)} "
                               f"channels at {pmus[0].fps} fps, {p.model_dump()}")

    @property
    def samples_in(self) -> int:
        return self.app.samples_in

    # -- real time: each message at its arrival time (read once: 3,300 samples/s on WECC-179) -
    def _on_batch(self, msg: PmuBatch) -> None:
        self.run(self.app.on_batch(msg, now_s(self)))

    def _on_sample(self, pmu, msg: PmuSample) -> None:
        self.run(self.app.on_sample(pmu, msg, now_s(self)))

    # -- lockstep: every message counts (the plant counts what it sent) ---------------------
    def _hold_batch(self, msg: PmuBatch) -> None:
        samples, dropped = self.app.batch_samples(msg, received=now_s(self))
        self.run(dropped)
        self.lockstep.received_many("samples", samples, len(msg.pmu_ids))

    def _hold_sample(self, pmu, msg: PmuSample) -> None:
        s, dropped = self.app.sample_of(pmu, msg)
        self.run(dropped)
        self.lockstep.received("samples", s)

    def _on_tick(self, tick: Tick, held: dict[str, list]) -> None:
        self.run(self.app.on_tick(held["samples"], tick.t))

    def _on_params(self, p: SupervisorParams, changed: set[str]) -> None:
        """Tunable while running: the lag time."""
        if "lag_time_s" in changed:
            self.sup.set_lag(p.lag_time_s)
        self.params = p


NODE_CLASS = SupervisorNode


def main(args: list[str] | None = None) -> int:
    return run_node(SupervisorNode, args if args is not None else sys.argv)


if __name__ == "__main__":
    sys.exit(main())
