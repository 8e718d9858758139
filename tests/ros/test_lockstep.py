"""Lockstep (tac.runtime.lockstep over tac_ros.lockstep) with the whole Kundur graph in one process.

* Run twice with the same seed and a command latency off the plant's step grid, it gives the same
  applied-q step times and the same Total Action; each command lands at the first plant step at
  or after its due time.
* A tick and two acks swallowed on purpose (the publisher drops them once): the plant republishes
  its tick while it waits, the peers answer the repeat, and the run is exactly the undisturbed one.
* A SwitchCommand swallowed (a data message, counted but never replayed): the plant stops waiting
  after its timeout and says, on /diagnostics and in its result, which peer lacked what.
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from types import SimpleNamespace

import pytest

pytestmark = [pytest.mark.ros, pytest.mark.andes]

HORIZON = 3.0
LATENCY = 0.149  # not a multiple of the plant step (1/30 s)
CLEAR = 2.05  # fault at bus 8 from 2.0 s, cleared 50 ms later
REPO = Path(__file__).resolve().parents[2]


def _swallow(pub, when):
    """Make ``pub`` drop the first message for which ``when(msg)`` holds (as a lossy transport
    would); the list of messages it dropped."""
    publish, gone = pub.publish, []

    def lossy(msg):
        if not gone and when(msg):
            return gone.append(msg)
        return publish(msg)

    pub.publish = lossy
    return gone


def _run_once(tamper=None, timeout_s: float = 30.0, intrude=None):
    """One lockstep run (plant as fast as the barrier allows); ``tamper(nodes)`` before it starts;
    ``intrude(harness, nodes)``: a foreign node of its own in the harness (its result is
    ``tampered``)."""
    from diagnostic_msgs.msg import DiagnosticArray

    from tac_ros.convert import to_seconds
    from tac_tools.testing import RosHarness, build_graph, require_ros

    require_ros()
    extra = {k: {"lockstep": True} for k in ("grid_sim", "supervisor", "coordinator",
                                             "ibr_agent")}
    extra["grid_sim"].update(real_time_factor=0.0, horizon_s=HORIZON, fault_bus=8,
                             wait_for_graph_s=60.0, lockstep_timeout_s=timeout_s)
    extra["ibr_agent"]["command_latency"] = str(LATENCY)
    h = RosHarness()
    try:
        nodes = {k.lstrip("/"): v for k, v in build_graph(h, REPO / "config" / "graph" /
                                                          "kundur.yaml", extra=extra).items()}
        diags = []
        h.node("probe").create_subscription(DiagnosticArray, "/diagnostics", diags.append, 500)
        tampered = tamper(nodes) if tamper else intrude(h, nodes) if intrude else None
        sim = nodes["grid_sim"]
        t0 = time.perf_counter()
        assert h.spin_until(lambda: sim.done, 240.0), f"plant stuck at t={sim.plant.t:.3f}"
        wall = time.perf_counter() - t0
        h.spin_for(0.2)  # the last diagnostics
        d = nodes["coordinator"].last_decision
        assert d is not None, "no decision"
        # DCs switched at one step may reach the plant in either order: compare the sets
        return SimpleNamespace(
            q_log=sorted(tuple(x) for x in sim.plant.result()["q_log"]),
            S=sim.plant.result()["S"], stamp=to_seconds(d.header.stamp), q=list(d.q),
            step=sim.app.step_s, lockstep=sim.lockstep.summary(), tampered=tampered, wall=wall,
            statuses_refused=sim.app.status_auth.rejected + sim.app.status_auth.duplicates,
            errors=[st.message for a in diags for st in a.status if st.level == b"\x02"])
    finally:
        h.close()


@pytest.fixture(scope="module")
def reference():
    return _run_once()


def test_lockstep_same_seed_same_applied_steps_and_ta(reference):
    a, b = reference, _run_once()
    assert a.q_log, "no q applied"
    assert not a.lockstep["dropped"] and not b.lockstep["dropped"], (a.lockstep, b.lockstep)
    assert a.q_log == b.q_log, (a.q_log, b.q_log)
    assert a.S == b.S
    assert a.stamp == b.stamp and a.q == b.q
    assert a.lockstep["ticks"] == round(HORIZON / a.step)  # tick 0 and one per step but the last
    # every applied q sits on the first plant step at or after decision stamp + latency
    due = a.stamp + LATENCY
    want = math.ceil(due / a.step - 1e-6) * a.step
    for t, _, _ in a.q_log:
        assert t == pytest.approx(want, abs=1e-9), (t, due, want)


def test_lost_tick_and_acks_are_retransmitted_and_change_nothing(reference):
    def tamper(nodes):
        agent = next(v for k, v in nodes.items() if k.startswith("ibr/"))
        return {  # the tick after the clearing, the decision's ack, an agent's ack of applying
            "tick": _swallow(nodes["grid_sim"].lockstep.pub, lambda m: m.t_s >= CLEAR),
            "coordinator ack": _swallow(nodes["coordinator"].lockstep.pub,
                                        lambda m: m.decisions_sent == 1),
            "agent ack": _swallow(agent.lockstep.pub, lambda m: m.applied_decision_id == 1),
        }

    r = _run_once(tamper)
    assert all(r.tampered.values()), f"not swallowed: {[k for k, v in r.tampered.items() if not v]}"
    assert r.lockstep["retransmits"] >= 3, r.lockstep
    assert not r.lockstep["dropped"] and not r.errors, (r.lockstep, r.errors)
    assert (r.q_log, r.S, r.stamp, r.q) == (reference.q_log, reference.S, reference.stamp,
                                            reference.q)


def test_lost_command_stops_the_barrier_loudly_naming_what_is_missing(reference):
    dc = reference.q_log[0][1]  # a DC the decision switches on

    def tamper(nodes):
        return _swallow(nodes["coordinator"].cmd_pubs[dc], lambda m: True)

    r = _run_once(tamper, timeout_s=2.0)
    assert r.tampered, "no command swallowed"
    role = f"agent:{dc}"
    assert r.lockstep["dropped"] == [role], r.lockstep
    want = "received 0 SwitchCommands of the 1 decisions sent"
    assert r.lockstep["missing"] == {role: want}
    assert any(f"{role}: {want}" in e and "no longer guaranteed deterministic" in e
               for e in r.errors), r.errors
    assert dc not in {d for _, d, _ in r.q_log}  # the run went on without that DC's command


def test_a_forged_status_flood_changes_neither_the_decision_nor_the_switching(reference):
    """Issue 32's target: a foreign node floods every DC's status topic at 10 Hz (out of
    service, q = 0, decision 0, unsigned, stamped at the plant's time) for the whole run, the
    fault included. Lockstep makes the run repeatable: the decision, its instant, every
    switching of the plant and S are those of the unattacked run, bit for bit; every forged
    status was refused by the plant."""
    def flood(h, nodes):
        from rclpy.clock import Clock, ClockType

        from tac.runtime import topics
        from tac_msgs.msg import DcStatus
        from tac_ros.convert import to_stamp

        node, sim = h.node("intruder"), nodes["grid_sim"]
        dcs = list(sim.case.dc_ids)
        pubs = {dc: node.create_publisher(DcStatus, topics.dc_status(dc), 50) for dc in dcs}
        sent = []

        def fire():
            for dc in dcs:
                m = DcStatus(dc_id=dc, applied_q=0.0, in_service=False, decision_id=0)
                m.header.stamp, m.header.frame_id = to_stamp(sim.plant.t), dc
                pubs[dc].publish(m)
                sent.append(dc)
        node.create_timer(0.1, fire, clock=Clock(clock_type=ClockType.STEADY_TIME))
        return sent
    r = _run_once(intrude=flood)
    assert len(r.tampered) >= 3 * 10, "the flood did not run"
    assert (r.q, r.stamp, r.q_log, r.S) == (reference.q, reference.stamp, reference.q_log,
                                            reference.S)
    assert r.statuses_refused >= len(r.tampered) - 3 * 2  # (the last ones may be in flight)
    assert not r.lockstep["dropped"]
