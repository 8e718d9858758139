"""The coordinator, ROS-free: frames -> capture -> decide -> signed commands -> confirmations.

:class:`CoordinatorApp` takes the coordinator's inputs as they come (a frame, a fault event, a
DC's status: any object with the message's fields, e.g. the ROS message itself) with the time
``now`` they are handled at, and returns effects (tac.runtime.effects): the commands and the
decision to publish, lines to log, /diagnostics statuses, one-shot timers. The node
(tac_coordinator) only translates messages and runs the effects; a test drives the same object
without rclpy.

Two drivers, one object: in real time the node calls each handler as a message arrives, at its
clock; under lockstep (``lockstep=True``) the node holds the events and frames until the plant's
tick and calls the same handlers with ``now`` = the tick's time. What lockstep changes is policy
and lives here: a decision with an injected compute latency is sent at once, stamped when the
compute is done (the barrier counts every command), and an unconfirmed command is not resent.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from tac.combos import all_combos
from tac.coordinate.decide import Coordinator
from tac.errors import ConfigError
from tac.latency import Latency
from tac.runtime import message_checks as checks
from tac.runtime import topics
from tac.runtime.auth import KEY_PLANT, KEY_SUPERVISOR, MessageVerifier, Signer, refusals
from tac.runtime.capture import CapturedY0, FeatureCapture
from tac.runtime.clock import clock_mismatch, stamp_s, to_ns
from tac.runtime.confirm import CommandTracker
from tac.runtime.effects import (
    After,
    ClockMismatch,
    Dropped,
    Level,
    Log,
    Publish,
    Report,
    Reports,
)
from tac.runtime.roster import DcRoster, health
from tac.runtime.switch_delay import SwitchDelay

DECISION_DEADLINE_S = 1.0  #: sim s after clearing: no decision by then is an ERROR

FRAMES, EVENTS, DECISION = topics.FRAMES, topics.EVENTS, topics.DECISION


@dataclass(frozen=True)
class SignedCommand:
    """A SwitchCommand: switch ``dc_id`` to ``q`` (decision ``decision_id``), stamped
    ``stamp_ns`` (node clock), signed (empty ``key_id`` and ``signature`` when insecure)."""

    dc_id: str
    decision_id: int
    q: float
    stamp_ns: int
    key_id: str = ""
    signature: bytes = b""


@dataclass
class Decision:
    """A CoordinationDecision, for the record (the commands carry the switching)."""

    decision_id: int
    event_id: int
    dc_ids: list[str]
    q: list[float]
    ta_chosen: float
    ta_all_off: float
    excluded_dc_ids: list[str]
    inference_time_s: float
    model_id: str
    switch_delay_s: float
    ta_candidates: list[float] = field(default_factory=list)
    candidates: list[int] = field(default_factory=list)
    #: y0's channels formed with repaired values, none measured, or filled (tac.runtime.capture)
    partial_channels: list[str] = field(default_factory=list)
    stamp_ns: int = 0
    key_id: str = ""
    signature: bytes = b""


class CoordinatorApp:
    """One coordinator: its model's DCs, capture, roster, confirmations and decision ids."""

    def __init__(self, coord: Coordinator, capture: FeatureCapture, roster: DcRoster,
                 buses: set[int], *, signer: Signer | None, compute_latency: Latency,
                 switch_delay: SwitchDelay, lockstep: bool = False,
                 case_id: str = "", rng: np.random.Generator | None = None) -> None:
        self.coord, self.capture, self.roster = coord, capture, roster
        self.model = coord.model
        self.dc_ids = list(self.model.dc_ids)
        self.signer = signer
        self.compute_latency = compute_latency
        self.switch_delay = switch_delay
        self.lockstep = lockstep
        self.case_id = case_id
        self.rng = rng if rng is not None else np.random.default_rng(0)
        self.tracker = CommandTracker()  # every command confirmed by the DC's status
        self.buses = buses
        self.events = checks.FaultEvents()  # event ids only move forward
        self.status_order = checks.InOrder()  # per DC, statuses never go back in time
        #: the senders' keys (tac.runtime.auth): each agent's statuses, the plant's events, the
        #: supervisor's frames; None: insecure, taken unchecked
        self.status_auth: MessageVerifier | None = None
        self.event_auth: MessageVerifier | None = None
        self.frame_auth: MessageVerifier | None = None
        self.decision_id = 0
        self.event_id = 0
        self.decided_event = 0
        self.decisions_sent = 0
        self.last_decision: Decision | None = None
        self._dc_levels: dict[str, Level] = {}
        self._channels_key: int | None = None

    # -- tunables ----------------------------------------------------------------------------
    def set_expected_latency(self, text: str) -> None:
        """A new expected command latency; the latencies heard so far are kept."""
        heard = self.switch_delay.latency
        self.switch_delay = SwitchDelay.parse(text)
        self.switch_delay.latency = heard

    # -- inputs ------------------------------------------------------------------------------
    def on_status(self, dc: str, msg, now: float) -> list:
        """A DcStatus on ``dc``'s topic, signed by its agent: the roster, the decision ids, the
        confirmations."""
        topic, sent = topics.dc_status(dc), stamp_s(msg.header.stamp)
        why = checks.dc_status(msg, dc, self.dc_ids, now)
        if why is not None:
            return [Dropped(topic, why)]
        refused = refusals(self.status_auth, dc, msg, now, topic)
        if refused is not None:
            return refused
        why = self.status_order.check(dc, sent)
        if why is not None:
            return [Dropped(topic, why)]
        why = clock_mismatch(sent, now)
        if why is not None:
            return [ClockMismatch(topic, why)]
        self.status_order.take(dc, sent, now)
        # heard when it was sent (its stamp), not when this node got to it: a backlog of a dead
        # agent's statuses must not look fresh
        heard_at = sent if 0 < sent <= now + 1e-6 else now
        self.roster.heard(dc, heard_at, bool(msg.in_service), msg.applied_q, msg.decision_id)
        # decision ids only move forward, also across a restart of this node: resume after the
        # highest one a DC reports applying (agents refuse an older or reused id as a replay)
        self.decision_id = max(self.decision_id, int(msg.decision_id))
        if msg.decision_id > 0:  # the latency of a command it applied
            self.switch_delay.heard(dc, msg.command_latency_s)
        act = self.tracker.status(msg.dc_id, msg.applied_q, msg.decision_id, now)
        return [] if act is None else self._confirm(act, now)

    def on_event(self, msg, now: float) -> list:
        """A FaultEvent, signed by the plant: APPLIED freezes y01's window; CLEARED opens y02's
        span and the deadline (a decision is taken as soon as the span's frames are in)."""
        why = checks.fault_event(msg, now, self.buses)
        if why is not None:
            return [Dropped(EVENTS, why)]
        refused = refusals(self.event_auth, KEY_PLANT, msg, now, EVENTS)
        if refused is not None:  # not the plant's: no decision is triggered
            return refused
        why = self.events.check(msg.kind, msg.event_id)
        if why is not None:
            return [Dropped(EVENTS, why)]
        why = clock_mismatch(stamp_s(msg.header.stamp), now)
        if why is not None:
            return [ClockMismatch(EVENTS, why)]
        if msg.kind == checks.KIND_CLEARED and self.capture.t_fault is None:
            return [Dropped(EVENTS, "clearing without a fault applied")]  # joined mid-event
        self.events.take(msg.kind, msg.event_id)
        if msg.kind == checks.KIND_APPLIED:
            self.event_id = msg.event_id
            self.capture.fault_applied(msg.fault_time_s)
            return [Log(Level.OK, f"fault {msg.event_id} applied at bus {msg.bus}, "
                                  f"t={msg.fault_time_s:.3f}s; steady-state p_tl frozen")]
        out: list = [self._deadline(msg.event_id)]
        got = self.capture.fault_cleared(msg.clear_time_s)
        if got is not None:  # the span's frames came first (a loaded machine): decide now
            out += self._decide(got, now)
        return out

    def on_frame(self, msg, now: float) -> list:
        """A PmuFrame signed by the supervisor: into the capture; y0 complete -> the
        decision."""
        why = checks.pmu_frame(msg, now)
        if why is not None:
            return [Dropped(FRAMES, why)]
        refused = refusals(self.frame_auth, KEY_SUPERVISOR, msg, now, FRAMES)
        if refused is not None:
            return refused
        out = self._check_channels(list(msg.channel_names))
        t = stamp_s(msg.header.stamp)
        why = clock_mismatch(t, now)
        if why is not None:
            return [*out, ClockMismatch(FRAMES, why)]
        names = list(msg.channel_names)
        got = self.capture.add_frame(t, dict(zip(names, msg.values, strict=True)),
                                     dict(zip(names, msg.quality, strict=True)))
        return out if got is None else out + self._decide(got, now)

    def health(self, now: float) -> list:
        """Confirmations due (resend or ERROR), then one status per DC (OK / WARN silent /
        ERROR out of service); a change of level is logged too."""
        out: list = []
        for act in self.tracker.due(now):
            out += self._confirm(act, now)
        statuses = []
        for h in health(self.roster, now):
            level = Level(h.level)
            statuses.append(Report(level, h.message, part=h.dc_id))
            before = self._dc_levels.get(h.dc_id)
            if before is not None and before != level:
                out.append(Log(Level.OK if level == Level.OK else Level.WARN,
                               f"t={now:.3f}s {h.dc_id}: {h.message}"))
            self._dc_levels[h.dc_id] = level
        return [*out, Reports(tuple(statuses))]

    # -- the decision ------------------------------------------------------------------------
    def _check_channels(self, names: list[str]) -> list:
        """The frames' channels against the model's features: checked on the first frame and
        on every change; missing ones are named (ERROR), since no decision could be made."""
        key = hash(tuple(names))
        if key == self._channels_key:
            return []
        self._channels_key = key
        try:
            self.capture.check_channels(names)
        except ConfigError as exc:
            return [Log(Level.ERROR, f"{FRAMES}: {exc}: no decision is possible (is the "
                                     "supervisor on this graph's case?)"),
                    Report(Level.ERROR, f"{FRAMES}: {exc}", {"case": self.case_id})]
        return []

    def _deadline(self, event_id: int) -> After:
        """ERROR with the reason when a cleared fault has no decision within the deadline."""
        def check(now: float) -> list:
            if self.decided_event == event_id:
                return []
            why = self.capture.why_no_y0()
            return [Log(Level.ERROR, f"fault {event_id}: no decision {DECISION_DEADLINE_S:g} s "
                                     f"after clearing: {why}; it is taken when they come"),
                    Report(Level.ERROR, f"fault {event_id}: no decision: {why}",
                           {"event_id": event_id})]
        return After(DECISION_DEADLINE_S, check)

    def _decide(self, cap: CapturedY0, now: float) -> list:
        mask = self.roster.available(now)
        live = [dc for dc, m in zip(self.dc_ids, mask, strict=True) if m]
        tau = self.switch_delay.expected(now - cap.t_clear, live)
        try:
            d = self.coord.decide(cap.y0, mask, delay=tau)
        except ConfigError as exc:
            return [Dropped(FRAMES, f"decision impossible: {exc}")]
        self.decision_id += 1
        self.decided_event = self.event_id
        rec = Decision(
            decision_id=self.decision_id, event_id=self.event_id, dc_ids=list(d.dc_ids),
            q=[float(v) for v in d.q], ta_chosen=d.S_hat_chosen, ta_all_off=d.S_hat_all_off,
            excluded_dc_ids=list(d.excluded), inference_time_s=d.inference_ms * 1e-3,
            model_id=d.model_id, switch_delay_s=float(d.extra.get("delay_s", float("nan"))),
            partial_channels=list(cap.partial_channels))
        if d.S_hat_all is not None:
            ok = np.isfinite(d.S_hat_all)
            rec.ta_candidates = [float(v) for v in d.S_hat_all[ok]]
            rec.candidates = [int(v) for v in all_combos(self.model.n_c)[ok].reshape(-1)]
        delay = self.compute_latency.draw(self.rng)
        if delay is None:
            return [Log(Level.WARN, f"decision {self.decision_id} lost (injected loss)")]
        self.capture.rearm()
        if delay <= 0:
            out = self._send(rec, now, now)
        elif self.lockstep:  # sent now, stamped when the compute is done
            out = self._send(rec, now + delay, now)
        else:  # the injected compute latency, on the node's clock (sim time)
            out = [After(delay, lambda t: self._send(rec, t, t))]
        out += self._thin_data(cap)
        late = now - cap.t_clear
        if late > DECISION_DEADLINE_S:  # decided late, never skipped: said so
            text = (f"decision {self.decision_id} (fault {self.event_id}) taken late: "
                    f"{late:.3f} s after clearing (deadline {DECISION_DEADLINE_S:g} s)")
            out += [Log(Level.WARN, text),
                    Report(Level.WARN, text, {"event_id": self.event_id, "late_s": f"{late:.3f}"})]
        return out + [Log(Level.OK, self._describe(d, tau, live))]  # logging after sending

    def _thin_data(self, cap: CapturedY0) -> list:
        """A decision on y0 not wholly measured says so: WARN in the log and on /diagnostics,
        naming the channels (its record carries them: partial_channels)."""
        if not cap.partial_channels:
            return []
        parts = [f"{len(cap.partial_channels)} of {len(cap.y0)} y0 channels not wholly "
                 f"measured ({_names(cap.partial_channels)})"]
        if cap.unmeasured_channels:
            parts.append(f"no measured value, repaired only: {_names(cap.unmeasured_channels)}")
        if cap.filled_channels:
            parts.append(f"no value at all, the training mean taken: "
                         f"{_names(cap.filled_channels)}")
        text = f"decision {self.decision_id} (fault {self.event_id}) on partial y0: " + \
            "; ".join(parts)
        values = {"event_id": self.event_id, "partial": len(cap.partial_channels),
                  "unmeasured": ",".join(cap.unmeasured_channels),
                  "filled": ",".join(cap.filled_channels)}
        return [Log(Level.WARN, text), Report(Level.WARN, text, values)]

    def _describe(self, d, tau: float, live: list[str]) -> str:
        text = (f"decision {self.decision_id}: q={d.q.tolist()} S_hat={d.S_hat_chosen:.4g} "
                f"(all off {d.S_hat_all_off:.4g}), excluded={d.excluded}, "
                f"{d.inference_ms:.2f} ms ({d.cpu_ms:.2f} ms CPU)")
        if "delay_s" in d.extra:
            text += (f", for switching {d.extra['delay_s']:.3f} s after clearing (expected "
                     f"{tau:.3f} s" + ("" if self.switch_delay.measured_any(live) else
                                       ": no agent has confirmed a command latency yet") + ")")
        return text

    def command(self, dc: str, decision_id: int, q: float, stamp_ns: int) -> Publish:
        cmd = SignedCommand(dc, decision_id, float(q), stamp_ns)
        if self.signer is not None:
            cmd = SignedCommand(dc, decision_id, float(q), stamp_ns, self.signer.key_id,
                                self.signer.sign_command(decision_id, dc, float(q), stamp_ns))
        return Publish(topics.q_cmd(dc), cmd)

    def _send(self, rec: Decision, at: float, now: float) -> list:
        """The commands first (the critical path), then the signed decision (the record)."""
        rec.stamp_ns = to_ns(at)
        out = []
        for dc, q in zip(rec.dc_ids, rec.q, strict=True):
            out.append(self.command(dc, rec.decision_id, q, rec.stamp_ns))
            self.tracker.sent(dc, rec.decision_id, q, now)
        self.decisions_sent += 1
        if self.signer is not None:
            rec.key_id = self.signer.key_id
            rec.signature = self.signer.sign_decision(rec.decision_id, rec.event_id, rec.dc_ids,
                                                      rec.q, rec.stamp_ns)
        self.last_decision = rec
        return [*out, Publish(DECISION, rec)]

    def _confirm(self, act, now: float) -> list:
        """A tracker action: report a DC that differs from its command, resend what is due
        (not under lockstep, whose barrier counts every command)."""
        out: list = []
        if act.problem:
            out += [Log(Level.ERROR, act.problem),
                    Reports((Report(Level.ERROR, act.problem, part=act.dc_id),))]
        if act.resend and not self.lockstep:
            c = self.tracker.commanded[act.dc_id]
            out += [self.command(act.dc_id, c.decision_id, c.q, to_ns(now)),
                    Log(Level.WARN, f"{act.dc_id}: resent q={c.q:g} (decision "
                                    f"{c.decision_id}, send {c.tries})")]
        return out


Handler = Callable[..., list]


def _names(channels, most: int = 8) -> str:
    shown = ", ".join(channels[:most])
    return shown + (f" and {len(channels) - most} more" if len(channels) > most else "")
