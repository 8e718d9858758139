"""`ibr_agent` node: one per DC. Applies q after the injected command latency, heartbeats its
DcStatus signed with its own key (signing_key), and can be taken out of service at runtime; a
command not signed by the coordinator's key (coordinator.pub in trusted_keys) is refused, ERROR
on /diagnostics. The policy is tac.runtime.agent.AgentApp's;
this node wires its inputs and runs its effects."""

from __future__ import annotations

import sys

from rclpy.clock import Clock, ClockType
from rclpy.node import Node

from tac.errors import ConfigError
from tac.grid.case import load_case
from tac.runtime import AgentCore, topics
from tac.runtime.agent import AgentApp
from tac.runtime.auth import DC_STATUS, KEY_COORDINATOR
from tac.runtime.lockstep import Tick, agent_role
from tac_msgs.msg import DcStatus, SwitchCommand
from tac_msgs.srv import SetInService
from tac_ros import qos
from tac_ros.convert import now_s
from tac_ros.diagnostics import Diagnostics
from tac_ros.effects import EffectRunner, publish_as
from tac_ros.lockstep import LockstepPeer
from tac_ros.messages import status_msg
from tac_ros.node import declare_params, run_node
from tac_ros.params import IbrAgentParams, latency
from tac_ros.security import keys_for, signed

HELLO_PERIOD_S = 0.25  #: wall s between statuses until sim time runs


class IbrAgentNode(Node):
    def __init__(self, node_name: str = "ibr_agent", **kwargs) -> None:
        super().__init__(node_name, **kwargs)
        p = self.params = declare_params(self, IbrAgentParams, self._on_params)
        case = load_case(p.case, check_network=False)
        if p.dc_id not in case.dc_ids:
            raise ConfigError(f"dc_id {p.dc_id!r} is not a DC of case {case.case_id} (its DCs: "
                              f"{', '.join(case.dc_ids)}); give -p dc_id:=<one of them> and the "
                              "graph's params file (config/nodes/<case>.yaml)")
        self.diag = Diagnostics(self)
        self.core = AgentCore(p.dc_id, latency(p.command_latency, "command_latency"),
                              in_service=p.in_service, seed=p.seed)
        self.keys = keys_for(self, self.diag, p, p.dc_id, [KEY_COORDINATOR],
                             "commands are accepted unchecked (anyone on the domain can switch "
                             "this DC) and statuses go unsigned (a plant holding keys refuses "
                             "them)")
        if self.keys is not None:
            self.core.verifier = self.keys.command_verifier(p.command_window_s)
        # the agent's names are the graph's (<graph ns>/ibr/<dc>/...), wherever the agent runs
        gns = topics.agent_graph_namespace(self.get_namespace(), p.dc_id)
        self.cmd_topic = topics.join(gns, topics.q_cmd(p.dc_id))
        self.app = AgentApp(self.core, lockstep=p.lockstep, cmd_topic=self.cmd_topic)
        self.status_pub = self.create_publisher(DcStatus, topics.join(gns, topics.dc_status(p.dc_id)),
                                                qos.RELIABLE)
        self.run = EffectRunner(self, self.diag, {
            topics.dc_status(p.dc_id): publish_as(self.status_pub,
                                                  signed(status_msg, self.keys, DC_STATUS))})
        self.lockstep: LockstepPeer | None = None
        on_cmd = self._on_cmd
        if p.lockstep:  # the second driver: commands applied on the plant's ticks
            self.lockstep = LockstepPeer(self, agent_role(p.dc_id), self.diag,
                                         handle=self._on_tick, report=self.app.lockstep_report,
                                         graph_ns=gns)
            on_cmd = self._on_cmd_lockstep
        self.create_subscription(SwitchCommand, self.cmd_topic, on_cmd, qos.RELIABLE)
        self.create_service(SetInService, topics.join(gns, topics.set_in_service(p.dc_id)),
                            self._on_set_in_service)
        self.create_timer(p.heartbeat_period_s, self._publish_status)
        # the heartbeat runs on sim time, which stands still until the plant steps, and the plant
        # waits to hear every agent before it steps: say hello on the steady clock until then
        self._hello = self.create_timer(HELLO_PERIOD_S, self._say_hello,
                                        clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(f"ibr_agent up: {p.model_dump()}")

    def _publish_status(self) -> None:
        self.run([self.app.status(now_s(self))])

    def _say_hello(self) -> None:
        if self.get_clock().now().nanoseconds > 0 and self._hello is not None:
            self.destroy_timer(self._hello)  # sim time runs: the heartbeat has taken over
            self._hello = None
            return
        self._publish_status()

    def _on_cmd(self, msg: SwitchCommand) -> None:
        self.run(self.app.on_command(msg, now_s(self)))

    def _on_cmd_lockstep(self, msg: SwitchCommand) -> None:
        self.lockstep.received("commands")  # every message counts (the coordinator's sends)
        self.run(self.app.on_command(msg, now_s(self), self.lockstep.handled_t))
        self.lockstep.ack()

    def _on_tick(self, tick: Tick, held: dict[str, list]) -> None:
        """Apply every command due at or before the tick (the peer acks after)."""
        self.run(self.app.on_tick(tick.t, now_s(self)))

    def _on_params(self, p: IbrAgentParams, changed: set[str]) -> None:
        """Tunable while running: the injected latency and the in-service flag."""
        if "command_latency" in changed:
            self.core.latency = latency(p.command_latency, "command_latency")
        if "in_service" in changed:
            self.run(self.app.set_in_service(p.in_service, now_s(self)))
        self.params = p

    def _on_set_in_service(self, req: SetInService.Request, res: SetInService.Response):
        self.run(self.app.set_in_service(bool(req.in_service), now_s(self)))
        res.success, res.message = True, f"{self.params.dc_id} in_service={self.core.in_service}"
        self.get_logger().info(res.message)
        return res


NODE_CLASS = IbrAgentNode


def main(args: list[str] | None = None) -> int:
    return run_node(IbrAgentNode, args if args is not None else sys.argv)


if __name__ == "__main__":
    sys.exit(main())
