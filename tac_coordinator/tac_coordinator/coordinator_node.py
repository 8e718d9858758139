"""`coordinator` node: on the protection signal (fault cleared) it forms y0 from the supervisor's
frames, runs the surrogate over every admissible combination (tac.coordinate) and switches each DC.
Out-of-service or silent DCs are forced off and left out of the search. Every command and decision
is signed with the coordinator's key (signing_key; tac.runtime.auth)."""

from __future__ import annotations

import sys
from functools import partial
from pathlib import Path

import numpy as np
from rclpy.clock import Clock, ClockType
from rclpy.node import Node

from tac.coordinate import Coordinator
from tac.errors import ConfigError
from tac.grid import load_case
from tac.learn import all_combos, load_model
from tac.runtime import CapturedY0, DcRoster, FeatureCapture, parse_feature_names
from tac.runtime.confirm import CommandTracker
from tac.runtime.lockstep import COORDINATOR, SUPERVISOR, Tick
from tac.runtime.roster import ERROR, OK, WARN, health
from tac.runtime.switch_delay import SwitchDelay
from tac_msgs.msg import CoordinationDecision, DcStatus, FaultEvent, PmuFrame, SwitchCommand
from tac_ros import qos, topics, validate
from tac_ros.convert import now_s, to_seconds, to_stamp
from tac_ros.diagnostics import Diagnostics
from tac_ros.lockstep import LockstepPeer
from tac_ros.node import declare_params, run_node
from tac_ros.params import CoordinatorParams, latency
from tac_ros.security import sign_command, sign_decision, signer_for
from tac_ros.workspace import repo_root

DC_HEALTH_PERIOD_S = 0.5  #: sim s between the per-DC /diagnostics statuses
KEEP_WARM_S = 0.1  #: wall s between keep-warm decisions (Coordinator.keep_warm)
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
        self.switch_delay = SwitchDelay.parse(p.expected_latency)
        tie, gens = parse_feature_names(self.model.y0_names)
        self.capture = FeatureCapture(tie, gens, case.reference_bus, p.steady_state_window_s,
                                      case.spec.f_nominal)
        self.roster = DcRoster(self.model.dc_ids, p.heartbeat_timeout_s)
        self.tracker = CommandTracker()  # every command confirmed by the DC's status
        self.compute_latency = latency(p.compute_latency, "compute_latency")
        self.rng = np.random.default_rng(0)
        self.diag = Diagnostics(self)
        self.signer = signer_for(self, self.diag, p.signing_key, p.insecure)
        self.decision_id = 0
        self.event_id = 0
        self.last_decision: CoordinationDecision | None = None
        self.decision_pub = self.create_publisher(CoordinationDecision, topics.DECISION, qos.LATCHED)
        self.cmd_pubs = {d: self.create_publisher(SwitchCommand, topics.q_cmd(d), qos.RELIABLE)
                         for d in self.model.dc_ids}
        self.create_subscription(PmuFrame, topics.FRAMES, self._on_frame, qos.RELIABLE)
        self.create_subscription(FaultEvent, topics.EVENTS, self._on_event, qos.RELIABLE)
        for d in self.model.dc_ids:  # each topic knows its DC
            self.create_subscription(DcStatus, topics.dc_status(d), partial(self._on_status, d),
                                     qos.RELIABLE)
        self._buses = set(case.network["buses"])
        self._events = validate.FaultEvents()  # event ids only move forward
        self._status_order = validate.InOrder()  # per DC, statuses never go back in time
        self._pending: list = []
        self._dc_levels: dict[str, int] = {}
        self._channels_key: int | None = None
        self._decided_event = 0
        self.create_timer(DC_HEALTH_PERIOD_S, self._publish_dc_health)  # sim time
        self.create_timer(KEEP_WARM_S, self.coord.keep_warm,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))  # wall time
        # lockstep: events and frames are held until the plant's tick and the supervisor's ack
        # for it are in, then handled at now = the tick time
        self._n_decisions = 0
        self._now: float | None = None
        self.lockstep: LockstepPeer | None = None
        if p.lockstep:
            self.lockstep = LockstepPeer(
                self, COORDINATOR, self.diag, handle=self._on_tick, need=self._tick_needs,
                report=lambda: {"decisions_sent": self._n_decisions}, upstream=SUPERVISOR)
        self.get_logger().info(
            f"coordinator up: model {self.model.model_id!r} ({path}), DCs {self.model.dc_ids}, "
            f"{len(tie)} tie-lines + {len(gens)} generator buses, search={p.search}, warm "
            f"({warm_ms:.2f} ms per decision), " + (
                f"delay-aware (trained on {self.model.switch_delays} s; switch delay "
                f"{self.switch_delay.describe()})" if self.model.delay_aware else
                f"delay-blind (trained for {self.model.switch_delays} s)"))

    def _on_params(self, p: CoordinatorParams, changed: set[str]) -> None:
        """Tunable while running: the injected compute latency, the expected command latency."""
        if "compute_latency" in changed:
            self.compute_latency = latency(p.compute_latency, "compute_latency")
        if "expected_latency" in changed:
            heard = self.switch_delay.latency
            self.switch_delay = SwitchDelay.parse(p.expected_latency)
            self.switch_delay.latency = heard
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
                # one call site per severity: rclpy refuses another severity from a call site
                # it has logged from ("Logger severity cannot be changed between calls")
                text = f"t={now:.3f}s {h.dc_id}: {h.message}"
                if h.level == OK:
                    self.get_logger().info(text)
                else:
                    self.get_logger().warning(text)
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
                                        f" s after clearing: {why}; it is taken when they come")
                self.diag.publish(ERROR, f"fault {event_id}: no decision: {why}",
                                  {"event_id": event_id})
        timer = self.create_timer(DECISION_DEADLINE_S, check)

    # -- inputs ------------------------------------------------------------------------------
    def now(self) -> float:
        """Sim time: the tick being handled under lockstep, else the node's clock."""
        return self._now if self._now is not None else now_s(self)

    def _on_status(self, dc: str, msg: DcStatus) -> None:
        topic, now = topics.dc_status(dc), now_s(self)
        sent = to_seconds(msg.header.stamp)
        why = (validate.dc_status(msg, dc, self.model.dc_ids, now)
               or self._status_order.check(dc, sent))
        if why is not None:
            return self.diag.dropped_message(topic, why)
        if not self.diag.stamp_ok(topic, sent, now):
            return None
        self._status_order.take(dc, sent, now)
        # heard when it was sent (its stamp), not when this node got to it: a backlog of a dead
        # agent's statuses must not look fresh
        heard_at = sent if 0 < sent <= now + 1e-6 else now
        self.roster.heard(dc, heard_at, bool(msg.in_service), msg.applied_q, msg.decision_id)
        # decision ids only move forward, also across a restart of this node: resume after the
        # highest one a DC reports applying (agents refuse an older or reused id as a replay)
        self.decision_id = max(self.decision_id, int(msg.decision_id))
        if msg.decision_id > 0:  # the latency of a command it applied
            self.switch_delay.heard(dc, msg.command_latency_s)
        act = self.tracker.status(msg.dc_id, msg.applied_q, msg.decision_id, self.now())
        if act is not None:
            self._confirm(act)

    def _on_event(self, msg: FaultEvent) -> None:
        if self.lockstep is not None and self._now is None:
            return self.lockstep.received("events", msg)
        why = (validate.fault_event(msg, self.now(), self._buses)
               or self._events.check(msg.kind, msg.event_id))
        if why is not None:
            return self.diag.dropped_message(topics.EVENTS, why)
        if not self.diag.stamp_ok(topics.EVENTS, to_seconds(msg.header.stamp), self.now()):
            return None
        if msg.kind == FaultEvent.KIND_CLEARED and self.capture.t_fault is None:
            # joined mid-event: no pre-fault window
            return self.diag.dropped_message(topics.EVENTS, "clearing without a fault applied")
        self._events.take(msg.kind, msg.event_id)
        if msg.kind == FaultEvent.KIND_APPLIED:
            self.event_id = msg.event_id
            self.capture.fault_applied(msg.fault_time_s)
            self.get_logger().info(f"fault {msg.event_id} applied at bus {msg.bus}, "
                                   f"t={msg.fault_time_s:.3f}s; steady-state p_tl frozen")
        else:  # CLEARED (validate: no other kind)
            self._arm_deadline(msg.event_id)
            got = self.capture.fault_cleared(msg.clear_time_s)
            if got is not None:  # the span's frames came first (a loaded machine): decide now
                self._decide(got)

    def _on_frame(self, msg: PmuFrame) -> None:
        if self.lockstep is not None and self._now is None:
            return self.lockstep.received("frames", msg)
        why = validate.pmu_frame(msg, self.now())
        if why is not None:
            return self.diag.dropped_message(topics.FRAMES, why)
        self._check_channels(list(msg.channel_names))
        if not self.diag.stamp_ok(topics.FRAMES, to_seconds(msg.header.stamp), self.now()):
            return None  # (under lockstep too: now is then the tick's time)
        got = self.capture.add_frame(to_seconds(msg.header.stamp),
                                     dict(zip(msg.channel_names, msg.values, strict=True)))
        if got is not None:
            self._decide(got)

    # -- lockstep (tac_ros.lockstep.LockstepPeer) -------------------------------------------
    def _tick_needs(self, tick: Tick) -> dict[str, int] | None:
        """A tick is complete with its events and the frames the supervisor sent up to it."""
        sup = self.lockstep.upstream_at(tick)
        return None if sup is None else {"events": tick.events, "frames": sup.frames_sent}

    def _on_tick(self, tick: Tick, held: dict[str, list]) -> None:
        self._now = tick.t
        try:
            for e in held["events"]:  # the plant's events of this step first, then the frames
                self._on_event(e)
            for f in held["frames"]:
                self._on_frame(f)
        finally:
            self._now = None

    # -- the decision ------------------------------------------------------------------------
    def _decide(self, cap: CapturedY0) -> None:
        now = self.now()
        mask = self.roster.available(now)
        live = [dc for dc, m in zip(self.model.dc_ids, mask, strict=True) if m]
        tau = self.switch_delay.expected(now - cap.t_clear, live)
        try:
            d = self.coord.decide(cap.y0, mask, delay=tau)
        except ConfigError as exc:
            self.diag.dropped_message(topics.FRAMES, f"decision impossible: {exc}")
            return
        self.decision_id += 1
        self._decided_event = self.event_id
        msg = CoordinationDecision(
            decision_id=self.decision_id, event_id=self.event_id, dc_ids=list(d.dc_ids),
            q=[float(v) for v in d.q], ta_chosen=d.S_hat_chosen, ta_all_off=d.S_hat_all_off,
            excluded_dc_ids=list(d.excluded), inference_time_s=d.inference_ms * 1e-3,
            model_id=d.model_id, switch_delay_s=float(d.extra.get("delay_s", float("nan"))))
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
        late = now - cap.t_clear
        if late > DECISION_DEADLINE_S:  # decided late, never skipped: said so
            text = (f"decision {self.decision_id} (fault {self.event_id}) taken late: "
                    f"{late:.3f} s after clearing (deadline {DECISION_DEADLINE_S:g} s)")
            self.get_logger().warning(text)
            self.diag.publish(WARN, text, {"event_id": self.event_id, "late_s": f"{late:.3f}"})
        self.get_logger().info(  # after sending: logging is off the critical path
            f"decision {self.decision_id}: q={d.q.tolist()} S_hat={d.S_hat_chosen:.4g} "
            f"(all off {d.S_hat_all_off:.4g}), excluded={d.excluded}, {d.inference_ms:.2f} ms "
            f"({d.cpu_ms:.2f} ms CPU)"
            + (f", for switching {d.extra['delay_s']:.3f} s after clearing (expected "
               f"{tau:.3f} s" + ("" if self.switch_delay.measured_any(live) else
                                 ": no agent has confirmed a command latency yet") + ")"
               if "delay_s" in d.extra else ""))

    def _command(self, dc: str, decision_id: int, q: float, stamp) -> None:
        cmd = SwitchCommand(decision_id=decision_id, dc_id=dc, q=float(q))
        cmd.header.stamp, cmd.header.frame_id = stamp, "coordinator"
        sign_command(self.signer, cmd)
        self.cmd_pubs[dc].publish(cmd)

    def _confirm(self, act) -> None:
        """A tracker action: report a DC that differs from its command, resend what is due
        (not under lockstep, whose barrier counts every command)."""
        if act.problem:
            self.get_logger().error(act.problem)
            self.diag.publish_all([self.diag.status(ERROR, act.problem, part=act.dc_id)])
        if act.resend and self.lockstep is None:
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
        sign_decision(self.signer, msg)
        self.decision_pub.publish(msg)
        self.last_decision = msg


NODE_CLASS = CoordinatorNode


def main(args: list[str] | None = None) -> int:
    return run_node(CoordinatorNode, args if args is not None else sys.argv)


if __name__ == "__main__":
    sys.exit(main())
