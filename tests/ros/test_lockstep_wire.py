"""Lockstep on the wire (tac_ros.lockstep): ticks and acks convert to tac_msgs and back unchanged;
a malformed or foreign tick or ack is dropped and counted on /diagnostics, never raised; a
repeated tick is answered with the same ack, never handled twice."""

from __future__ import annotations

import math

import pytest

pytestmark = pytest.mark.ros


def test_conversions_round_trip():
    from tac.runtime.lockstep import COORDINATOR, SUPERVISOR, Ack, Tick, agent_role
    from tac_ros.lockstep import ack_from_msg, ack_to_msg, tick_from_msg, tick_to_msg

    t = Tick(2.0333333333333337, 1234, 2, seq=61, run_id=2**63 + 5)
    assert tick_from_msg(tick_to_msg(t)) == t
    for a in (Ack(SUPERVISOR, t.t, 61, t.run_id, samples_received=1234, frames_sent=117),
              Ack(COORDINATOR, t.t, 61, t.run_id, events_received=2, frames_received=117,
                  decisions_sent=1),
              Ack(agent_role("dc63"), t.t, 61, t.run_id, commands_received=1,
                  applied_decision_id=1, next_due=math.inf)):
        m = ack_to_msg(a)
        assert m.header.frame_id == a.role
        assert ack_from_msg(m) == a


def test_malformed_and_foreign_messages_are_dropped_and_counted(ros):
    from diagnostic_msgs.msg import DiagnosticArray

    from tac.runtime import topics
    from tac.runtime.lockstep import SUPERVISOR, Ack, Tick
    from tac_msgs.msg import LockstepAck, LockstepTick
    from tac_ros import qos
    from tac_ros.diagnostics import Diagnostics
    from tac_ros.lockstep import LockstepPeer, LockstepPlant, ack_to_msg, tick_to_msg

    plant_node, peer_node, probe = ros.node("plant"), ros.node("peer"), ros.node("probe")
    plant_diag, peer_diag = Diagnostics(plant_node), Diagnostics(peer_node)
    plant = LockstepPlant(plant_node, ["dc6"], plant_diag, 30.0, lambda: None)
    handled = []
    peer = LockstepPeer(peer_node, SUPERVISOR, peer_diag,
                        handle=lambda tick, held: handled.append(tick),
                        need=lambda tick: {"samples": tick.samples})
    diags = []
    probe.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, diags.append, 100)
    ticks = probe.create_publisher(LockstepTick, topics.LOCKSTEP_TICK, qos.LOCKSTEP)
    acks = probe.create_publisher(LockstepAck, topics.LOCKSTEP_ACK, qos.LOCKSTEP)
    got = []  # the peer's acks as the plant receives them
    probe.create_subscription(LockstepAck, topics.LOCKSTEP_ACK, got.append, qos.LOCKSTEP)
    assert ros.spin_until(lambda: min(
        ticks.get_subscription_count(), plant.pub.get_subscription_count(),  # the peer
        plant_diag.pub.get_subscription_count(), peer_diag.pub.get_subscription_count()) >= 1
        and min(acks.get_subscription_count(), peer.pub.get_subscription_count()) >= 2, 10.0)

    def dropped(text: str) -> bool:
        return ros.spin_until(lambda: any(text in st.message for d in diags for st in d.status),
                              5.0)

    plant.start(0.0)  # tick 0 of the plant's run: the peer handles it and acks
    run = plant.barrier.run_id
    assert ros.spin_until(lambda: SUPERVISOR in plant.barrier.acks, 5.0)
    assert [t.seq for t in handled] == [0]
    # the peer side: a tick of another run, an impossible tick, a tick that rewrites tick 0
    ticks.publish(tick_to_msg(Tick(0.1, 0, 0, seq=1, run_id=run + 1)))
    assert dropped("but this node follows run")
    ticks.publish(LockstepTick(run_id=run, seq=1, t_s=float("nan")))
    assert dropped("is not a sim time")
    ticks.publish(tick_to_msg(Tick(0.0, 5, 0, seq=0, run_id=run)))
    assert dropped("differs from the one handled")
    # a repeat of tick 0 is answered with the same ack, not handled again
    n = len(got)
    ticks.publish(tick_to_msg(Tick(0.0, 0, 0, seq=0, run_id=run)))
    assert ros.spin_until(lambda: len(got) > n, 5.0)
    assert [t.seq for t in handled] == [0] and got[-1].tick_seq == 0
    assert peer.rejected == 3
    # the plant side: unknown role code, agent without DC, a DC not in the graph, another run,
    # a tick not sent yet
    bad = [LockstepAck(role=9, run_id=run),
           LockstepAck(role=LockstepAck.ROLE_AGENT, run_id=run),
           ack_to_msg(Ack("agent:dc99", 0.0, 0, run)),
           ack_to_msg(Ack(SUPERVISOR, 0.0, 0, run + 1)),
           ack_to_msg(Ack(SUPERVISOR, 0.0, 7, run))]
    for m in bad:
        acks.publish(m)
    for text in ("unknown role code 9", "agent ack without dc_id", "'agent:dc99' is not a peer",
                 "not this plant's run", "ack of tick 7, which was not sent"):
        assert dropped(text), text
    assert plant.rejected == len(bad)
    assert plant.barrier.acks[SUPERVISOR].run_id == run  # the good ack stands
    plant.stop()


def test_a_peer_joining_late_takes_the_counts_of_its_first_tick(ros):
    """A restarted supervisor cannot receive the samples sent before it was there: it handles
    its first tick at once (WARN: not deterministic), then counts on from there."""
    from diagnostic_msgs.msg import DiagnosticArray

    from tac.runtime import topics
    from tac.runtime.lockstep import SUPERVISOR, Tick
    from tac_msgs.msg import LockstepAck, LockstepTick
    from tac_ros import qos
    from tac_ros.diagnostics import Diagnostics
    from tac_ros.lockstep import LockstepPeer, tick_to_msg

    node, probe = ros.node("late"), ros.node("probe")
    diag = Diagnostics(node)
    handled = []
    peer = LockstepPeer(node, SUPERVISOR, diag, handle=lambda tick, held: handled.append(
        (tick.seq, len(held["samples"]))), need=lambda tick: {"samples": tick.samples})
    diags, acks = [], []
    probe.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, diags.append, 100)
    probe.create_subscription(LockstepAck, topics.LOCKSTEP_ACK, acks.append, qos.LOCKSTEP)
    ticks = probe.create_publisher(LockstepTick, topics.LOCKSTEP_TICK, qos.LOCKSTEP)
    assert ros.spin_until(lambda: ticks.get_subscription_count() >= 1
                          and peer.pub.get_subscription_count() >= 1
                          and diag.pub.get_subscription_count() >= 1, 10.0)
    peer.received("samples", "s1")  # a straggler of the step before
    ticks.publish(tick_to_msg(Tick(4.0, 1000, 2, seq=120, run_id=7)))
    assert ros.spin_until(lambda: bool(acks), 5.0)
    assert handled == [(120, 1)]
    assert (acks[-1].tick_seq, acks[-1].samples_received) == (120, 1000)
    assert ros.spin_until(lambda: any("joined the run at tick 120" in st.message
                                      for d in diags for st in d.status), 5.0)
    ticks.publish(tick_to_msg(Tick(4.0 + 1 / 30, 1002, 2, seq=121, run_id=7)))
    ros.spin_for(0.2)
    assert handled == [(120, 1)]  # waits for the 2 samples of step 121
    peer.received("samples", "s2")
    peer.received("samples", "s3")
    assert handled == [(120, 1), (121, 2)]
