"""The lockstep barrier's bookkeeping (tac.runtime.lockstep), without ROS."""

from __future__ import annotations

import math

from tac.runtime.lockstep import (
    COORDINATOR,
    SUPERVISOR,
    Ack,
    PlantBarrier,
    Tick,
    TickGate,
    agent_role,
    role_dc,
)

RUN = 0x5EED


def _barrier(dcs) -> PlantBarrier:
    return PlantBarrier(list(dcs), run_id=RUN)


def _sup(b, samples, frames):
    return b.ack(Ack(SUPERVISOR, b.tick.t, b.tick.seq, RUN, samples_received=samples,
                     frames_sent=frames))


def _coord(b, frames, decisions, events=None):
    return b.ack(Ack(COORDINATOR, b.tick.t, b.tick.seq, RUN, frames_received=frames,
                     decisions_sent=decisions,
                     events_received=b.tick.events if events is None else events))


def _agent(b, dc, commands, applied=0, due=math.inf):
    return b.ack(Ack(agent_role(dc), b.tick.t, b.tick.seq, RUN, commands_received=commands,
                     applied_decision_id=applied, next_due=due))


def _all_acked(b: PlantBarrier, samples: int, frames: int = 0, decisions: int = 0,
               applied: int = 0, due: float = math.inf) -> None:
    assert _sup(b, samples, frames) is None
    assert _coord(b, frames, decisions) is None
    for dc in b.dc_ids:
        assert _agent(b, dc, decisions, applied, due) is None


def test_barrier_waits_for_every_peer_at_this_tick():
    b = _barrier(["dc1", "dc2"])
    assert b.waiting() == {}  # no tick sent yet
    b.next_tick(0.0, 0, 0)
    assert set(b.blocking()) == {SUPERVISOR, COORDINATOR, "agent:dc1", "agent:dc2"}
    _all_acked(b, 0)
    assert b.blocking() == []
    b.next_tick(0.1, 10, 0)
    assert b.tick.seq == 1
    assert set(b.blocking()) == set(b.roles)  # acks of the previous tick do not count
    assert b.waiting()[SUPERVISOR] == "no ack of tick 1 (t=0.100s; last acked tick 0)"
    _all_acked(b, 9)
    assert b.waiting() == {SUPERVISOR: "received 9 of the 10 PmuSamples sent"}
    _sup(b, 10, 0)
    assert b.blocking() == []


def test_barrier_chains_counts_frames_decisions_commands():
    b = _barrier(["dc1"])
    b.next_tick(1.0, 5, 0)
    _all_acked(b, 5)
    _sup(b, 5, 3)  # 3 frames out; the coordinator has seen 0
    assert b.waiting() == {COORDINATOR: "received 0 of the 3 PmuFrames the supervisor sent"}
    _coord(b, 3, 1)  # one decision sent; the agent has seen 0 commands
    assert b.waiting() == {"agent:dc1": "received 0 SwitchCommands of the 1 decisions sent"}
    _agent(b, "dc1", 1, 0, 1.149)  # received, due later: the plant steps on
    assert b.blocking() == []
    b.next_tick(1.15, 5, 0)
    assert b.blocking() != []  # ... but not past its due time
    _sup(b, 5, 3)
    _coord(b, 3, 1)
    _agent(b, "dc1", 1, 0, 1.149)
    assert b.waiting() == {"agent:dc1": "a command due at 1.149000s is not applied yet"}
    _agent(b, "dc1", 1, 1)  # applied decision 1 ...
    assert b.waiting() == {"agent:dc1": "applied decision 1, whose DcStatus the plant has not "
                                        "received (last: 0)"}  # ... whose status is not in
    b.status_heard("dc1", 1)
    assert b.blocking() == []


def test_barrier_counts_events_at_the_coordinator():
    b = _barrier([])
    b.next_tick(2.0, 0, 2)
    _sup(b, 0, 0)
    _coord(b, 0, 0, events=1)
    assert b.waiting() == {COORDINATOR: "received 1 of the 2 FaultEvents sent"}


def test_dropped_peers_and_refused_acks():
    b = _barrier(["dc1"])
    b.next_tick(0.0, 0, 0)
    assert "not a peer" in b.ack(Ack("someone", 0.0, 0, RUN))
    assert "not a peer" in b.ack(Ack(agent_role("dc9"), 0.0, 0, RUN))
    assert "not this plant's run" in b.ack(Ack(SUPERVISOR, 0.0, 0, RUN + 1))
    assert "not a sim time" in b.ack(Ack(SUPERVISOR, float("nan"), 0, RUN))
    assert "NaN" in b.ack(Ack(agent_role("dc1"), 0.0, 0, RUN, next_due=float("nan")))
    assert "negative" in b.ack(Ack(SUPERVISOR, 0.0, 0, RUN, samples_received=-1))
    assert "was not sent" in b.ack(Ack(SUPERVISOR, 0.0, 1, RUN))
    assert "that tick is at" in b.ack(Ack(SUPERVISOR, 0.5, 0, RUN))
    assert b.acks == {}
    b.drop([SUPERVISOR, COORDINATOR])
    _agent(b, "dc1", 0)
    assert b.blocking() == []


def test_a_later_ack_supersedes_an_older_one_is_ignored():
    b = _barrier(["dc1"])
    b.next_tick(0.0, 0, 0)
    _all_acked(b, 0)
    b.next_tick(0.1, 0, 0)
    _all_acked(b, 0)
    late = Ack(SUPERVISOR, 0.0, 0, RUN)  # a repeat of tick 0's ack, delivered late
    assert b.ack(late) is None and b.acks[SUPERVISOR].tick_seq == 1
    assert b.blocking() == []


def test_tick_gate_handles_each_tick_once_and_flags_repeats():
    g = TickGate()
    assert g.take(True) is None
    t0 = Tick(0.5, 10, 1, seq=3, run_id=RUN)
    assert g.check(t0) is None
    assert not g.offer(t0)
    assert g.take(False) is None  # inputs not complete yet
    assert g.take(True) == t0 and g.handled_t == 0.5
    assert g.offer(t0)  # a repeat: re-ack only
    assert g.take(True) is None
    assert g.check(Tick(0.5, 10, 1, seq=3, run_id=RUN)) is None
    assert "differs" in g.check(Tick(0.5, 11, 1, seq=3, run_id=RUN))
    assert "before tick 3" in g.check(Tick(0.4, 10, 1, seq=4, run_id=RUN))
    assert "follows run" in g.check(Tick(0.6, 10, 1, seq=4, run_id=RUN + 1))
    assert "not a sim time" in g.check(Tick(float("inf"), 0, 0, 4, RUN))
    assert "no run id" in TickGate().check(Tick(0.0, 0, 0))
    assert role_dc(agent_role("dc6")) == "dc6" and role_dc(SUPERVISOR) == ""


def test_a_dropped_peer_caught_up_at_the_current_tick_is_waited_for_again():
    b = _barrier([])
    b.next_tick(0.0, 0, 0)
    _coord(b, 0, 0)
    b.drop([SUPERVISOR])
    assert b.blocking() == [] and b.out(SUPERVISOR)
    b.next_tick(0.1, 10, 0)
    _coord(b, 0, 0)
    assert b.ack(Ack(SUPERVISOR, 0.0, 0, RUN)) is None  # an old tick's ack: still out
    assert b.out(SUPERVISOR) and b.blocking() == []
    _sup(b, 4, 0)  # acks the current tick, but short: a peer that lacks a message stays out
    assert b.out(SUPERVISOR) and b.blocking() == []
    _sup(b, 10, 0)  # caught up (a restarted supervisor that joined at this tick): back ...
    assert not b.out(SUPERVISOR) and b.rejoined == {SUPERVISOR} and b.blocking() == []
    b.next_tick(0.2, 12, 0)
    _coord(b, 0, 0)
    assert b.blocking() == [SUPERVISOR]  # ... and waited for again
    b.drop([SUPERVISOR])
    assert b.out(SUPERVISOR) and b.rejoined == set()


def test_a_dropped_agent_short_of_a_command_stays_out_whatever_the_ack_order():
    b = _barrier(["dc1"])
    b.next_tick(1.0, 0, 0)
    _sup(b, 0, 0)
    _coord(b, 0, 1)
    _agent(b, "dc1", 0)  # its command was lost
    b.drop([agent_role("dc1")])
    for t in (1.1, 1.2):
        b.next_tick(t, 0, 0)
        _agent(b, "dc1", 0)  # the agent acks before the coordinator ...
        assert b.rejoined == set()
        _sup(b, 0, 0)
        _coord(b, 0, 1)  # ... whose ack shows it short
        assert b.rejoined == set() and b.blocking() == []
    _agent(b, "dc1", 1)  # it got the command after all (and nothing is due): back
    assert b.rejoined == {agent_role("dc1")}
