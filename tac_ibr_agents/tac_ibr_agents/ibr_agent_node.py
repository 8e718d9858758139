"""`ibr_agent` node: one per DC. Applies q after the injected command latency, heartbeats its
DcStatus, and can be taken out of service at runtime. Logic: tac.runtime.AgentCore."""

from __future__ import annotations

import math
import sys

from rclpy.node import Node

from tac.runtime import AgentCore, Command
from tac_msgs.msg import DcStatus, SwitchCommand
from tac_msgs.srv import SetInService
from tac_ros import qos, topics
from tac_ros.convert import now_s, to_seconds
from tac_ros.diagnostics import Diagnostics
from tac_ros.node import declare_params, run_node
from tac_ros.params import IbrAgentParams, latency

STEP_S = 0.001  # how often due commands are checked (sim s); /clock granularity bounds it anyway


class IbrAgentNode(Node):
    def __init__(self, node_name: str = "ibr_agent", **kwargs) -> None:
        super().__init__(node_name, **kwargs)
        p = self.params = declare_params(self, IbrAgentParams)
        self.core = AgentCore(p.dc_id, latency(p.command_latency, "command_latency"),
                              in_service=p.in_service, seed=p.seed)
        self.diag = Diagnostics(self)
        self.status_pub = self.create_publisher(DcStatus, topics.dc_status(p.dc_id), qos.RELIABLE)
        self.create_subscription(SwitchCommand, topics.q_cmd(p.dc_id), self._on_cmd, qos.RELIABLE)
        self.create_service(SetInService, topics.set_in_service(p.dc_id), self._on_set_in_service)
        self.create_timer(STEP_S, self._step)
        self.create_timer(p.heartbeat_period_s, self._publish_status)
        self.get_logger().info(f"ibr_agent up: {p.model_dump()}")

    def _on_cmd(self, msg: SwitchCommand) -> None:
        topic = topics.q_cmd(self.params.dc_id)
        if msg.dc_id != self.params.dc_id:
            return self.diag.dropped_message(topic, f"dc_id {msg.dc_id!r} is not {self.params.dc_id!r}")
        if not math.isfinite(msg.q) or msg.q not in (0.0, 1.0):
            return self.diag.dropped_message(topic, f"q={msg.q!r} is not 0 or 1")
        now = now_s(self)
        stamp = to_seconds(msg.header.stamp) or now
        if not self.core.command(Command(msg.decision_id, msg.q, stamp), now):
            why = "out of service" if not self.core.in_service else "lost (injected loss)"
            self.get_logger().info(f"command {msg.decision_id} not applied: {why}")
        self._step()

    def _step(self) -> None:
        if self.core.step(now_s(self)):
            self._publish_status()

    def _on_set_in_service(self, req: SetInService.Request, res: SetInService.Response):
        self.core.set_in_service(bool(req.in_service))
        self._publish_status()
        res.success, res.message = True, f"{self.params.dc_id} in_service={self.core.in_service}"
        self.get_logger().info(res.message)
        return res

    def _publish_status(self) -> None:
        msg = DcStatus(dc_id=self.params.dc_id, applied_q=self.core.q,
                       in_service=self.core.in_service, decision_id=self.core.decision_id,
                       command_latency_s=self.core.last_latency)
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.header.frame_id = self.params.dc_id
        self.status_pub.publish(msg)


NODE_CLASS = IbrAgentNode


def main(args: list[str] | None = None) -> int:
    return run_node(IbrAgentNode, args if args is not None else sys.argv)


if __name__ == "__main__":
    sys.exit(main())
