"""Authenticated commands on the live graph (Kundur, in one process, `keys: auto`): a foreign node
on the domain publishes an unsigned, a forged, an altered and a foreign-key SwitchCommand on an
agent's q_cmd topic after the real decision, and replays the genuine command it recorded, at
once and after the stamp window: none is applied, and the agent reports each on /diagnostics
(ERROR naming the topic and the reason). The decision record is signed too."""

from __future__ import annotations

import pytest

pytestmark = [pytest.mark.ros, pytest.mark.andes]


def test_foreign_forged_and_replayed_commands_never_reach_the_dc(tac_graph):
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus

    from tac.runtime.auth import Signer, load_public_key, stamp_ns, verify_decision
    from tac_msgs.msg import DcStatus, SwitchCommand
    from tac_ros.convert import now_s, to_seconds

    g = tac_graph("kundur", extra={"grid_sim": {"real_time_factor": 1.0, "horizon_s": 6.5,
                                                "fault_bus": 8}})
    h, sim = g.harness, g.grid_sim
    dcs = ["dc6", "dc7", "dc9"]
    intruder = h.node("intruder")
    diags, heard, statuses = [], {dc: [] for dc in dcs}, {dc: [] for dc in dcs}
    intruder.create_subscription(DiagnosticArray, "/diagnostics", diags.append, 500)
    for dc in dcs:  # what each agent says it applied (the plant follows it)
        intruder.create_subscription(DcStatus, f"/ibr/{dc}/status", statuses[dc].append, 500)
    for dc in dcs:  # the intruder records the genuine commands
        intruder.create_subscription(SwitchCommand, f"/ibr/{dc}/q_cmd", heard[dc].append, 50)
    d = g.wait_for_decision(timeout=120.0)
    assert d is not None, "no decision"
    dc = d.dc_ids[0]
    agent = g[f"ibr/{dc}/ibr_agent"]
    want = d.q[0]
    assert h.spin_until(lambda: heard[dc] and agent.core.decision_id == d.decision_id, 30.0)
    assert agent.core.q == want
    genuine = heard[dc][0]
    assert len(genuine.signature) == 64 and genuine.key_id == agent.core.verifier.key_id

    # the decision record verifies with the graph's public key
    pk = load_public_key(f"{agent.params.trusted_keys}/coordinator.pub")
    s = d.header.stamp
    assert verify_decision(pk, d.key_id, bytes(d.signature), d.decision_id, d.event_id,
                           list(d.dc_ids), list(d.q), stamp_ns(s.sec, s.nanosec)) is None

    pub = intruder.create_publisher(SwitchCommand, f"/ibr/{dc}/q_cmd", 10)
    assert h.spin_until(lambda: pub.get_subscription_count() > 0, 10.0)
    flip = 1.0 - want
    t_attack = now_s(agent)

    def fresh(**kw):
        m = SwitchCommand(decision_id=999, dc_id=dc, q=flip, **kw)
        m.header.stamp = agent.get_clock().now().to_msg()
        return m
    pub.publish(fresh())  # unsigned
    forged = fresh(key_id=genuine.key_id, signature=bytes(64))
    pub.publish(forged)  # a made-up signature
    altered = SwitchCommand(header=genuine.header, decision_id=genuine.decision_id, dc_id=dc,
                            q=flip, key_id=genuine.key_id, signature=genuine.signature)
    pub.publish(altered)  # the genuine command with another q
    foreign = fresh()
    other = Signer.generate()
    foreign.key_id = other.key_id
    foreign.signature = other.sign_command(999, dc, flip, stamp_ns(foreign.header.stamp.sec,
                                                                   foreign.header.stamp.nanosec))
    pub.publish(foreign)  # properly signed, by another key
    pub.publish(genuine)  # the genuine command, replayed at once
    topic = f"/ibr/{dc}/q_cmd"

    def refused(*words):
        return any(st.level == DiagnosticStatus.ERROR and st.name == f"/ibr/{dc}/ibr_agent"
                   and topic in st.message and all(w in st.message for w in words)
                   for a in diags for st in a.status)
    for words in (["unsigned"], ["bad signature"], ["wrong key id"], ["replayed"]):
        assert h.spin_until(lambda w=words: refused(*w), 10.0), \
            (words, [st.message for a in diags for st in a.status if st.level == b"\x02"])
    # and once the stamp window (2 s) has passed: refused as stale
    t_cmd = to_seconds(genuine.header.stamp)
    assert h.spin_until(lambda: now_s(agent) > t_cmd + 2.3, 60.0), "sim time stalled"
    pub.publish(genuine)
    assert h.spin_until(lambda: refused("stale stamp"), 10.0)
    assert agent.diag.rejected == 6
    assert (agent.core.q, agent.core.decision_id) == (want, d.decision_id)
    assert h.spin_until(lambda: sim.done, 120.0), "the plant did not reach its horizon"
    after = [m for m in statuses[dc] if to_seconds(m.header.stamp) >= t_attack]
    assert not any(m.decision_id == 999 for m in after)  # no forged decision ever applied
    # decision 0 is an agent that never heard a command: once in CI a lone such status came in
    # at sim 3.x (a fresh agent elsewhere on the test's domain); this agent's own state is
    # checked above
    mine = [m for m in after if m.decision_id != 0]
    assert mine and all((m.applied_q, m.decision_id) == (want, d.decision_id) for m in mine), \
        [(m.header.stamp.sec, m.applied_q, m.decision_id, m.in_service) for m in after]
