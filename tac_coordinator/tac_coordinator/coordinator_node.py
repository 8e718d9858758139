"""`coordinator` node: on the protection signal (fault cleared) it forms y0 from the supervisor's
frames, runs the surrogate over every admissible combination and switches each DC; every
command and decision is signed with the coordinator's key (signing_key); it takes only the
statuses, events and frames their senders signed (trusted_keys). The policy is
tac.coordinate.app.CoordinatorApp's; this node wires its inputs and runs its effects."""

from __future__ import annotations

import sys
from functools import partial
from pathlib import Path

import numpy as np
from rclpy.clock import Clock, ClockType
from rclpy.node import Node

from tac.coordinate import Coordinator
from tac.coordinate.app import CoordinatorApp, Decision
from tac.grid import load_case
from tac.learn import load_model
from tac.runtime import DcRoster, FeatureCapture, parse_feature_names, topics
from tac.runtime.auth import (
    DC_STATUS,
    FAULT_EVENT,
    KEY_COORDINATOR,
    KEY_PLANT,
    KEY_SUPERVISOR,
    PMU_FRAME,
)
from tac.runtime.capture import capture_for
from tac.runtime.lockstep import COORDINATOR, SUPERVISOR, Tick
from tac.runtime.switch_delay import SwitchDelay
from tac_msgs.msg import CoordinationDecision, DcStatus, FaultEvent, PmuFrame, SwitchCommand
from tac_ros import qos
from tac_ros.convert import now_s
from tac_ros.diagnostics import Diagnostics
from tac_ros.effects import EffectRunner, publish_as
from tac_ros.lockstep import LockstepPeer
from tac_ros.messages import command_msg, decision_msg
from tac_ros.node import declare_params, run_node
from tac_ros.params import CoordinatorParams, latency
from tac_ros.security import keys_for
from tac_ros.workspace import repo_root

DC_HEALTH_PERIOD_S = 0.5  #: sim s between the per-DC /diagnostics statuses
KEEP_WARM_S = 0.1  #: wall s between keep-warm decisions (Coordinator.keep_warm)


def default_model_path(case_id: str) -> Path:
    return repo_root() / "models" / case_id / "default"


class CoordinatorNode(Node):
    def __init__(self, node_name: str = "coordinator", **kwargs) -> None:
        super().__init__(node_name, **kwargs)
        p = self.params = declare_params(self, CoordinatorParams, self._on_params)
        case = load_case(p.case)
        path = Path(p.model) if p.model else default_model_path(case.case_id)
        self.model = model = load_model(path, case_hash=case.hash)
        coord = Coordinator(model, method=p.search, threads=1)  # one thread: no jitter
        warm_ms = coord.warm_up()  # the first live decision within the bench's p99
        tie, gens = parse_feature_names(model.y0_names)
        self.diag = Diagnostics(self)
        keys = keys_for(self, self.diag, p, KEY_COORDINATOR,
                        [KEY_PLANT, KEY_SUPERVISOR, *model.dc_ids],
                        "commands and decisions go unsigned (agents holding keys refuse them); "
                        "statuses, events and frames are taken unchecked")
        self.app = CoordinatorApp(
            coord, capture_for(model, case, p.y0_capture, p.steady_state_window_s),
            DcRoster(model.dc_ids, p.heartbeat_timeout_s), set(case.network["buses"]),
            signer=keys.signer if keys is not None else None,
            compute_latency=latency(p.compute_latency, "compute_latency"),
            switch_delay=SwitchDelay.parse(p.expected_latency), lockstep=p.lockstep,
            case_id=case.case_id, rng=np.random.default_rng(0))
        if keys is not None:  # who may say what: each agent its DC, the plant, the supervisor
            self.app.status_auth = keys.verifier(DC_STATUS, list(model.dc_ids))
            self.app.event_auth = keys.verifier(FAULT_EVENT, [KEY_PLANT])
            self.app.frame_auth = keys.verifier(PMU_FRAME, [KEY_SUPERVISOR])
        self.cmd_pubs = {d: self.create_publisher(SwitchCommand, topics.q_cmd(d), qos.RELIABLE)
                         for d in model.dc_ids}
        self.decision_pub = self.create_publisher(CoordinationDecision, topics.DECISION,
                                                  qos.LATCHED)
        self.last_decision: CoordinationDecision | None = None  #: the last one published
        sinks = {topics.q_cmd(d): publish_as(pub, command_msg) for d, pub in self.cmd_pubs.items()}
        sinks[topics.DECISION] = publish_as(self.decision_pub, self._decision_msg)
        self.run = EffectRunner(self, self.diag, sinks)
        self.lockstep: LockstepPeer | None = None
        if p.lockstep:  # the second driver: events and frames handled per plant tick
            self.lockstep = LockstepPeer(
                self, COORDINATOR, self.diag, handle=self._on_tick, need=self._tick_needs,
                report=lambda: {"decisions_sent": self.app.decisions_sent}, upstream=SUPERVISOR)
            on_frame = partial(self.lockstep.received, "frames")
            on_event = partial(self.lockstep.received, "events")
        else:
            on_frame, on_event = self._on_frame, self._on_event
        self.create_subscription(PmuFrame, topics.FRAMES, on_frame, qos.RELIABLE)
        self.create_subscription(FaultEvent, topics.EVENTS, on_event, qos.RELIABLE)
        for d in model.dc_ids:  # each topic knows its DC
            self.create_subscription(DcStatus, topics.dc_status(d), partial(self._on_status, d),
                                     qos.RELIABLE)
        self.create_timer(DC_HEALTH_PERIOD_S, lambda: self.run(self.app.health(now_s(self))))
        self.create_timer(KEEP_WARM_S, coord.keep_warm,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))  # wall time
        sd = self.app.switch_delay
        self.get_logger().info(
            f"coordinator up: model {model.model_id!r} ({path}), DCs {model.dc_ids}, "
            f"{len(tie)} tie-lines + {len(gens)} generator buses, search={p.search}, warm "
            f"({warm_ms:.2f} ms per decision), " + (
                f"delay-aware (trained on {model.switch_delays} s; switch delay "
                f"{sd.describe()})" if model.delay_aware else
                f"delay-blind (trained for {model.switch_delays} s)"))

    @property
    def capture(self) -> FeatureCapture:
        return self.app.capture

    @property
    def roster(self) -> DcRoster:
        return self.app.roster

    @property
    def signer(self):
        return self.app.signer

    def _decision_msg(self, d: Decision) -> CoordinationDecision:
        self.last_decision = decision_msg(d)
        return self.last_decision

    def _on_params(self, p: CoordinatorParams, changed: set[str]) -> None:
        """Tunable while running: the injected compute latency, the expected command latency."""
        if "compute_latency" in changed:
            self.app.compute_latency = latency(p.compute_latency, "compute_latency")
        if "expected_latency" in changed:
            self.app.set_expected_latency(p.expected_latency)
        self.params = p

    def _on_status(self, dc: str, msg: DcStatus) -> None:
        self.run(self.app.on_status(dc, msg, now_s(self)))

    def _on_frame(self, msg: PmuFrame) -> None:
        self.run(self.app.on_frame(msg, now_s(self)))

    def _on_event(self, msg: FaultEvent) -> None:
        self.run(self.app.on_event(msg, now_s(self)))

    def _tick_needs(self, tick: Tick) -> dict[str, int] | None:
        """A tick is complete with its events and the frames the supervisor sent up to it."""
        sup = self.lockstep.upstream_at(tick)
        return None if sup is None else {"events": tick.events, "frames": sup.frames_sent}

    def _on_tick(self, tick: Tick, held: dict[str, list]) -> None:
        for e in held["events"]:  # the plant's events of this step first, then the frames
            self.run(self.app.on_event(e, tick.t))
        for f in held["frames"]:
            self.run(self.app.on_frame(f, tick.t))


NODE_CLASS = CoordinatorNode


def main(args: list[str] | None = None) -> int:
    return run_node(CoordinatorNode, args if args is not None else sys.argv)


if __name__ == "__main__":
    sys.exit(main())
