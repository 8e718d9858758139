"""Lockstep: the closed loop made deterministic for a given seed (ROS-free bookkeeping).

Without lockstep the plant steps against the wall clock and every sim-time node reads "now" from
the last /clock it happened to receive, so where a decision, a command and its status land on the
plant's step grid depends on scheduling. With lockstep the plant holds a barrier after every step:

1. after step k the plant publishes its samples and events, /clock and *tick* k
   ``(seq k, t_k, samples_total, events_total)`` (how many PMU samples / FaultEvents it has
   published so far);
2. the supervisor, once it holds the tick and ``samples_total`` samples, pushes them (received at
   ``t_k``), emits the frames due at ``t_k`` and acks tick k with its counts (samples received,
   frames sent);
3. the coordinator, once it holds the tick with ``events_total`` events and the supervisor's ack
   of tick k with ``frames_sent`` frames, handles them (events first) at ``now = t_k``, sends its
   commands stamped ``t_k`` (+ the injected compute latency) and acks (events and frames
   received, decisions sent);
4. each agent queues a command due at ``stamp + command latency`` (sim time), applies every command
   due at or before the tick it has seen (publishing its DcStatus), and acks (commands received,
   last applied decision id, next due time);
5. the plant steps to ``t_{k+1}`` only when every peer has acked tick k with those counts, no
   agent has a command due at or before ``t_k`` left, and it has received the DcStatus of every
   decision the agents say they applied: so a command due at time d is applied in the plant at
   the first step ``t_k >= d``, whatever the machine's load. The real-time factor remains an
   upper bound on pace.

Counts instead of message order: DDS orders messages per topic, not across topics, so each stage
waits until it has *received* as many messages as its upstream says it sent.

Lost messages. Ticks and acks are state, not events: a peer answers a repeated tick with the same
ack and never handles a tick twice, and a peer's later ack supersedes its earlier ones. So the
plant recovers a lost tick or a lost ack by republishing its tick while it waits
(:data:`RETRANSMIT_S`), and the run is the same as without the loss. The counted data messages
(samples, events, frames, commands) are not replayed: they travel on reliable QoS (the PMU topics
too, under lockstep), so one missing means a failed peer or transport, and replaying them would
need idempotent handling by message id in every node. The barrier names what is missing instead
(:meth:`PlantBarrier.waiting`: which stage lacks how many of what), and a peer still missing after
the plant's timeout is dropped from the barrier with an ERROR that says so (the run is then no
longer guaranteed deterministic), so that a missing node cannot hang the plant. A tick or ack of
another plant run (``run_id``), of a tick not sent, or with impossible values is refused.

Joining late. A peer whose first tick is not tick 0 (started late, restarted, or dropped and back)
cannot know what was sent before it: it takes that tick's counts as what it has received, and a
dropped peer that acks the plant's current tick again is waited for again. The run goes on
(not guaranteed deterministic), instead of the late peer waiting forever for messages sent before
it was there.

On the wire (:mod:`tac_ros.lockstep`): ``tac_msgs/LockstepTick`` and ``tac_msgs/LockstepAck``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

SUPERVISOR = "supervisor"
COORDINATOR = "coordinator"
AGENT = "agent:"  #: prefix of an agent's role: ``agent:<dc_id>``
EPS = 1e-9
#: a command is due at a tick if due <= t + TOL (stamps are rounded to ns on the wire)
TOL = 1e-6
NO_DUE = math.inf
#: wall s the plant waits for its peers before it republishes its tick (recovers a lost tick/ack)
RETRANSMIT_S = 0.5
#: a sim time at or past this is none (a ROS stamp's seconds are an int32)
MAX_T = float(2**31 - 1)
#: sim s one tick may lie ahead of the last one handled: the plant steps by a fraction of a
#: second, so a tick further ahead is no tick of this run (a peer would publish the frames,
#: apply the commands, of all the time in between at once)
MAX_TICK_JUMP_S = 60.0


def _not_sim_time(t: float) -> bool:
    return not (math.isfinite(t) and 0 <= t < MAX_T)


def agent_role(dc_id: str) -> str:
    return f"{AGENT}{dc_id}"


def role_dc(role: str) -> str:
    """The DC of an agent's role; "" for the other roles."""
    return role[len(AGENT):] if role.startswith(AGENT) else ""


@dataclass(frozen=True)
class Tick:
    """Tick ``seq`` of plant run ``run_id``: the plant is at ``t`` (after step ``seq``) and has
    published ``samples`` PMU samples and ``events`` FaultEvents so far."""

    t: float
    samples: int
    events: int
    seq: int = 0
    run_id: int = 0

    def problem(self) -> str | None:
        """Why this tick cannot be one (None: it can)."""
        if _not_sim_time(self.t):
            return f"t={self.t!r} is not a sim time"
        if min(self.samples, self.events, self.seq) < 0:
            return "negative count"
        if self.run_id == 0:
            return "no run id"
        return None


@dataclass(frozen=True)
class Ack:
    """A peer's ack of tick ``tick_seq`` (at ``t``) of run ``run_id``, with its counts so far.
    Each role fills its own: supervisor ``samples_received``, ``frames_sent``; coordinator
    ``events_received``, ``frames_received``, ``decisions_sent``; agent ``commands_received``,
    ``applied_decision_id``, ``next_due`` (:data:`NO_DUE`: nothing queued)."""

    role: str
    t: float
    tick_seq: int
    run_id: int = 0
    samples_received: int = 0
    frames_sent: int = 0
    events_received: int = 0
    frames_received: int = 0
    decisions_sent: int = 0
    commands_received: int = 0
    applied_decision_id: int = 0
    next_due: float = NO_DUE

    def problem(self) -> str | None:
        if _not_sim_time(self.t):
            return f"t={self.t!r} is not a sim time"
        if math.isnan(self.next_due):
            return "next_due is NaN"
        if min(self.tick_seq, self.samples_received, self.frames_sent, self.events_received,
               self.frames_received, self.decisions_sent, self.commands_received,
               self.applied_decision_id) < 0:
            return "negative count"
        return None


@dataclass
class PlantBarrier:
    """The plant's side: may it step past its current tick?"""

    dc_ids: list[str]
    run_id: int = 1
    acks: dict[str, Ack] = field(default_factory=dict)  # latest per role
    statuses: dict[str, int] = field(default_factory=dict)  # last decision_id heard per DC
    dropped: set[str] = field(default_factory=set)  # ever dropped from the barrier
    rejoined: set[str] = field(default_factory=set)  # ... and waited for again since
    tick: Tick | None = None  # the current tick (the last one sent)

    @property
    def roles(self) -> list[str]:
        return [SUPERVISOR, COORDINATOR, *(agent_role(d) for d in self.dc_ids)]

    def next_tick(self, t: float, samples: int, events: int) -> Tick:
        """The tick after the current one (seq 0 first): now the current one."""
        seq = 0 if self.tick is None else self.tick.seq + 1
        self.tick = Tick(float(t), int(samples), int(events), seq, self.run_id)
        return self.tick

    def ack(self, a: Ack) -> str | None:
        """Record a peer's ack (its latest supersedes; an older one is ignored); the reason when
        it is refused: not a peer, another run, a tick not sent, impossible values."""
        if a.role not in self.roles:
            return f"{a.role!r} is not a peer of this plant (DCs {', '.join(self.dc_ids)})"
        if a.run_id != self.run_id:
            return f"{a.role}: ack for run {a.run_id:x}, not this plant's run {self.run_id:x}"
        why = a.problem()
        if why is not None:
            return f"{a.role}: {why}"
        if self.tick is None or a.tick_seq > self.tick.seq:
            return f"{a.role}: ack of tick {a.tick_seq}, which was not sent"
        if a.tick_seq == self.tick.seq and abs(a.t - self.tick.t) > EPS:
            return (f"{a.role}: ack of tick {a.tick_seq} at t={a.t!r}, but that tick is at "
                    f"t={self.tick.t!r}")
        held = self.acks.get(a.role)
        if held is None or a.tick_seq >= held.tick_seq:
            self.acks[a.role] = a
        self._readmit()
        return None

    def _readmit(self) -> None:
        """A dropped peer that has acked the current tick, after its upstream did, and lacks
        nothing is back: waited for again."""
        for role in self.roles:
            up = (None if role == SUPERVISOR else SUPERVISOR if role == COORDINATOR
                  else COORDINATOR)
            if (self.out(role) and self._at(role) is not None
                    and (up is None or self.out(up) or self._at(up) is not None)
                    and self._why(role) is None):
                self.rejoined.add(role)

    def out(self, role: str) -> bool:
        """Is ``role`` out of the barrier (dropped and not back)?"""
        return role in self.dropped and role not in self.rejoined

    def status_heard(self, dc_id: str, decision_id: int) -> None:
        self.statuses[dc_id] = max(self.statuses.get(dc_id, 0), int(decision_id))

    def _at(self, role: str) -> Ack | None:
        a = self.acks.get(role)
        return a if a is not None and self.tick is not None and a.tick_seq == self.tick.seq else None

    def _no_ack(self, role: str) -> str:
        a = self.acks.get(role)
        last = f"last acked tick {a.tick_seq}" if a is not None else "no ack yet"
        return f"no ack of tick {self.tick.seq} (t={self.tick.t:.3f}s; {last})"

    def _why(self, role: str) -> str | None:
        """What the plant still lacks from ``role`` at its current tick (None: nothing)."""
        tick = self.tick
        a = self._at(role)
        if a is None:
            return self._no_ack(role)
        if role == SUPERVISOR:
            if a.samples_received < tick.samples:
                return f"received {a.samples_received} of the {tick.samples} PmuSamples sent"
            return None
        sup = self._at(SUPERVISOR)
        if role == COORDINATOR:
            if a.events_received < tick.events:
                return f"received {a.events_received} of the {tick.events} FaultEvents sent"
            if sup is not None and a.frames_received < sup.frames_sent:
                return (f"received {a.frames_received} of the {sup.frames_sent} PmuFrames the "
                        "supervisor sent")
            return None
        coord = self._at(COORDINATOR)
        if coord is not None and a.commands_received < coord.decisions_sent:
            return (f"received {a.commands_received} SwitchCommands of the "
                    f"{coord.decisions_sent} decisions sent")
        if a.next_due <= tick.t + TOL:
            return f"a command due at {a.next_due:.6f}s is not applied yet"
        heard = self.statuses.get(role_dc(role), 0)
        if heard < a.applied_decision_id:
            return (f"applied decision {a.applied_decision_id}, whose DcStatus the plant has not "
                    f"received (last: {heard})")
        return None

    def waiting(self) -> dict[str, str]:
        """The peers the plant still waits for at its current tick, each with what is missing
        (empty: step on)."""
        if self.tick is None:
            return {}
        out = {}
        for role in self.roles:
            why = None if self.out(role) else self._why(role)
            if why is not None:
                out[role] = why
        return out

    def blocking(self) -> list[str]:
        """The roles the plant still waits for at its current tick (empty: step on)."""
        return list(self.waiting())

    def drop(self, roles: list[str]) -> None:
        self.dropped.update(roles)
        self.rejoined.difference_update(roles)


class TickGate:
    """A downstream node's side: inputs are held until the tick they belong to is complete.

    ``check(tick)`` says why a tick must be refused; ``offer(tick)`` records the latest tick;
    ``take(complete)`` returns it once the node holds its inputs and has not handled it yet (then
    marks it handled)."""

    def __init__(self) -> None:
        self.tick: Tick | None = None  # pending
        self.handled: Tick | None = None
        self.run_id: int | None = None  # the plant run followed (that of the first tick)

    @property
    def handled_t(self) -> float | None:
        return None if self.handled is None else self.handled.t

    def check(self, tick: Tick) -> str | None:
        """Why ``tick`` must be dropped (impossible values, another plant run, inconsistent with
        the tick handled), or None."""
        why = tick.problem()
        if why is not None:
            return why
        if self.run_id is not None and tick.run_id != self.run_id:
            return (f"tick of run {tick.run_id:x}, but this node follows run {self.run_id:x} (a "
                    "second plant on this topic, or the plant restarted: restart the graph)")
        h = self.handled
        if h is not None:
            if tick.seq == h.seq and (tick.t, tick.samples, tick.events) != (h.t, h.samples,
                                                                            h.events):
                return f"tick {tick.seq} differs from the one handled ({h})"
            if tick.seq > h.seq and tick.t < h.t - EPS:
                return f"tick {tick.seq} at t={tick.t!r} is before tick {h.seq} (t={h.t!r})"
            if tick.seq < h.seq and tick.t > h.t + EPS:
                return f"tick {tick.seq} at t={tick.t!r} is after tick {h.seq} (t={h.t!r})"
            if tick.seq > h.seq and tick.t > h.t + MAX_TICK_JUMP_S:
                return (f"tick {tick.seq} at t={tick.t!r} is more than {MAX_TICK_JUMP_S:g} s "
                        f"after tick {h.seq} (t={h.t!r})")
        return None

    def offer(self, tick: Tick) -> bool:
        """Record a checked tick; True if it is a repeat of one already handled (re-ack it)."""
        self.run_id = tick.run_id
        if self.handled is not None and tick.seq <= self.handled.seq:
            return True
        self.tick = tick
        return False

    def take(self, complete: bool) -> Tick | None:
        if self.tick is None or not complete:
            return None
        t, self.tick = self.tick, None
        self.handled = t
        return t
