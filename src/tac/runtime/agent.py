"""The IBR agent's core: a switch command is applied after an injected latency (or lost); the
agent out of service keeps q = 0 and ignores commands. With a verifier (tac.runtime.auth) a
command is queued only once :meth:`AgentCore.authenticate` has accepted it."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tac.latency import DelayQueue, Latency
from tac.runtime.auth import CommandVerifier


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
