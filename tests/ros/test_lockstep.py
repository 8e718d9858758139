"""Lockstep (tac.runtime.lockstep): the whole graph in one process on Kundur, run twice with the
same seed and a command latency off the plant's step grid, gives the same applied-q step times
and the same Total Action; each command lands at the first plant step at or after its due time."""

from __future__ import annotations

import math

import pytest

pytestmark = [pytest.mark.ros, pytest.mark.andes]

HORIZON = 3.0
LATENCY = 0.149  # not a multiple of the plant step (1/30 s)


def _run_once(repo, rtf: float = 0.5):
    from tac_ros.convert import to_seconds
    from tac_ros.graph import load_graph
    from tac_ros.inprocess import build_nodes
    from tac_ros.testing import RosHarness

    spec = load_graph(repo / "config" / "graph" / "kundur.yaml")
    extra = {k: {"lockstep": True} for k in ("grid_sim", "supervisor", "coordinator",
                                             "ibr_agent")}
    extra["grid_sim"].update(real_time_factor=rtf, horizon_s=HORIZON, fault_bus=8,
                             wait_for_graph_s=60.0)
    extra["ibr_agent"]["command_latency"] = str(LATENCY)
    h = RosHarness(multithreaded=True)
    try:
        nodes = {n.get_fully_qualified_name().lstrip("/"): h.add(n)
                 for n in build_nodes(spec, h.context, extra=extra)}
        sim = nodes["grid_sim"]
        assert h.spin_until(lambda: sim.done, 240.0), f"plant stuck at t={sim.plant.t:.3f}"
        d = nodes["coordinator"].last_decision
        assert d is not None, "no decision"
        assert not sim.barrier.dropped, f"peers dropped from the barrier: {sim.barrier.dropped}"
        # DCs switched at one step may reach the plant in either order: compare the sets
        return (sorted(sim.plant.q_log), sim.plant.result()["S"], to_seconds(d.header.stamp),
                list(d.q), sim.step_s)
    finally:
        h.close()


def test_lockstep_same_seed_same_applied_steps_and_ta(repo):
    a = _run_once(repo)
    b = _run_once(repo)
    q_log_a, S_a, stamp, q, step = a
    assert q_log_a, "no q applied"
    assert q_log_a == b[0], (q_log_a, b[0])
    assert S_a == b[1]
    assert stamp == b[2] and q == b[3]
    # every applied q sits on the first plant step at or after decision stamp + latency
    due = stamp + LATENCY
    want = math.ceil(due / step - 1e-6) * step
    for t, _, _ in q_log_a:
        assert t == pytest.approx(want, abs=1e-9), (t, due, want)
