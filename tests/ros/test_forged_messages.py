"""Issue 32: a foreign node on the domain of a running Kundur graph (`keys: auto`, one process,
the plant on ANDES in real time) forges every message that actuates a DC or triggers a decision,
from before the fault to the horizon, and replays the genuine ones it recorded:

* a DcStatus flood, 10 Hz per DC: unsigned, signed with a key of its own (under its own key id
  and under the agent's), a genuine status altered (out of service, q = 0), the agent's first status replayed;
* FaultEvents: an unsigned fault applied + cleared (a decision at an instant it chooses), the
  genuine events replayed after the real decision;
* PmuFrames on the supervisor's topic, unsigned and altered; PmuBatches on the plant's, altered.

Nothing changes: the plant switches each DC once, to the coordinator's decision, never back;
the coordinator decides once, on the real fault, with every DC in service; every refusal is
counted by the node that refused it, and is on /diagnostics (ERROR naming the topic), at most
once per topic and kind of reason every few seconds (a flood is not a log flood)."""

from __future__ import annotations

import copy

import pytest

pytestmark = [pytest.mark.ros, pytest.mark.andes]

FLOOD_HZ = 10.0


def test_a_foreign_node_forging_statuses_events_frames_and_batches_changes_nothing(tac_graph):
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus

    from tac.runtime import topics
    from tac.runtime.auth import DC_STATUS, Signer, sign_message
    from tac_msgs.msg import DcStatus, FaultEvent, PmuBatch, PmuFrame
    from tac_ros import qos
    from tac_ros.convert import to_stamp

    g = tac_graph("kundur", extra={"grid_sim": {"real_time_factor": 1.0, "horizon_s": 7.0,
                                                "fault_bus": 8, "fault_time_s": 3.0}})
    h, sim, coord, sup = g.harness, g.grid_sim, g.coordinator, g["supervisor"]
    dcs = list(sim.case.dc_ids)
    intruder = h.node("intruder")
    diags: list = []
    intruder.create_subscription(DiagnosticArray, topics.DIAGNOSTICS,
                                 lambda m: diags.extend(m.status), qos.LOCKSTEP)
    genuine: dict[str, list] = {dc: [] for dc in dcs}
    events: list = []
    frames: list = []
    batches: list = []
    for dc in dcs:
        intruder.create_subscription(DcStatus, topics.dc_status(dc), genuine[dc].append, 500)
    intruder.create_subscription(FaultEvent, topics.EVENTS, events.append, 50)
    intruder.create_subscription(PmuFrame, topics.FRAMES, frames.append, 500)
    intruder.create_subscription(PmuBatch, topics.PMU_BATCH, batches.append, qos.PMU)
    pubs = {dc: intruder.create_publisher(DcStatus, topics.dc_status(dc), 50) for dc in dcs}
    ev_pub = intruder.create_publisher(FaultEvent, topics.EVENTS, 50)
    fr_pub = intruder.create_publisher(PmuFrame, topics.FRAMES, 50)
    ba_pub = intruder.create_publisher(PmuBatch, topics.PMU_BATCH, qos.PMU)
    mine = Signer.generate()
    sent = {"status": 0, "event": 0, "frame": 0, "batch": 0}
    assert h.spin_until(lambda: all(genuine.values()) and frames and batches
                        and all(p.get_subscription_count() >= 2 for p in pubs.values())
                        and ev_pub.get_subscription_count() > 0, 60.0), "graph not up"
    first = {dc: copy.deepcopy(genuine[dc][0]) for dc in dcs}

    def forged_status(dc: str, k: int) -> DcStatus:
        """Out of service, q = 0, decision 0, stamped at the plant's time: five ways."""
        m = DcStatus(dc_id=dc, applied_q=0.0, in_service=False, decision_id=0)
        m.header.stamp, m.header.frame_id = to_stamp(sim.plant.t), dc
        way = k % 5
        if way in (1, 2):  # signed with a key of its own, under its id or the agent's
            sign_message(mine, DC_STATUS, m)
            if way == 2:
                m.key_id = first[dc].key_id
        elif way == 3:  # the agent's last genuine status, altered
            m = copy.deepcopy(genuine[dc][-1])
            m.in_service, m.applied_q = False, 0.0
        elif way == 4:  # the agent's first status, replayed
            m = first[dc]
        return m

    def flood() -> None:
        for dc in dcs:
            pubs[dc].publish(forged_status(dc, sent["status"]))
            sent["status"] += 1
        f = copy.deepcopy(frames[-1])  # a genuine frame, altered
        f.values = [v * 1.5 for v in f.values]
        fr_pub.publish(f)
        u = copy.deepcopy(frames[-1])
        u.signature, u.key_id = [], ""  # unsigned
        u.header.stamp = to_stamp(sim.plant.t)
        fr_pub.publish(u)
        b = copy.deepcopy(batches[-1])
        b.frequency_hz = [v + 0.5 for v in b.frequency_hz]
        ba_pub.publish(b)
        sent["frame"] += 2
        sent["batch"] += 1
    timer = intruder.create_timer(1.0 / FLOOD_HZ, flood)

    def forged_fault(event_id: int) -> None:
        t = sim.plant.t
        for kind in (FaultEvent.KIND_APPLIED, FaultEvent.KIND_CLEARED):
            e = FaultEvent(event_id=event_id, kind=kind, bus=7, fault_time_s=t,
                           clear_time_s=t + 0.05)
            e.header.stamp = to_stamp(t)
            ev_pub.publish(e)
            sent["event"] += 1
    # a fault the plant never had, before the real one (at t = 3 s)
    assert h.spin_until(lambda: sim.plant.t > 1.5, 30.0)
    forged_fault(77)
    d = g.wait_for_decision(timeout=60.0)
    assert d is not None, "no decision on the real fault"
    assert list(d.excluded_dc_ids) == [], "a DC was left out on a forged status"
    assert d.event_id == 1
    # the genuine events, replayed after the decision; another forged fault
    assert h.spin_until(lambda: len(events) >= 2, 10.0)
    for e in events[:2]:
        ev_pub.publish(e)
        sent["event"] += 1
    forged_fault(2)
    assert h.spin_until(lambda: sim.done, 60.0), "the plant did not reach its horizon"
    intruder.destroy_timer(timer)
    h.spin_for(1.0)

    # no decision but the real one, every DC in service
    assert coord.app.decisions_sent == 1 and coord.last_decision.decision_id == d.decision_id
    assert all(s.in_service for s in coord.roster.state.values()), coord.roster.state
    # the plant switched each DC once, to the decision, and never back
    want = dict(zip(d.dc_ids, d.q, strict=True))
    log = sim.plant.q_log
    switched = [dc for _, dc, _ in log]
    assert sorted(switched) == sorted(dc for dc, q in want.items() if q != 0.0), log
    assert all(q == want[dc] for _, dc, q in log), log
    assert sim.plant.plant.engine.q() == want
    # every forged message counted by the nodes that refused it (statuses: plant and
    # coordinator; events: coordinator; frames: coordinator; batches: supervisor)
    statuses_refused = sim.app.status_auth.rejected + sim.app.status_auth.duplicates
    assert statuses_refused >= sent["status"] * 0.95, (statuses_refused, sent)
    assert coord.app.status_auth.rejected >= sent["status"] * 0.95
    assert coord.app.event_auth.rejected >= sent["event"] - 1  # (one replay may be a duplicate)
    assert coord.app.frame_auth.rejected >= sent["frame"] * 0.95
    assert sup.app.batch_auth.rejected >= sent["batch"] * 0.8  # (best effort: some lost)

    def errors(node, topic):
        return [s for s in diags if s.level == DiagnosticStatus.ERROR
                and s.name == node.get_fully_qualified_name()
                and topic in s.message and "refused message" in s.message]
    for node, topic in ((sim, topics.dc_status("dc6")), (coord, topics.dc_status("dc7")),
                        (coord, topics.EVENTS), (coord, topics.FRAMES),
                        (sup, topics.PMU_BATCH)):
        said = errors(node, topic)
        assert said, (node.get_name(), topic)
        # rate-limited: a few kinds of reason, once per 5 s each, over a run of ~10 s
        assert len(said) <= 5 * 4, (node.get_name(), topic, len(said))
    reasons = " ".join(s.message for s in errors(sim, topics.dc_status("dc9")))
    for kind in ("unsigned", "wrong key id", "bad signature", "replayed"):
        assert kind in reasons, (kind, reasons)
