"""The graph as a hardware-in-the-loop user drives it: WECC-179 on the batch engine with a fault
injected through the plant's service, an agent lost before the fault (excluded, and said so on
/diagnostics), two namespaced graphs side by side in one domain, and a foreign command refused."""

from __future__ import annotations

import pytest

pytestmark = [pytest.mark.ros, pytest.mark.andes]


def _build(h, graph, extra, namespace=""):
    from tac_tools.graph import load_graph
    from tac_tools.inprocess import build_nodes

    spec = load_graph(graph)
    if namespace:
        spec = spec.model_copy(update={"namespace": namespace})
    return {n.get_fully_qualified_name(): h.add(n) for n in build_nodes(spec, h.context,
                                                                        extra=extra)}


def _inject(h, probe, bus, at=0.0, name="/grid/inject_fault"):
    from tac_msgs.srv import InjectFault

    client = probe.create_client(InjectFault, name)
    assert h.spin_until(client.service_is_ready, 30.0), f"no {name}"
    fut = client.call_async(InjectFault.Request(bus=bus, at_time_s=at))
    assert h.spin_until(fut.done, 30.0)
    return fut.result()


def test_wecc_batch_graph_injected_fault_and_a_lost_agent(ros, repo):
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus

    extra = {"grid_sim": {"real_time_factor": 0.25, "horizon_s": 4.0, "wait_for_graph_s": 60.0,
                          "fault_bus": 0}}
    nodes = _build(ros, repo / "config" / "graph" / "wecc179.yaml", extra)
    sim, coord = nodes["/grid_sim"], nodes["/coordinator"]
    assert sim.params.engine == "batch"  # the default path: WECC-179 on the batch engine
    probe = ros.node("hil_probe")
    diags = []
    probe.create_subscription(DiagnosticArray, "/diagnostics", diags.append, 500)
    lost = nodes["/ibr/dc107/ibr_agent"]
    assert ros.spin_until(lambda: sim.started and sim.plant.t >= 0.2, 120.0)
    ros.executor.remove_node(lost)  # the agent dies (no more heartbeats)
    lost.destroy_node()
    res = _inject(ros, probe, 157, at=1.6)  # the paper's fault, by hand, at t = 1.6 s
    assert res.accepted, res.message
    assert ros.spin_until(lambda: coord.last_decision is not None, 60.0), "no decision"
    d = coord.last_decision
    assert "dc107" in d.excluded_dc_ids and d.q[list(d.dc_ids).index("dc107")] == 0.0
    assert ros.spin_until(lambda: sim.done, 120.0)
    applied = {dc: q for _, dc, q in sim.plant.q_log}
    for dc, q in zip(d.dc_ids, d.q, strict=True):
        if dc != "dc107":
            assert applied.get(dc, 0.0) == q, (dc, q, sim.plant.q_log)

    def says(dc, *levels):
        return any(s.hardware_id == dc and s.level in levels and s.name.startswith("/coordinator")
                   for a in diags for s in a.status)
    seen = {(s.name, s.hardware_id, s.level) for a in diags for s in a.status}
    assert says("dc107", DiagnosticStatus.WARN, DiagnosticStatus.ERROR), \
        f"no WARN/ERROR for the lost agent on /diagnostics: {sorted(seen)[:12]}"
    assert says("dc63", DiagnosticStatus.OK)


def test_two_namespaced_graphs_share_a_domain_without_cross_talk(ros, repo):
    graph = repo / "config" / "graph" / "kundur.yaml"
    common = {"real_time_factor": 1.0, "horizon_s": 6.0, "wait_for_graph_s": 30.0}  # paced:
    # as fast as possible, a plant can outrun its decision (nothing waits for it)
    # the fault at 3 s: two graphs share this test's one executor, and a loaded machine must not
    # leave A's coordinator without its steady-state window of frames
    a = _build(ros, graph, {"grid_sim": {**common, "fault_bus": 8, "fault_time_s": 3.0}},
               "/area_a")
    b = _build(ros, graph, {"grid_sim": {**common, "fault_bus": 0}}, "/area_b")
    assert "/area_a/ibr/dc6/ibr_agent" in a and "/area_b/grid_sim" in b
    sa, sb = a["/area_a/grid_sim"], b["/area_b/grid_sim"]
    assert ros.spin_until(lambda: sa.done and sb.done, 180.0), (sa.plant.t, sb.plant.t)
    da, db = a["/area_a/coordinator"].last_decision, b["/area_b/coordinator"].last_decision
    assert da is not None and db is None  # B had no fault: A's events never reached it
    assert {dc for _, dc, _ in sb.plant.q_log} == set()  # nor A's commands B's plant
    assert [q for _, _, q in sa.plant.q_log] == [q for q in da.q if q == 1.0]
    # each graph kept its own sim time: B's agents and coordinator read B's /clock
    assert b["/area_b/coordinator"].get_clock().now().nanoseconds * 1e-9 == pytest.approx(
        sb.plant.t, abs=0.2)


def test_a_foreign_command_is_refused_and_a_dc_that_loses_its_q_is_caught_and_resent(ros, repo):
    """Someone else on the domain switches a DC off after the decision: the agent refuses the
    unsigned command outright (ERROR on /diagnostics naming the topic and the reason), and the DC
    keeps its q. A DC that loses its q all the same (here its state is reset under the agent) is
    caught by the coordinator's confirm logic: the DC's status differs from its command (ERROR),
    and the command is sent again (same decision, fresh stamp: a retransmission the agent
    accepts)."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus

    from tac_msgs.msg import SwitchCommand

    extra = {"grid_sim": {"real_time_factor": 0.5, "horizon_s": 8.0, "fault_bus": 8}}
    nodes = _build(ros, repo / "config" / "graph" / "kundur.yaml", extra)
    coord = nodes["/coordinator"]
    probe = ros.node("intruder")
    diags = []
    probe.create_subscription(DiagnosticArray, "/diagnostics", diags.append, 500)
    assert ros.spin_until(lambda: coord.last_decision is not None, 120.0), "no decision"
    d = coord.last_decision
    on = [dc for dc, q in zip(d.dc_ids, d.q, strict=True) if q == 1.0]
    assert on, f"decision switches nothing on: {list(d.q)}"
    dc = on[0]
    agent = nodes[f"/ibr/{dc}/ibr_agent"]
    assert ros.spin_until(lambda: agent.core.q == 1.0, 30.0)
    pub = probe.create_publisher(SwitchCommand, f"/ibr/{dc}/q_cmd", 10)
    assert ros.spin_until(lambda: pub.get_subscription_count() > 0, 10.0)
    forged = SwitchCommand(decision_id=999, dc_id=dc, q=0.0)
    forged.header.stamp = agent.get_clock().now().to_msg()
    pub.publish(forged)

    def error(by, *words):
        return any(s.level == DiagnosticStatus.ERROR and s.name.startswith(by)
                   and all(w in s.message for w in words) for a in diags for s in a.status)
    assert ros.spin_until(lambda: error(f"/ibr/{dc}/ibr_agent", f"/ibr/{dc}/q_cmd", "unsigned"),
                          10.0), "the agent did not report the refused command"
    ros.spin_for(0.5)
    assert (agent.core.q, agent.core.decision_id) == (1.0, d.decision_id)  # never applied

    agent.core.q = 0.0  # the DC loses its q (not through a command)
    assert ros.spin_until(lambda: error("/coordinator", f"{dc} applied q=0",
                                        f"decision {d.decision_id}"), 20.0), \
        "the coordinator did not notice"
    assert ros.spin_until(lambda: agent.core.q == 1.0, 20.0), "...and did not send it again"
    assert agent.core.verifier.retransmissions >= 1 and agent.core.decision_id == d.decision_id


def test_a_restarted_coordinator_resumes_decision_ids_and_its_commands_are_accepted(ros, repo):
    """The coordinator dies after a decision and is started again (no state): its decision ids
    resume after the highest one the DCs report, so the agents accept its next decision instead
    of refusing it as a replay of an older id."""
    from tac_tools.testing import rebuild_node

    graph = repo / "config" / "graph" / "kundur.yaml"
    extra = {"grid_sim": {"real_time_factor": 1.0, "horizon_s": 12.0, "fault_bus": 8}}
    nodes = _build(ros, graph, extra)
    old = nodes["/coordinator"]
    assert ros.spin_until(lambda: old.last_decision is not None, 120.0)
    first = old.last_decision.decision_id
    ros.kill(old)
    new = rebuild_node(ros, graph, old, extra)
    sim = nodes["/grid_sim"]
    assert ros.spin_until(lambda: new.app.decision_id >= first, 10.0)  # heard from the DCs
    probe = ros.node("restart_probe")
    start = sim.plant.t + 1.5  # after a steady-state window of the new coordinator
    assert _inject(ros, probe, 8, at=start).accepted
    assert ros.spin_until(lambda: new.last_decision is not None, 60.0)
    second = new.last_decision.decision_id
    assert second == first + 1
    agents = [n for name, n in nodes.items() if name.endswith("/ibr_agent")]
    assert ros.spin_until(lambda: all(a.core.decision_id == second for a in agents), 10.0), \
        [a.core.decision_id for a in agents]
    assert all(a.diag.rejected == 0 for a in agents)
