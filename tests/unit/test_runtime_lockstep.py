"""The lockstep barrier's bookkeeping (tac.runtime.lockstep), without ROS."""

from __future__ import annotations

import math

from tac.runtime.lockstep import COORDINATOR, SUPERVISOR, PlantBarrier, Tick, TickGate, agent_role


def _all_acked(b: PlantBarrier, t: float, samples: int, frames: int = 0, decisions: int = 0,
               applied: int = 0, due: float = math.inf) -> None:
    b.ack(SUPERVISOR, [t, samples, frames])
    b.ack(COORDINATOR, [t, frames, decisions])
    for dc in b.dc_ids:
        b.ack(agent_role(dc), [t, decisions, applied, due])


def test_barrier_waits_for_every_peer_at_this_tick():
    b = PlantBarrier(["dc1", "dc2"])
    assert set(b.blocking(0.0, 0)) == {SUPERVISOR, COORDINATOR, "agent:dc1", "agent:dc2"}
    _all_acked(b, 0.0, 0)
    assert b.blocking(0.0, 0) == []
    assert set(b.blocking(0.1, 10)) == set(b.roles)  # acks of the previous tick do not count
    _all_acked(b, 0.1, 9)
    assert b.blocking(0.1, 10) == [SUPERVISOR]  # one sample not received yet
    b.ack(SUPERVISOR, [0.1, 10, 0])
    assert b.blocking(0.1, 10) == []


def test_barrier_chains_counts_frames_decisions_commands():
    b = PlantBarrier(["dc1"])
    _all_acked(b, 1.0, 5)
    b.ack(SUPERVISOR, [1.0, 5, 3])  # 3 frames out; the coordinator has seen 0
    assert b.blocking(1.0, 5) == [COORDINATOR]
    b.ack(COORDINATOR, [1.0, 3, 1])  # one decision sent; the agent has seen 0 commands
    assert b.blocking(1.0, 5) == ["agent:dc1"]
    b.ack("agent:dc1", [1.0, 1, 0, 1.149])  # received, due later: the plant steps on
    assert b.blocking(1.0, 5) == []
    assert b.blocking(1.15, 5) != []  # ... but not past its due time
    b.ack(SUPERVISOR, [1.15, 5, 3])
    b.ack(COORDINATOR, [1.15, 3, 1])
    b.ack("agent:dc1", [1.15, 1, 1, math.inf])  # applied decision 1 ...
    assert b.blocking(1.15, 5) == ["agent:dc1"]  # ... whose status the plant has not heard
    b.status_heard("dc1", 1)
    assert b.blocking(1.15, 5) == []


def test_dropped_peers_and_bad_acks():
    b = PlantBarrier(["dc1"])
    assert not b.ack("someone", [0.0, 0, 0])
    assert not b.ack(SUPERVISOR, [float("nan"), 0, 0])
    b.drop([SUPERVISOR, COORDINATOR])
    b.ack("agent:dc1", [0.0, 0, 0, math.inf])
    assert b.blocking(0.0, 100) == []


def test_tick_gate_handles_each_tick_once_and_flags_repeats():
    g = TickGate()
    assert g.take(True) is None
    assert not g.offer(Tick(0.5, 10, 1))
    assert g.take(False) is None  # inputs not complete yet
    assert g.take(True).t == 0.5
    assert g.offer(Tick(0.5, 10, 1))  # a repeat: re-ack only
    assert g.take(True) is None
    assert Tick.parse([1.0, 2.0]) is None
    assert Tick.parse(Tick(1.0, 2, 3).data()) == Tick(1.0, 2, 3)
