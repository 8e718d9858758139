"""The IBR agent. :class:`AgentCore` holds its state: a switch command is applied after an
injected latency (or lost); out of service it keeps q = 0 and ignores commands; with a verifier
(tac.runtime.auth) a command is queued only once :meth:`AgentCore.authenticate` has accepted
it. :class:`AgentApp` is the agent's role application, which the ibr_agent node drives."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tac.latency import DelayQueue, Latency
from tac.runtime import message_checks as checks
from tac.runtime import topics
from tac.runtime.auth import CommandVerifier, stamp_ns
from tac.runtime.clock import clock_mismatch, stamp_s, to_ns
from tac.runtime.effects import After, ClockMismatch, Dropped, Level, Log, Publish, Refused
from tac.runtime.lockstep import NO_DUE, TOL


@dataclass
class Command:
    decision_id: int
    q: float
    stamp: float  # sim time the coordinator sent it


@dataclass
class Applied:
    decision_id: int
    q: float
    at: float
    latency: float  # at - stamp


class AgentCore:
    def __init__(self, dc_id: str, latency: Latency, in_service: bool = True, seed: int = 0,
                 verifier: CommandVerifier | None = None) -> None:
        self.dc_id = dc_id
        self.verifier = verifier  #: None: insecure, every command is taken unchecked
        self.latency = latency
        self.in_service = in_service
        self.rng = np.random.default_rng(seed)
        self.queue: DelayQueue[Command] = DelayQueue()
        self.q = 0.0
        self.decision_id = 0
        self.last_latency = 0.0
        self.lost = 0

    def authenticate(self, dc_id: str, decision_id: int, q: float, stamp_ns: int, key_id: str,
                     signature: bytes, now_ns: int) -> str | None:
        """Why a command must be refused (unsigned, forged, replayed, stale ...), or None: it
        may be queued (always None when insecure). Call it before :meth:`command`."""
        if self.verifier is None:
            return None
        return self.verifier.check(dc_id, decision_id, q, stamp_ns, key_id, signature, now_ns)

    def command(self, cmd: Command, now: float) -> bool:
        """Queue `cmd`; False if it was lost, ignored (out of service) or invalid."""
        if not self.in_service or cmd.q not in (0.0, 1.0):
            return False
        d = self.latency.draw(self.rng)
        if d is None:
            self.lost += 1
            return False
        self.queue.push(max(now, cmd.stamp + d), cmd)
        return True

    def step(self, now: float) -> list[Applied]:
        """Apply the commands now due (in order); returns them."""
        out = []
        for due, cmd in self.queue.pop_due(now):
            if not self.in_service:
                continue
            self.q, self.decision_id = cmd.q, cmd.decision_id
            self.last_latency = due - cmd.stamp
            out.append(Applied(cmd.decision_id, cmd.q, due, self.last_latency))
        return out

    def set_in_service(self, flag: bool) -> None:
        self.in_service = flag
        if not flag:
            self.q = 0.0
            self.queue.clear()


@dataclass(frozen=True)
class Status:
    """A DcStatus: what the agent applies, stamped ``stamp_ns`` (node clock)."""

    dc_id: str
    applied_q: float
    in_service: bool
    decision_id: int
    command_latency_s: float
    stamp_ns: int


class AgentApp:
    """One IBR agent, ROS-free: a SwitchCommand in (any object with the message's fields),
    effects out (tac.runtime.effects): the status to publish, the timer of the next due
    command, drops and refusals for /diagnostics, log lines.

    Two drivers, one object. In real time a command is due ``latency`` after it arrives (or
    after its stamp, if later) and applied by a timer at its due time (:meth:`due`). Under
    lockstep (``lockstep=True``) it is due exactly ``latency`` after its stamp, whatever the
    node's clock reads, and applied on the plant's ticks (:meth:`on_tick`)."""

    def __init__(self, core: AgentCore, lockstep: bool = False, cmd_topic: str = "") -> None:
        self.core, self.lockstep = core, lockstep
        self.topic = cmd_topic or topics.q_cmd(core.dc_id)  #: as drops and refusals name it

    def status(self, now: float) -> Publish:
        c = self.core
        return Publish(topics.dc_status(c.dc_id), Status(c.dc_id, c.q, c.in_service, c.decision_id,
                                                       c.last_latency, to_ns(now)))

    def on_command(self, msg, now: float, handled_t: float | None = None) -> list:
        """A command: checked (shape, clock, signature) and queued; applied now if due (real
        time: then the timer of the next one), or at the last tick handled (lockstep)."""
        out = self._take(msg, now)
        if self.lockstep:
            if handled_t is not None and self.core.step(handled_t + TOL):
                out.append(self.status(now))
            return out
        return out + self.due(now)

    def _take(self, msg, now: float) -> list:
        c, topic = self.core, self.topic
        if msg.dc_id != c.dc_id:
            return [Dropped(topic, f"dc_id {msg.dc_id!r} is not {c.dc_id!r}")]
        if not math.isfinite(msg.q) or msg.q not in (0.0, 1.0):
            return [Dropped(topic, f"q={msg.q!r} is not 0 or 1")]
        why = checks.stamp(msg.header.stamp)  # (its window is the verifier's)
        if why is not None:
            return [Dropped(topic, why)]
        stamp = stamp_s(msg.header.stamp) or now
        why = clock_mismatch(stamp, now)
        if why is not None:
            return [ClockMismatch(topic, why)]
        why = c.authenticate(msg.dc_id, msg.decision_id, msg.q, stamp_ns(msg.header.stamp.sec, msg.header.stamp.nanosec),
                             msg.key_id, bytes(msg.signature), to_ns(now))
        if why is not None:  # not the coordinator's, or not now: never queued
            return [Refused(topic, why)]
        arrived = stamp if self.lockstep else now  # lockstep: due at exactly stamp + latency
        if not c.command(Command(msg.decision_id, msg.q, stamp), arrived):
            why = "out of service" if not c.in_service else "lost (injected loss)"
            return [Log(Level.OK, f"command {msg.decision_id} not applied: {why}")]
        return []

    def due(self, now: float) -> list:
        """Real time: apply what is due, then arm the timer of the next due command."""
        c, out = self.core, []
        if c.step(now):
            out += [self.status(now),
                    Log(Level.OK, f"t={now:.3f}s applied q={c.q:g} (decision {c.decision_id}, "
                                  f"latency {c.last_latency * 1e3:.1f} ms)")]
        nxt = c.queue.next_due()
        if nxt is not None:
            out.append(After(max(nxt - now, 1e-6), self.due, key="due"))
        return out

    def on_tick(self, t: float, now: float) -> list:
        """Lockstep: apply every command due at or before the tick at ``t``."""
        return [self.status(now)] if self.core.step(t + TOL) else []

    def lockstep_report(self) -> dict:
        due = self.core.queue.next_due()
        return {"applied_decision_id": self.core.decision_id,
                "next_due": NO_DUE if due is None else due}

    def set_in_service(self, flag: bool, now: float) -> list:
        self.core.set_in_service(flag)
        return [self.status(now)]
