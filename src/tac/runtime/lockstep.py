"""Lockstep: the closed loop made deterministic for a given seed (ROS-free bookkeeping).

Without lockstep the plant steps against the wall clock and every sim-time node reads "now" from
the last /clock it happened to receive, so where a decision, a command and its status land on the
plant's step grid depends on scheduling. With lockstep the plant holds a barrier after every step:

1. after step k the plant publishes its samples and events, /clock and a *tick*
   ``[t_k, samples_total, events_total]`` (how many PMU samples / FaultEvents it has published);
2. the supervisor, once it holds the tick and ``samples_total`` samples, pushes them (received at
   ``t_k``), emits the frames due at ``t_k`` and acks ``[t_k, samples, frames_total]``;
3. the coordinator, once it holds the tick with ``events_total`` events and the supervisor's ack
   with ``frames_total`` frames, handles them (events first) at ``now = t_k``, sends its commands
   stamped ``t_k`` (+ the injected compute latency) and acks ``[t_k, frames, decisions_total]``;
4. each agent queues a command due at ``stamp + command latency`` (sim time), applies every command
   due at or before the tick it has seen (publishing its DcStatus), and acks
   ``[t_k, commands_total, last_applied_decision_id, next_due]``;
5. the plant steps to ``t_{k+1}`` only when every peer has acked ``t_k`` with those counts, no
   agent has a command due at or before ``t_k`` left, and it has received the DcStatus of every
   decision the agents say they applied: so a command due at time d is applied in the plant at
   the first step ``t_k >= d``, whatever the machine's load. The real-time factor remains an
   upper bound on pace.

Counts instead of message order: DDS orders messages per topic, not across topics, so each stage
waits until it has *received* as many messages as its upstream says it sent. A peer silent for
longer than the plant's timeout is dropped from the barrier (with a warning; the run is then no
longer guaranteed deterministic) so that a missing node cannot hang the plant.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

SUPERVISOR = "supervisor"
COORDINATOR = "coordinator"
EPS = 1e-9
#: a command is due at a tick if due <= t + TOL (stamps are rounded to ns on the wire)
TOL = 1e-6
NO_DUE = math.inf


def agent_role(dc_id: str) -> str:
    return f"agent:{dc_id}"


@dataclass
class Tick:
    t: float
    samples: int
    events: int

    def data(self) -> list[float]:
        return [self.t, float(self.samples), float(self.events)]

    @classmethod
    def parse(cls, data) -> Tick | None:
        if len(data) < 3 or not all(math.isfinite(v) for v in data[:3]):
            return None
        return cls(float(data[0]), int(data[1]), int(data[2]))


@dataclass
class PlantBarrier:
    """The plant's side: may it step past ``t``?"""

    dc_ids: list[str]
    acks: dict[str, list[float]] = field(default_factory=dict)
    statuses: dict[str, int] = field(default_factory=dict)  # last decision_id heard per DC
    dropped: set[str] = field(default_factory=set)

    @property
    def roles(self) -> list[str]:
        return [SUPERVISOR, COORDINATOR, *(agent_role(d) for d in self.dc_ids)]

    def ack(self, role: str, data) -> bool:
        """Record a peer's ack (its latest supersedes); False for an unknown role or bad data."""
        if role not in self.roles or not data or not all(math.isfinite(v) or v == math.inf
                                                         for v in data):
            return False
        self.acks[role] = [float(v) for v in data]
        return True

    def status_heard(self, dc_id: str, decision_id: int) -> None:
        self.statuses[dc_id] = max(self.statuses.get(dc_id, 0), int(decision_id))

    def _at(self, role: str, t: float, n: int) -> list[float] | None:
        a = self.acks.get(role)
        return a if a is not None and len(a) >= n and a[0] >= t - EPS else None

    def blocking(self, t: float, samples_total: int) -> list[str]:
        """Peers the plant still waits for at ``t`` (empty: step on)."""
        out = []
        sup = coord = None
        if SUPERVISOR not in self.dropped:
            sup = self._at(SUPERVISOR, t, 3)
            if sup is None or sup[1] < samples_total:
                out.append(SUPERVISOR)
        if COORDINATOR not in self.dropped:
            coord = self._at(COORDINATOR, t, 3)
            if coord is None or (sup is not None and coord[1] < sup[2]):
                out.append(COORDINATOR)
        for dc in self.dc_ids:
            role = agent_role(dc)
            if role in self.dropped:
                continue
            a = self._at(role, t, 4)
            if (a is None or (coord is not None and a[1] < coord[2]) or a[3] <= t + TOL
                    or self.statuses.get(dc, 0) < a[2]):
                out.append(role)
        return out

    def drop(self, roles: list[str]) -> None:
        self.dropped.update(roles)


class TickGate:
    """A downstream node's side: inputs are held until the tick they belong to is complete.

    ``offer(tick)`` records the latest tick; ``due(have)`` returns it once the node holds at
    least ``need(tick)`` inputs and has not handled it yet (then marks it handled)."""

    def __init__(self) -> None:
        self.tick: Tick | None = None
        self.handled_t: float | None = None

    def offer(self, tick: Tick) -> bool:
        """True if `tick` is a repeat of one already handled (re-ack it)."""
        if self.handled_t is not None and tick.t <= self.handled_t + EPS:
            return True
        self.tick = tick
        return False

    def take(self, complete: bool) -> Tick | None:
        if self.tick is None or not complete:
            return None
        t, self.tick = self.tick, None
        self.handled_t = t.t
        return t
