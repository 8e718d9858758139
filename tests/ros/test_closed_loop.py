"""The whole graph in one process on Kundur (sim time, ANDES plant): fault -> protection signal ->
decision -> commands -> agents -> q applied in the plant -> Total Action below no DC."""

from __future__ import annotations

import numpy as np
import pytest

pytestmark = [pytest.mark.ros, pytest.mark.andes]

HORIZON = 8.0


def _graph(ros, repo, extra):
    from tac_tools.graph import load_graph
    from tac_tools.inprocess import build_nodes

    spec = load_graph(repo / "config" / "graph" / "kundur.yaml")
    base = {"grid_sim": {"real_time_factor": 0.5, "horizon_s": HORIZON, "fault_bus": 8}}
    for k, v in extra.items():
        base.setdefault(k, {}).update(v)
    nodes = {n.get_fully_qualified_name().lstrip("/"): ros.add(n)
             for n in build_nodes(spec, ros.context, extra=base)}
    return nodes


def _run(ros, nodes, timeout=240.0):
    sim = nodes["grid_sim"]
    assert ros.spin_until(lambda: sim.done, timeout), f"plant stuck at t={sim.plant.t:.2f}"
    return sim


def test_closed_loop_decides_switches_and_beats_no_dc(ros, repo):
    from tac.grid import make_engine
    from tac.grid.fault import Fault
    from tac.runtime.plant import simulate_scheme

    nodes = _graph(ros, repo, {})
    sim = _run(ros, nodes)
    coord = nodes["coordinator"]
    d = coord.last_decision
    assert d is not None, "no decision taken on the fault-clear trigger"
    assert d.excluded_dc_ids == []
    applied = {dc: q for _, dc, q in sim.plant.q_log}
    for dc, q in zip(d.dc_ids, d.q, strict=True):
        assert applied.get(dc, 0.0) == q, f"{dc}: decided {q}, plant has {applied.get(dc, 0.0)}"
    res = sim.plant.result()
    # the reference runs on the same stepping path as the graph's plant
    no_dc = simulate_scheme(sim.case, make_engine("andes", sim.case), Fault(8, 2.0, 2.05),
                            np.zeros(len(d.dc_ids)), HORIZON, HORIZON)
    assert res["S"] < no_dc["S"], (res["S"], no_dc["S"], d.q, sim.plant.q_log)


def test_agent_out_of_service_is_left_out(ros, repo):
    nodes = _graph(ros, repo, {})
    agent = next(n for name, n in nodes.items() if name.startswith("ibr/"))
    sim = nodes["grid_sim"]
    assert ros.spin_until(lambda: sim.plant.t >= 1.0, 120.0)  # mid-run, before the fault
    agent.core.set_in_service(False)
    sim = _run(ros, nodes)
    d = nodes["coordinator"].last_decision
    assert d is not None and agent.params.dc_id in d.excluded_dc_ids
    k = list(d.dc_ids).index(agent.params.dc_id)
    assert d.q[k] == 0.0
    assert all(q == 0.0 for _, dc, q in sim.plant.q_log if dc == agent.params.dc_id)


def test_bag_replay_into_a_lone_coordinator_reproduces_the_decision(repo, tmp_path):
    import rclpy
    from rclpy.parameter import Parameter

    from tac_coordinator.coordinator_node import CoordinatorNode
    from tac_tools.bag import BagPlayer, BagRecorder, read_bag
    from tac_tools.testing import RosHarness

    live = RosHarness()  # one thread: a multi-threaded executor thrashes on 2 cores, and the
    try:  # coordinator then heard the agents too late (all excluded: q = 0) once in CI
        nodes = _graph(live, repo, {})
        rec_node = live.add(rclpy.create_node("recorder", context=live.context,
                                              parameter_overrides=[Parameter("use_sim_time",
                                                                             value=True)]))
        rec = BagRecorder(rec_node, tmp_path / "bag", discover_period_s=0.1)
        wanted = ["/clock", "/grid/events", "/supervisor/frames"]
        # matched before the plant's first step (nothing is spun yet): it misses no frame of the
        # y01 window, however slow the machine (seen: a replay off by 2.7 % in ta_chosen)
        assert rec.wait_matched(wanted, 60.0), [s.topic_name for s in rec.subs]
        _run(live, nodes)
        live.spin_for(0.5)
        rec.close()
        original = nodes["coordinator"].last_decision
        keys = {k: getattr(nodes["coordinator"].params, k)  # the recording's key ring: the
                for k in ("signing_key", "trusted_keys")}   # bag's messages are signed with it
    finally:
        live.close()
    assert original is not None
    replay = RosHarness()
    try:
        lone = replay.add(CoordinatorNode(context=replay.context, parameter_overrides=[
            Parameter("case", value="kundur"), Parameter("use_sim_time", value=True),
            *[Parameter(k, value=v) for k, v in keys.items()]]))
        wanted = ("/clock", "/grid/events", "/supervisor/frames", "/ibr/")
        msgs = [m for m in read_bag(tmp_path / "bag") if m.topic.startswith(wanted)]
        player = BagPlayer(replay.node("player"), msgs, rate=4.0, lossless=True)
        player.wait_for_subscribers(["/supervisor/frames", "/grid/events"], 10.0, replay.spin_for)
        replay.spin_for(0.5)
        player.play(lambda s: replay.executor.spin_once(timeout_sec=s))
        assert replay.spin_until(lambda: lone.last_decision is not None, 10.0)
        assert list(lone.last_decision.q) == list(original.q)
        assert lone.last_decision.ta_chosen == pytest.approx(original.ta_chosen, rel=1e-6)
    finally:
        replay.close()
    # the same frames through the coordinator's capture offline, without ROS (what `tac
    # validate impairments` runs): the same y0, so the same decision, bit for bit
    from tac.coordinate import Coordinator
    from tac.grid import load_case
    from tac.learn import load_model
    from tac.runtime.capture import capture_for, first_y0
    from tac_ros.convert import to_seconds
    from tac_tools.bag import decode

    case = load_case("kundur")
    model = load_model(repo / "models" / "kundur" / "default", case_hash=case.hash)
    inputs = []
    for m in msgs:
        if m.topic == "/grid/events":
            e = decode(m)
            inputs.append(("event", e.kind, e.fault_time_s if e.kind == 0 else e.clear_time_s))
        elif m.topic == "/supervisor/frames":
            f = decode(m)
            names = list(f.channel_names)
            inputs.append(("frame", to_seconds(f.header.stamp),
                           dict(zip(names, f.values, strict=True)),
                           dict(zip(names, f.quality, strict=True))))
    y0 = first_y0(capture_for(model, case), inputs)
    assert y0 is not None, "the bag's frames give no y0 offline"
    d = Coordinator(model, threads=1).decide(y0.y0, [True] * len(model.dc_ids))
    assert [float(v) for v in d.q] == list(original.q)
    assert d.S_hat_chosen == original.ta_chosen  # bit for bit


def test_malformed_frame_is_dropped_with_a_diagnostic(ros, tac_keys):
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.parameter import Parameter

    from tac_coordinator.coordinator_node import CoordinatorNode
    from tac_msgs.msg import PmuFrame

    coord = ros.add(CoordinatorNode(context=ros.context, parameter_overrides=[
        Parameter("case", value="kundur"),
        *[Parameter(k, value=v) for k, v in tac_keys.params("coordinator").items()]]))
    probe = ros.node("probe")
    diags = []
    probe.create_subscription(DiagnosticArray, "/diagnostics", diags.append, 50)
    pub = probe.create_publisher(PmuFrame, "/supervisor/frames", 10)
    assert ros.spin_until(lambda: pub.get_subscription_count() > 0)
    pub.publish(PmuFrame(channel_names=["f[1]", "f[2]"], values=[60.0]))
    assert ros.spin_until(lambda: any("1 values for 2 channels" in d.status[0].message
                                      for d in diags), 5.0)
    assert coord.last_decision is None
