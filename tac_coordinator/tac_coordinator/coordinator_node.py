"""`coordinator` node: on the protection signal (fault cleared) it forms y0 from the supervisor's
frames, runs the surrogate over every admissible combination (tac.coordinate) and switches each DC.
Out-of-service or silent DCs are forced off and left out of the search."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
from rclpy.node import Node
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from tac.coordinate import Coordinator
from tac.errors import ConfigError
from tac.grid import load_case
from tac.learn import all_combos, load_model
from tac.runtime import CapturedY0, DcRoster, FeatureCapture, parse_feature_names
from tac.runtime.confirm import CommandTracker
from tac.runtime.lockstep import COORDINATOR, SUPERVISOR, Tick, TickGate
from tac.runtime.roster import ERROR, OK, health
from tac_msgs.msg import CoordinationDecision, DcStatus, FaultEvent, PmuFrame, SwitchCommand
from tac_ros import qos, topics
from tac_ros.convert import now_s, to_seconds, to_stamp
from tac_ros.diagnostics import Diagnostics
from tac_ros.node import declare_params, run_node
from tac_ros.params import CoordinatorParams, latency
from tac_ros.workspace import repo_root

DC_HEALTH_PERIOD_S = 0.5  #: sim s between the per-DC /diagnostics statuses
DECISION_DEADLINE_S = 1.0  #: sim s after clearing: no decision by then is an ERROR


def default_model_path(case_id: str) -> Path:
    return repo_root() / "models" / case_id / "default"


class CoordinatorNode(Node):
    def __init__(self, node_name: str = "coordinator", **kwargs) -> None:
        super().__init__(node_name, **kwargs)
        p = self.params = declare_params(self, CoordinatorParams, self._on_params)
        case = load_case(p.case)
        path = Path(p.model) if p.model else default_model_path(case.case_id)
        self.model = load_model(path, case_hash=case.hash)
        self.coord = Coordinator(self.model, method=p.search, threads=1)  # one thread: no jitter
        warm_ms = self.coord.warm_up()  # the first live decision within the bench's p99
        tie, gens = parse_feature_names(self.model.feature_names)
        self.capture = FeatureCapture(tie, gens, case.reference_bus, p.steady_state_window_s)
        self.roster = DcRoster(self.model.dc_ids, p.heartbeat_timeout_s)
        self.tracker = CommandTracker()  # every command confirmed by the DC's status
        self.compute_latency = latency(p.compute_latency, "compute_latency")
        self.rng = np.random.default_rng(0)
        self.diag = Diagnostics(self)
        self.decision_id = 0
        self.event_id = 0
        self.last_decision: CoordinationDecision | None = None
        self.decision_pub = self.create_publisher(CoordinationDecision, topics.DECISION, qos.LATCHED)
        self.cmd_pubs = {d: self.create_publisher(SwitchCommand, topics.q_cmd(d), qos.RELIABLE)
                         for d in self.model.dc_ids}
        self.create_subscription(PmuFrame, topics.FRAMES, self._on_frame, qos.RELIABLE)
        self.create_subscription(FaultEvent, topics.EVENTS, self._on_event, qos.RELIABLE)
        for d in self.model.dc_ids:
            self.create_subscription(DcStatus, topics.dc_status(d), self._on_status, qos.RELIABLE)
        self._pending: list = []
        self._dc_levels: dict[str, int] = {}
        self._channels_key: int | None = None
        self._decided_event = 0
        self.create_timer(DC_HEALTH_PERIOD_S, self._publish_dc_health)  # sim time
        # lockstep: events and frames are held until the plant's tick and the supervisor's ack
        # for it are in, then handled at now = the tick time
        self.gate: TickGate | None = None
        self._n_events = self._n_frames = self._n_decisions = 0
        self._sup_ack: list[float] | None = None
        self._held_events: list[FaultEvent] = []
        self._held_frames: list[PmuFrame] = []
        self._now: float | None = None
        if p.lockstep:
            self.gate = TickGate()
            self.ack_pub = self.create_publisher(Float64MultiArray, topics.LOCKSTEP_ACK, qos.ACK)
            self.create_subscription(Float64MultiArray, topics.LOCKSTEP_TICK, self._on_tick,
                                     qos.TICK)
            self.create_subscription(Float64MultiArray, topics.LOCKSTEP_ACK, self._on_peer_ack,
                                     qos.ACK)
        self.get_logger().info(
            f"coordinator up: model {self.model.model_id!r} ({path}), DCs {self.model.dc_ids}, "
            f"{len(tie)} tie-lines + {len(gens)} generator buses, search={p.search}, warm "
            f"({warm_ms:.2f} ms per decision)")

    def _on_params(self, p: CoordinatorParams, changed: set[str]) -> None:
        """Tunable while running: the injected compute latency."""
        if "compute_latency" in changed:
            self.compute_latency = latency(p.compute_latency, "compute_latency")
        self.params = p

    # -- health --------------------------------------------------------------------------------
    def _publish_dc_health(self) -> None:
        """One /diagnostics status per DC (OK / WARN silent / ERROR out of service); a change of
        level is also logged, so a lost agent and its return are visible in the log."""
        now = self.now()
        for act in self.tracker.due(now):
            self._confirm(act)
        sts = []
        for h in health(self.roster, now):
            sts.append(self.diag.status(h.level, h.message, part=h.dc_id))
            before = self._dc_levels.get(h.dc_id)
            if before is not None and before != h.level:
                log = self.get_logger().info if h.level == OK else self.get_logger().warning
                log(f"t={now:.3f}s {h.dc_id}: {h.message}")
            self._dc_levels[h.dc_id] = h.level
        self.diag.publish_all(sts)

    def _check_channels(self, names: list[str]) -> None:
        """The frames' channels against the model's features: checked on the first frame and on
        every change; missing ones are named (ERROR), since no decision could ever be made."""
        key = hash(tuple(names))
        if key == self._channels_key:
            return
        self._channels_key = key
        try:
            self.capture.check_channels(names)
        except ConfigError as exc:
            self.get_logger().error(f"{topics.FRAMES}: {exc}: no decision is possible (is the "
                                    "supervisor on this graph's case?)")
            self.diag.publish(ERROR, f"{topics.FRAMES}: {exc}", {"case": self.params.case})

    def _arm_deadline(self, event_id: int) -> None:
        """ERROR with the reason when a cleared fault gets no decision within the deadline."""
        timer = None

        def check():
            self.destroy_timer(timer)
            if self._decided_event != event_id:
                why = self.capture.why_no_y0()
                self.get_logger().error(f"fault {event_id}: no decision {DECISION_DEADLINE_S:g}"
                                        f" s after clearing: {why}")
                self.diag.publish(ERROR, f"fault {event_id}: no decision: {why}",
                                  {"event_id": event_id})
        timer = self.create_timer(DECISION_DEADLINE_S, check)

    # -- inputs ------------------------------------------------------------------------------
    def now(self) -> float:
        """Sim time: the tick being handled under lockstep, else the node's clock."""
        return self._now if self._now is not None else now_s(self)

    def _on_status(self, msg: DcStatus) -> None:
        # heard when it was sent (its stamp), not when this node got to it: a backlog of a dead
        # agent's statuses must not look fresh
        sent = to_seconds(msg.header.stamp)
        heard_at = sent if 0 < sent <= now_s(self) + 1e-6 else now_s(self)
        if not self.roster.heard(msg.dc_id, heard_at, bool(msg.in_service), msg.applied_q,
                                 msg.decision_id):
            return self.diag.dropped_message(topics.dc_status(msg.dc_id),
                                             f"unknown dc_id {msg.dc_id!r}")
        act = self.tracker.status(msg.dc_id, msg.applied_q, msg.decision_id, self.now())
        if act is not None:
            self._confirm(act)

    def _on_event(self, msg: FaultEvent) -> None:
        if self.gate is not None and self._now is None:
            self._n_events += 1
            self._held_events.append(msg)
            return self._try_tick()
        if self.gate is None and not self.diag.stamp_ok(topics.EVENTS,
                                                        to_seconds(msg.header.stamp), self.now()):
            return None
        if msg.kind == FaultEvent.KIND_APPLIED:
            self.event_id = msg.event_id
            self.capture.fault_applied(msg.fault_time_s)
            self.get_logger().info(f"fault {msg.event_id} applied at bus {msg.bus}, "
                                   f"t={msg.fault_time_s:.3f}s; steady-state p_tl frozen")
        elif msg.kind == FaultEvent.KIND_CLEARED:
            if self.capture.t_fault is None:  # joined mid-event: no pre-fault window
                return self.diag.dropped_message(topics.EVENTS, "clearing without a fault applied")
            self.capture.fault_cleared(msg.clear_time_s)
            self._arm_deadline(msg.event_id)
        else:
            self.diag.dropped_message(topics.EVENTS, f"unknown FaultEvent kind {msg.kind}")

    def _on_frame(self, msg: PmuFrame) -> None:
        if self.gate is not None and self._now is None:
            self._n_frames += 1
            self._held_frames.append(msg)
            return self._try_tick()
        if len(msg.values) != len(msg.channel_names):
            return self.diag.dropped_message(
                topics.FRAMES, f"{len(msg.values)} values for {len(msg.channel_names)} channels")
        self._check_channels(list(msg.channel_names))
        if self.gate is None and not self.diag.stamp_ok(topics.FRAMES,
                                                        to_seconds(msg.header.stamp), self.now()):
            return None
        got = self.capture.add_frame(to_seconds(msg.header.stamp),
                                     dict(zip(msg.channel_names, msg.values, strict=True)))
        if got is not None:
            self._decide(got)

    # -- lockstep ----------------------------------------------------------------------------
    def _on_tick(self, msg: Float64MultiArray) -> None:
        tick = Tick.parse(msg.data)
        if tick is None:
            return self.diag.dropped_message(topics.LOCKSTEP_TICK, "malformed tick")
        if self.gate.offer(tick):
            return self._ack()
        self._try_tick()

    def _on_peer_ack(self, msg: Float64MultiArray) -> None:
        if msg.layout.dim and msg.layout.dim[0].label == SUPERVISOR and len(msg.data) >= 3:
            self._sup_ack = list(msg.data)
            self._try_tick()

    def _try_tick(self) -> None:
        tick, sup = self.gate.tick, self._sup_ack
        complete = (tick is not None and self._n_events >= tick.events and sup is not None
                    and sup[0] >= tick.t - 1e-9 and self._n_frames >= sup[2])
        tick = self.gate.take(complete)
        if tick is None:
            return
        events, self._held_events = self._held_events, []
        frames, self._held_frames = self._held_frames, []
        self._now = tick.t
        try:
            for e in events:  # the plant's events of this step first, then the frames
                self._on_event(e)
            for f in frames:
                self._on_frame(f)
        finally:
            self._now = None
        self._ack()

    def _ack(self) -> None:
        msg = Float64MultiArray(data=[self.gate.handled_t, float(self._n_frames),
                                      float(self._n_decisions)])
        msg.layout.dim = [MultiArrayDimension(label=COORDINATOR)]
        self.ack_pub.publish(msg)

    # -- the decision ------------------------------------------------------------------------
    def _decide(self, cap: CapturedY0) -> None:
        now = self.now()
        mask = self.roster.available(now)
        try:
            d = self.coord.decide(cap.y0, mask)
        except ConfigError as exc:
            self.diag.dropped_message(topics.FRAMES, f"decision impossible: {exc}")
            return
        self.decision_id += 1
        self._decided_event = self.event_id
        msg = CoordinationDecision(
            decision_id=self.decision_id, event_id=self.event_id, dc_ids=list(d.dc_ids),
            q=[float(v) for v in d.q], ta_chosen=d.S_hat_chosen, ta_all_off=d.S_hat_all_off,
            excluded_dc_ids=list(d.excluded), inference_time_s=d.inference_ms * 1e-3,
            model_id=d.model_id)
        if d.S_hat_all is not None:
            ok = np.isfinite(d.S_hat_all)
            msg.ta_candidates = [float(v) for v in d.S_hat_all[ok]]
            msg.candidates = [int(v) for v in all_combos(self.model.n_c)[ok].reshape(-1)]
        msg.header.frame_id = "coordinator"
        delay = self.compute_latency.draw(self.rng)
        if delay is None:
            self.get_logger().warning(f"decision {self.decision_id} lost (injected loss)")
            return
        if delay <= 0:
            self._send(msg)
        elif self._now is not None:  # lockstep: sent now, stamped when the compute is done
            self._send(msg, self._now + delay)
        else:  # injected compute latency, in sim time
            timer = None

            def fire():
                self._send(msg)
                self.destroy_timer(timer)
            timer = self.create_timer(delay, fire)
        self.capture.rearm()
        self.get_logger().info(  # after sending: logging is off the critical path
            f"decision {self.decision_id}: q={d.q.tolist()} S_hat={d.S_hat_chosen:.4g} "
            f"(all off {d.S_hat_all_off:.4g}), excluded={d.excluded}, {d.inference_ms:.2f} ms")

    def _command(self, dc: str, decision_id: int, q: float, stamp) -> None:
        cmd = SwitchCommand(decision_id=decision_id, dc_id=dc, q=float(q))
        cmd.header.stamp, cmd.header.frame_id = stamp, "coordinator"
        self.cmd_pubs[dc].publish(cmd)

    def _confirm(self, act) -> None:
        """A tracker action: report a DC that differs from its command, resend what is due
        (not under lockstep, whose barrier counts every command)."""
        if act.problem:
            self.get_logger().error(act.problem)
            self.diag.publish_all([self.diag.status(ERROR, act.problem, part=act.dc_id)])
        if act.resend and self.gate is None:
            c = self.tracker.commanded[act.dc_id]
            self._command(act.dc_id, c.decision_id, c.q, self.get_clock().now().to_msg())
            self.get_logger().warning(f"{act.dc_id}: resent q={c.q:g} (decision "
                                      f"{c.decision_id}, send {c.tries})")

    def _send(self, msg: CoordinationDecision, at: float | None = None) -> None:
        if at is None and self._now is not None:
            at = self._now
        stamp = self.get_clock().now().to_msg() if at is None else to_stamp(at)
        msg.header.stamp = stamp
        # the commands first: they are on the critical path; the decision is for the record
        for dc, q in zip(msg.dc_ids, msg.q, strict=True):
            self._command(dc, msg.decision_id, q, stamp)
            self.tracker.sent(dc, msg.decision_id, q, self.now())
        self._n_decisions += 1
        self.decision_pub.publish(msg)
        self.last_decision = msg


NODE_CLASS = CoordinatorNode


def main(args: list[str] | None = None) -> int:
    return run_node(CoordinatorNode, args if args is not None else sys.argv)


if __name__ == "__main__":
    sys.exit(main())
