"""`ibr_agent` node: one per DC. Applies q after the injected command latency, heartbeats its
DcStatus, and can be taken out of service at runtime; a command not signed by the coordinator's
key (verify_key) is refused, ERROR on /diagnostics. Logic: tac.runtime.AgentCore and
tac.runtime.auth."""

from __future__ import annotations

import math
import sys

from rclpy.clock import Clock, ClockType
from rclpy.node import Node

from tac.errors import ConfigError
from tac.grid.case import load_case
from tac.runtime import AgentCore, Command
from tac.runtime.lockstep import NO_DUE, TOL, Tick, agent_role
from tac_msgs.msg import DcStatus, SwitchCommand
from tac_msgs.srv import SetInService
from tac_ros import qos, topics, validate
from tac_ros.convert import now_s, to_seconds
from tac_ros.diagnostics import Diagnostics
from tac_ros.lockstep import LockstepPeer
from tac_ros.node import declare_params, run_node
from tac_ros.params import IbrAgentParams, latency
from tac_ros.security import check_command, verifier_for


class IbrAgentNode(Node):
    def __init__(self, node_name: str = "ibr_agent", **kwargs) -> None:
        super().__init__(node_name, **kwargs)
        p = self.params = declare_params(self, IbrAgentParams, self._on_params)
        case = load_case(p.case, check_network=False)
        if p.dc_id not in case.dc_ids:
            raise ConfigError(f"dc_id {p.dc_id!r} is not a DC of case {case.case_id} (its DCs: "
                              f"{', '.join(case.dc_ids)}); give -p dc_id:=<one of them> and the "
                              "graph's params file (config/nodes/<case>.yaml)")
        self.core = AgentCore(p.dc_id, latency(p.command_latency, "command_latency"),
                              in_service=p.in_service, seed=p.seed)
        self.diag = Diagnostics(self)
        self.core.verifier = verifier_for(self, self.diag, p.verify_key, p.insecure,
                                          p.command_window_s)
        # the agent's names are the graph's (<graph ns>/ibr/<dc>/...), wherever the agent runs
        gns = topics.agent_graph_namespace(self.get_namespace(), p.dc_id)
        self.cmd_topic = topics.join(gns, topics.q_cmd(p.dc_id))
        self.status_pub = self.create_publisher(DcStatus, topics.join(gns, topics.dc_status(p.dc_id)),
                                                qos.RELIABLE)
        self.create_subscription(SwitchCommand, self.cmd_topic, self._on_cmd, qos.RELIABLE)
        self.create_service(SetInService, topics.join(gns, topics.set_in_service(p.dc_id)),
                            self._on_set_in_service)
        self.create_timer(p.heartbeat_period_s, self._publish_status)
        # the heartbeat runs on sim time, which stands still until the plant steps, and the plant
        # waits to hear every agent before it steps: say hello on the steady clock until then
        self._hello = self.create_timer(0.25, self._say_hello,
                                        clock=Clock(clock_type=ClockType.STEADY_TIME))
        self._due_timer = None  # one-shot, at the next command's due time (no polling)
        self.lockstep: LockstepPeer | None = None
        if p.lockstep:  # commands are applied on the plant's ticks, at stamp + latency
            self.lockstep = LockstepPeer(self, agent_role(p.dc_id), self.diag,
                                         handle=self._on_tick, report=self._lockstep_report,
                                         graph_ns=gns)
        self.get_logger().info(f"ibr_agent up: {p.model_dump()}")

    def _say_hello(self) -> None:
        if self.get_clock().now().nanoseconds > 0 and self._hello is not None:
            self.destroy_timer(self._hello)  # sim time runs: the heartbeat has taken over
            self._hello = None
            return
        self._publish_status()

    def _on_cmd(self, msg: SwitchCommand) -> None:
        if self.lockstep is not None:  # every message counts (the coordinator counts its sends)
            self.lockstep.received("commands")
        self._command(msg)
        self._step()

    def _command(self, msg: SwitchCommand) -> None:
        topic = self.cmd_topic
        if msg.dc_id != self.params.dc_id:
            return self.diag.dropped_message(topic, f"dc_id {msg.dc_id!r} is not {self.params.dc_id!r}")
        if not math.isfinite(msg.q) or msg.q not in (0.0, 1.0):
            return self.diag.dropped_message(topic, f"q={msg.q!r} is not 0 or 1")
        why = validate.stamp(msg.header.stamp)  # (its window is the verifier's)
        if why is not None:
            return self.diag.dropped_message(topic, why)
        now = now_s(self)
        stamp = to_seconds(msg.header.stamp) or now
        if not self.diag.stamp_ok(topic, stamp, now):
            return None
        why = check_command(self.core, msg, self.get_clock().now().nanoseconds)
        if why is not None:  # not the coordinator's, or not now: never queued
            return self.diag.rejected_command(topic, why)
        if self.lockstep is not None:
            now = stamp  # lockstep: due exactly at stamp + latency, whatever this clock reads
        if not self.core.command(Command(msg.decision_id, msg.q, stamp), now):
            why = "out of service" if not self.core.in_service else "lost (injected loss)"
            self.get_logger().info(f"command {msg.decision_id} not applied: {why}")

    def _step(self) -> None:
        if self.lockstep is not None:  # applied at the last tick handled, acked at once
            t = self.lockstep.handled_t
            if t is not None and self.core.step(t + TOL):
                self._publish_status()
            return self.lockstep.ack()
        if self.core.step(now_s(self)):
            self._publish_status()
            self.get_logger().info(f"t={now_s(self):.3f}s applied q={self.core.q:g} (decision "
                                   f"{self.core.decision_id}, latency "
                                   f"{self.core.last_latency * 1e3:.1f} ms)")
        self._arm()

    def _arm(self) -> None:
        """One-shot timer at the next due command (node clock: sim time when use_sim_time)."""
        if self._due_timer is not None:
            self.destroy_timer(self._due_timer)
            self._due_timer = None
        due = self.core.queue.next_due()
        if due is not None:
            self._due_timer = self.create_timer(max(due - now_s(self), 1e-6), self._step)

    # -- lockstep (tac_ros.lockstep.LockstepPeer) -------------------------------------------
    def _on_tick(self, tick: Tick, held: dict[str, list]) -> None:
        """Apply every command due at or before the tick (the peer acks after)."""
        if self.core.step(tick.t + TOL):
            self._publish_status()

    def _lockstep_report(self) -> dict:
        due = self.core.queue.next_due()
        return {"applied_decision_id": self.core.decision_id,
                "next_due": NO_DUE if due is None else due}

    def _on_params(self, p: IbrAgentParams, changed: set[str]) -> None:
        """Tunable while running: the injected latency and the in-service flag."""
        if "command_latency" in changed:
            self.core.latency = latency(p.command_latency, "command_latency")
        if "in_service" in changed:
            self.core.set_in_service(p.in_service)
            self._publish_status()
        self.params = p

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
