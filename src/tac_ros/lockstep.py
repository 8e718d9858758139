"""Lockstep on the wire: the protocol of :mod:`tac.runtime.lockstep` over ``tac_msgs/LockstepTick``
and ``tac_msgs/LockstepAck`` (QoS :data:`tac_ros.qos.LOCKSTEP`), the one place the nodes meet it.

* :class:`LockstepPeer`, a downstream node's side (supervisor, coordinator, agents): follows the
  plant's ticks, holds the node's counted inputs until their tick is complete, has the node
  handle them at the tick's time, and acks with the node's counts.
* :class:`LockstepPlant`, the plant's side: publishes the ticks, collects the acks into a
  :class:`~tac.runtime.lockstep.PlantBarrier`, republishes the tick while a peer is missing (a
  lost tick or ack is recovered so), and drops a peer still missing after the timeout, with an
  ERROR naming what it lacked.
* ``tick_to_msg`` / ``tick_from_msg`` / ``ack_to_msg`` / ``ack_from_msg``: the conversions.

Every tick and ack received is validated; a malformed or foreign one (another plant run, a tick
not sent, a role that is not a peer) is dropped and counted on /diagnostics, never raised.
"""

from __future__ import annotations

import contextlib
import secrets
import time
from collections.abc import Callable

from diagnostic_msgs.msg import DiagnosticStatus

from tac.runtime import topics
from tac.runtime.lockstep import (
    COORDINATOR,
    RETRANSMIT_S,
    SUPERVISOR,
    Ack,
    PlantBarrier,
    Tick,
    TickGate,
    agent_role,
    role_dc,
)
from tac_msgs.msg import LockstepAck, LockstepTick
from tac_ros import qos
from tac_ros.convert import to_stamp

_CODE = {SUPERVISOR: LockstepAck.ROLE_SUPERVISOR, COORDINATOR: LockstepAck.ROLE_COORDINATOR}
_ROLE = {v: k for k, v in _CODE.items()}
#: the inputs a peer counts (each an ack field ``<kind>_received``)
KINDS = ("samples", "events", "frames", "commands")


def tick_to_msg(tick: Tick) -> LockstepTick:
    m = LockstepTick(run_id=tick.run_id, seq=tick.seq, t_s=tick.t, samples_total=tick.samples,
                     events_total=tick.events)
    m.header.stamp, m.header.frame_id = to_stamp(tick.t), "grid"
    return m


def tick_from_msg(m: LockstepTick) -> Tick:
    return Tick(float(m.t_s), int(m.samples_total), int(m.events_total), int(m.seq),
                int(m.run_id))


def ack_to_msg(a: Ack) -> LockstepAck:
    dc = role_dc(a.role)
    m = LockstepAck(role=LockstepAck.ROLE_AGENT if dc else _CODE[a.role], dc_id=dc,
                    run_id=a.run_id, tick_seq=a.tick_seq, t_s=a.t,
                    samples_received=a.samples_received, frames_sent=a.frames_sent,
                    events_received=a.events_received, frames_received=a.frames_received,
                    decisions_sent=a.decisions_sent, commands_received=a.commands_received,
                    applied_decision_id=a.applied_decision_id, next_due_s=a.next_due)
    m.header.stamp, m.header.frame_id = to_stamp(a.t), a.role
    return m


def ack_from_msg(m: LockstepAck) -> Ack | str:
    """The ack, or why the message is not one (an unknown role code, an agent without its DC)."""
    if m.role == LockstepAck.ROLE_AGENT:
        if not m.dc_id:
            return "agent ack without dc_id"
        role = agent_role(m.dc_id)
    elif m.role in _ROLE:
        if m.dc_id:
            return f"{_ROLE[m.role]} ack with dc_id {m.dc_id!r}"
        role = _ROLE[m.role]
    else:
        return f"unknown role code {m.role}"
    return Ack(role, float(m.t_s), int(m.tick_seq), int(m.run_id),
               samples_received=int(m.samples_received), frames_sent=int(m.frames_sent),
               events_received=int(m.events_received), frames_received=int(m.frames_received),
               decisions_sent=int(m.decisions_sent), commands_received=int(m.commands_received),
               applied_decision_id=int(m.applied_decision_id), next_due=float(m.next_due_s))


class LockstepPeer:
    """A downstream node's side of the barrier, as ``role`` (SUPERVISOR, COORDINATOR or
    ``agent_role(dc)``).

    The node reports each counted input with :meth:`received` (``kind`` in :data:`KINDS`; the
    ``item`` is held until its tick, None counts only, e.g. a malformed message it dropped). Once
    the pending tick is complete (``need(tick)``: how many of each kind must have been received;
    None while something upstream is missing), the peer calls ``handle(tick, held)`` with the
    held items per kind in arrival order, then acks. ``report()`` gives the ack fields the node
    keeps itself (``frames_sent``, ``decisions_sent``, ``applied_decision_id``, ``next_due``).
    With ``upstream`` (the coordinator: SUPERVISOR) the peer also follows that peer's acks
    (:attr:`upstream_ack`). ``graph_ns``: the topics' namespace when the node's own is not the
    graph's (an agent in ``<ns>/ibr/<dc>``)."""

    def __init__(self, node, role: str, diag, *,
                 handle: Callable[[Tick, dict[str, list]], None] | None = None,
                 need: Callable[[Tick], dict[str, int] | None] | None = None,
                 report: Callable[[], dict] | None = None,
                 upstream: str | None = None, graph_ns: str | None = None) -> None:
        self.node, self.role, self.diag = node, role, diag
        self.gate = TickGate()
        self.counts = dict.fromkeys(KINDS, 0)
        self.held: dict[str, list] = {k: [] for k in KINDS}
        self.handling: Tick | None = None  # the tick being handled (inside ``handle``)
        self.upstream, self.upstream_ack = upstream, None
        self.rejected = 0
        self._handle = handle or (lambda tick, held: None)
        self._need = need or (lambda tick: {})
        self._report = report or dict

        def name(n: str) -> str:
            return n if graph_ns is None else topics.join(graph_ns, n)

        self.tick_topic, self.ack_topic = name(topics.LOCKSTEP_TICK), name(topics.LOCKSTEP_ACK)
        self.pub = node.create_publisher(LockstepAck, self.ack_topic, qos.LOCKSTEP)
        node.create_subscription(LockstepTick, self.tick_topic, self._on_tick, qos.LOCKSTEP)
        if upstream is not None:
            node.create_subscription(LockstepAck, self.ack_topic, self._on_peer_ack,
                                     qos.LOCKSTEP)

    @property
    def handled_t(self) -> float | None:
        """Sim time of the last tick handled (None before the first)."""
        return self.gate.handled_t

    def received(self, kind: str, item=None) -> None:
        """One more input of ``kind`` received (held until its tick unless ``item`` is None)."""
        self.counts[kind] += 1
        if item is not None:
            self.held[kind].append(item)
        self.poke()

    def received_many(self, kind: str, items: list, count: int) -> None:
        """``count`` more inputs of ``kind`` received at once (a PmuBatch), ``items`` of them
        held (the others were dropped)."""
        self.counts[kind] += count
        self.held[kind].extend(items)
        self.poke()

    def poke(self) -> None:
        """Handle the pending tick if its inputs are complete now."""
        tick = self.gate.tick
        if tick is None or self.handling is not None:
            return
        need = self._need(tick)
        if need is not None and self.gate.handled is None and tick.seq > 0:
            self._join(tick, need)
        complete = need is not None and all(self.counts[k] >= n for k, n in need.items())
        tick = self.gate.take(complete)
        if tick is None:
            return
        held, self.held = self.held, {k: [] for k in KINDS}
        self.handling = tick
        try:
            self._handle(tick, held)
        finally:
            self.handling = None
        self.ack()

    def _join(self, tick: Tick, need: dict[str, int]) -> None:
        """First tick seen is not tick 0 (started late, restarted): what was sent before is
        not ours to wait for; take this tick's counts as received."""
        for k, n in need.items():
            self.counts[k] = max(self.counts[k], n)
        text = (f"lockstep: joined the run at tick {tick.seq} (t={tick.t:.3f}s), counts taken "
                "from it; the run is not guaranteed deterministic")
        self.node.get_logger().warning(text)
        self.diag.publish(DiagnosticStatus.WARN, text, {"tick": tick.seq, **need})

    def ack(self) -> None:
        """Ack the last tick handled with this node's counts (nothing before the first)."""
        h = self.gate.handled
        if h is None:
            return
        c = self.counts
        self.pub.publish(ack_to_msg(Ack(
            self.role, h.t, h.seq, h.run_id, samples_received=c["samples"],
            events_received=c["events"], frames_received=c["frames"],
            commands_received=c["commands"], **self._report())))

    def _reject(self, topic: str, why: str) -> None:
        self.rejected += 1
        self.diag.dropped_message(topic, why)

    def _on_tick(self, msg: LockstepTick) -> None:
        tick = tick_from_msg(msg)
        why = self.gate.check(tick)
        if why is not None:
            return self._reject(self.tick_topic, why)
        if self.gate.offer(tick):
            return self.ack()  # a repeat: the plant missed our ack (or another peer's)
        self.poke()

    def _on_peer_ack(self, msg: LockstepAck) -> None:
        a = ack_from_msg(msg)
        if isinstance(a, str) or a.role != self.upstream:
            return None  # the other peers' acks (the plant reports malformed ones)
        why = a.problem()
        if why is None and self.gate.run_id is not None and a.run_id != self.gate.run_id:
            why = f"ack for run {a.run_id:x}, but this node follows run {self.gate.run_id:x}"
        if why is not None:
            return self._reject(self.ack_topic, f"{a.role}: {why}")
        held = self.upstream_ack
        if held is None or held.run_id != a.run_id or a.tick_seq >= held.tick_seq:
            self.upstream_ack = a
        self.poke()

    def upstream_at(self, tick: Tick) -> Ack | None:
        """The upstream peer's ack of ``tick`` (or a later one), if in."""
        a = self.upstream_ack
        return a if a is not None and a.run_id == tick.run_id and a.tick_seq >= tick.seq else None


class LockstepPlant:
    """The plant's side of the barrier.

    :meth:`start` sends tick 0, :meth:`tick` the tick after each step; :meth:`is_open`: may the
    plant step on? ``on_progress`` is called (under ``lock``, the plant's) whenever an ack or a
    dropped peer may have opened the barrier. A wall-clock watchdog (this node is not on sim
    time) republishes the tick every ``retransmit_s`` while a peer is missing, and after
    ``timeout_s`` without progress drops the missing peers from the barrier, with an ERROR (log
    and /diagnostics) naming what each lacked."""

    def __init__(self, node, dc_ids, diag, timeout_s: float, on_progress: Callable[[], None],
                 lock=None, retransmit_s: float = RETRANSMIT_S) -> None:
        self.node, self.diag = node, diag
        self.barrier = PlantBarrier(list(dc_ids), run_id=secrets.randbits(63) + 1)
        self.timeout_s, self.retransmit_s = timeout_s, retransmit_s
        self._on_progress = on_progress
        self._lock = lock if lock is not None else contextlib.nullcontext()
        self.pub = node.create_publisher(LockstepTick, topics.LOCKSTEP_TICK, qos.LOCKSTEP)
        node.create_subscription(LockstepAck, topics.LOCKSTEP_ACK, self._on_ack, qos.LOCKSTEP)
        self.running = False
        self.retransmits = self.rejected = 0
        self.missing: dict[str, str] = {}  # dropped role -> what it lacked
        self._sent = self._progress = time.perf_counter()
        self._timer = node.create_timer(min(0.1, retransmit_s / 2), self._watchdog)

    @property
    def dropped(self) -> set[str]:
        return self.barrier.dropped

    def peers_subscribed(self) -> bool:
        """Is every peer (at least as many readers as roles) subscribed to the ticks?"""
        return self.pub.get_subscription_count() >= len(self.barrier.roles)

    def start(self, t: float, samples: int = 0, events: int = 0) -> None:
        self.running = True
        self.tick(t, samples, events)

    def tick(self, t: float, samples: int, events: int) -> None:
        """Send the tick after a step: the barrier is closed until every peer acks it."""
        self.pub.publish(tick_to_msg(self.barrier.next_tick(t, samples, events)))
        self._sent = self._progress = time.perf_counter()

    def stop(self) -> None:
        self.running = False
        self._timer.cancel()

    def is_open(self) -> bool:
        return not self.barrier.waiting()

    def status_heard(self, dc_id: str, decision_id: int) -> None:
        self.barrier.status_heard(dc_id, decision_id)

    def summary(self) -> dict:
        """For the run's result: peers dropped (and what they lacked; those back since),
        ticks republished, acks refused."""
        return {"dropped": sorted(self.barrier.dropped), "missing": dict(self.missing),
                "rejoined": sorted(self.barrier.rejoined),
                "retransmits": self.retransmits, "rejected": self.rejected,
                "ticks": 0 if self.barrier.tick is None else self.barrier.tick.seq + 1}

    def _on_ack(self, msg: LockstepAck) -> None:
        with self._lock:
            a = ack_from_msg(msg)
            before = set(self.barrier.rejoined)
            why = a if isinstance(a, str) else self.barrier.ack(a)
            if why is not None:
                self.rejected += 1
                return self.diag.dropped_message(topics.LOCKSTEP_ACK, why)
            for role in sorted(self.barrier.rejoined - before):
                text = (f"lockstep: {role} is back at t={self.barrier.tick.t:.3f}s (tick "
                        f"{self.barrier.tick.seq}) and waited for again")
                self.node.get_logger().warning(text)
                self.diag.publish(DiagnosticStatus.WARN, text)
            self._on_progress()

    def _watchdog(self) -> None:
        with self._lock:
            tick = self.barrier.tick
            if not self.running or tick is None:
                return
            waiting = self.barrier.waiting()
            if not waiting:
                return
            now = time.perf_counter()
            if now - self._progress > self.timeout_s:
                what = "; ".join(f"{r}: {w}" for r, w in waiting.items())
                text = (f"lockstep: at t={tick.t:.3f}s (tick {tick.seq}) no progress for "
                        f"{self.timeout_s:g}s, waiting for {what}; dropped from the barrier "
                        "(this run is no longer guaranteed deterministic)")
                self.node.get_logger().error(text)
                self.diag.publish(DiagnosticStatus.ERROR, text,
                                  {"t": f"{tick.t:.6f}", "tick": tick.seq, **waiting})
                self.missing.update(waiting)
                self.barrier.drop(list(waiting))
                self._progress = now
                return self._on_progress()
            if now - self._sent >= self.retransmit_s:
                self.pub.publish(tick_to_msg(tick))
                self.retransmits += 1
                self._sent = now


__all__ = ["KINDS", "LockstepPeer", "LockstepPlant", "ack_from_msg", "ack_to_msg",
           "tick_from_msg", "tick_to_msg"]


class LockstepStepping:
    """The lockstep driver of the plant's application (tac.runtime.plant_app.PlantApp): one
    step per completed barrier (:class:`LockstepPlant`), the same interface as
    tac.runtime.plant_app.PacedStepping. A pacing tick or an ack that finds the barrier closed
    leaves the step owed; the ack that opens it takes it."""

    def __init__(self, node, app, diag, timeout_s: float, lock, step) -> None:
        self.app, self.step, self.owed = app, step, False
        self.barrier = LockstepPlant(node, app.case.dc_ids, diag, timeout_s, self.maybe_step, lock)
        app.lockstep_summary = self.barrier.summary

    def started(self) -> None:
        self.barrier.start(self.app.t, self.app.n_samples, self.app.n_events)
        self.tick()

    def tick(self) -> None:
        self.owed = True
        self.maybe_step()

    def maybe_step(self) -> None:
        """An ack or a dropped peer may have opened the barrier: take the step owed, if any."""
        if self.owed and self.app.started and not self.app.done and self.barrier.is_open():
            self.owed = False
            self.step()
            if not self.app.done:
                self.barrier.tick(self.app.t, self.app.n_samples, self.app.n_events)
                self.owed = self.app.pace.rtf == 0  # as fast as the acks allow

    def status_heard(self, dc: str, decision_id: int) -> None:
        self.barrier.status_heard(dc, decision_id)
        self.maybe_step()

    def readers(self) -> bool:
        return self.barrier.peers_subscribed()

    def finished(self) -> None:
        self.barrier.stop()
