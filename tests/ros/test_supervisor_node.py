"""The supervisor node behind the plant node (in-process, sim time): frames stay complete under
20 % random drops plus bursts and latency, measured in sim time (lockstep, so the machine's load
cannot change what arrives when); malformed samples are dropped with a diagnostic, from a
PmuBatch (the plant's one message per step) or a per-PMU topic."""

from __future__ import annotations

import numpy as np
import pytest
from rclpy.parameter import Parameter

pytestmark = [pytest.mark.ros, pytest.mark.andes]


def _keys(ring, name: str) -> list:
    """A node's key parameters from the test's key ring."""
    return [Parameter(k, value=v) for k, v in ring.params(name).items()]


def _nodes(ros, repo, ring, intake: str = "batch"):
    from tac_grid_sim.grid_sim_node import GridSimNode
    from tac_supervisor.supervisor_node import SupervisorNode

    imp = str(repo / "config" / "pmu" / "impaired.yaml")
    sim = ros.add(GridSimNode(context=ros.context, parameter_overrides=[
        Parameter("case", value="kundur"), Parameter("pmu_config", value=imp),
        Parameter("real_time_factor", value=2.0), Parameter("horizon_s", value=4.0),
        Parameter("fault_bus", value=8), *_keys(ring, "plant")]))
    sup = ros.add(SupervisorNode(context=ros.context, parameter_overrides=[
        Parameter("case", value="kundur"), Parameter("pmu_config", value=imp),
        Parameter("pmu_intake", value=intake), Parameter("use_sim_time", value=True),
        *_keys(ring, "supervisor")]))
    return sim, sup


def test_frames_complete_under_drops(tac_graph, repo):
    """The whole graph in lockstep: every sample reaches the supervisor at the plant step its
    arrival time falls in, so the bound is exact in sim time. Nothing the PMUs sent is lost or
    late (latency <= 60 ms + one step < the 100 ms lag), every frame slot is published, and the
    drop rate the supervisor measures is the PMU streams' own (20 % random + bursts)."""
    from tac_msgs.msg import PmuFrame

    horizon, imp, ls = 4.0, str(repo / "config" / "pmu" / "impaired.yaml"), {"lockstep": True}
    g = tac_graph("kundur", extra={
        "grid_sim": {**ls, "pmu_config": imp, "real_time_factor": 0.0, "horizon_s": horizon,
                     "fault_bus": 8},
        "supervisor": {**ls, "pmu_config": imp}, "coordinator": ls, "ibr_agent": ls})
    sim, sup = g["grid_sim"], g["supervisor"]
    frames, publish = [], sup.frame_pub.publish
    sup.frame_pub.publish = lambda m: (frames.append(m), publish(m))[1]  # as sent, no transport
    assert g.harness.spin_until(lambda: sim.done, 240.0), f"plant stuck at t={sim.plant.t:.3f}"
    assert not sim.lockstep.dropped, sim.lockstep.summary()
    assert g.harness.spin_until(lambda: sup.lockstep.counts["samples"] >= sim.app.n_samples, 5.0)
    core = sup.sup
    # every sample sent reached the supervisor and was taken into its frame (those of the last
    # step are held: the plant sends no tick after its horizon)
    assert sum(st.received for st in core.pmu_stats) + len(sup.lockstep.held["samples"]) == \
        sim.app.n_samples
    assert (core.late, core.future, core.unknown, core.malformed) == (0, 0, 0, 0)
    # one frame per slot, none skipped, up to the last tick's time - lag
    idx = [f.frame_index for f in frames]
    assert idx == list(range(idx[0], idx[0] + len(idx)))
    last = frames[-1].header.stamp.sec + frames[-1].header.stamp.nanosec * 1e-9
    assert horizon - 0.1 - 2 * sim.app.step_s - 1e-6 <= last <= horizon - 0.1
    later = [f for f in frames if f.header.stamp.sec >= 1]  # history exists after the first second
    assert len(later) > 150
    values = np.array([f.values for f in later])
    quality = np.array([f.quality for f in later])
    assert np.isfinite(values).all(), "a published frame has a missing value"
    assert (quality == PmuFrame.QUALITY_REPAIRED_MINIMAL_ERROR).mean() > 0.1  # drops were repaired
    stats = core.diagnostics()
    streams = getattr(sim.plant, "plant", sim.plant).fleet.streams  # the plant's PMUs
    for pid, s in streams.items():  # the supervisor sees the streams' own losses, and no more
        assert abs(stats[f"pmu.{pid}.drop_rate"] - s.stats.drop_rate) < 0.01, pid
    drop = np.mean([v for k, v in stats.items() if k.endswith(".drop_rate")])
    assert 0.15 < drop < 0.30


def test_malformed_sample_is_dropped_with_a_diagnostic(ros, repo, tac_keys):
    from diagnostic_msgs.msg import DiagnosticArray

    from tac_msgs.msg import PmuSample

    _, sup = _nodes(ros, repo, tac_keys, "per_pmu")
    probe = ros.node("probe")
    diags = []
    probe.create_subscription(DiagnosticArray, "/diagnostics", diags.append, 100)
    pub = probe.create_publisher(PmuSample, "/grid/pmu/pmu6", 10)
    # on the graph's clock (before it, samples are not taken: see below)
    assert ros.spin_until(lambda: pub.get_subscription_count() > 0
                          and sup.get_clock().now().nanoseconds > 0, 10.0)
    bad = PmuSample(bus=6, flow_ids=["6-7", "5-6"], flow_mw=[1.0])
    bad.header.frame_id = "pmu6"
    assert ros.spin_until(lambda: any("1 flows for 2 flow ids" in d.status[0].message
                                      for d in diags) or pub.publish(bad) or False, 5.0)


def test_a_bad_batch_entry_costs_that_entry_and_a_broken_batch_all(ros, repo, tac_keys):
    """One PmuBatch with a good sample and a bad one: the bad one is dropped, named by its
    index and PMU, the good one taken; a batch whose arrays disagree is dropped whole."""
    from diagnostic_msgs.msg import DiagnosticArray

    from tac_msgs.msg import PmuBatch
    from tac_ros import qos

    sim, sup = _nodes(ros, repo, tac_keys)
    probe = ros.node("probe")
    diags = []
    probe.create_subscription(DiagnosticArray, "/diagnostics", diags.append, 100)
    pub = probe.create_publisher(PmuBatch, "/grid/pmu_batch", qos.LOCKSTEP)
    assert ros.spin_until(lambda: pub.get_subscription_count() > 0 and sim.plant.t > 0.5, 20.0)
    pmu6 = sup.pmus["pmu6"]
    t = sim.plant.t
    sec, ns = int(t), int((t - int(t)) * 1e9)
    good = 2**40
    m = PmuBatch(pmu_ids=["pmu6", "pmu6"], stamp_sec=[sec, sec], stamp_nanosec=[ns, ns],
                 seq=[good, good + 1], bus=[pmu6.bus, pmu6.bus], frequency_hz=[60.0, 60.0],
                 rocof_hz_s=[0.0, 0.0], voltage_pu=[1.0, 1.0], voltage_angle_rad=[0.0, 0.0],
                 stat=[0, 0], flow_count=[len(pmu6.flows), 1],
                 flow_ids=[*pmu6.flows, "no-such-line"], flow_mw=[1.0] * (len(pmu6.flows) + 1))
    m.header.stamp.sec, m.header.stamp.nanosec = sec, ns
    from tac.runtime.auth import PMU_BATCH, load_signer, sign_message

    sign_message(load_signer(tac_keys.private("plant")), PMU_BATCH, m)  # as the plant

    def said(text):
        return any(text in s.message for d in diags for s in d.status)
    # best effort: published until it arrives (the reader may match this writer a little later)
    assert ros.spin_until(lambda: said("sample 1 (PMU pmu6): flow ids ['no-such-line']")
                          or pub.publish(m) or ros.spin_for(0.05) or False, 5.0)
    st = sup.sup.pmu_stats[list(sup.pmus).index("pmu6")]
    assert st.max_seq >= good  # the good entry was taken
    assert not said("sample 0 (PMU pmu6)")
    broken = PmuBatch(pmu_ids=["pmu6"], stamp_sec=[sec], stamp_nanosec=[ns], seq=[1, 2])
    broken.header.stamp.sec = sec
    assert ros.spin_until(lambda: said("2 seq for 1 samples")
                          or pub.publish(broken) or ros.spin_for(0.05) or False, 5.0)


def test_the_plant_publishes_a_pmu_topic_only_while_someone_listens(ros, repo, tac_keys):
    """Every step's samples go out in one PmuBatch; a PMU's own topic carries its samples only
    while it has a subscriber (a recorder, a viewer, a supervisor reading per-PMU topics)."""
    from tac_msgs.msg import PmuBatch, PmuSample
    from tac_ros import qos

    sim, _ = _nodes(ros, repo, tac_keys)
    calls = {pid: 0 for pid in ("pmu6", "pmu7")}
    for pid in calls:
        real = sim.pmu_pubs[pid].publish
        sim.pmu_pubs[pid].publish = lambda m, p=pid, f=real: (calls.__setitem__(p, calls[p] + 1),
                                                              f(m))
    probe = ros.node("probe")
    got, batches = [], []
    probe.create_subscription(PmuSample, "/grid/pmu/pmu6", got.append, qos.PMU)
    probe.create_subscription(PmuBatch, "/grid/pmu_batch", batches.append, qos.PMU)
    assert ros.spin_until(lambda: sim.done, 30.0)
    assert got and calls["pmu6"] >= len(got) and calls["pmu7"] == 0
    assert any("pmu7" in b.pmu_ids for b in batches)


def test_samples_before_the_first_clock_are_counted_not_reported_as_ahead(ros, repo, tac_keys):
    """A supervisor started into a running graph gets samples before its first /clock (its sim
    time reads 0): not taken, no "ahead" drop per sample; once the clock comes it takes them."""
    from rosgraph_msgs.msg import Clock

    from tac.pmu import PmuSample as CoreSample
    from tac.runtime.auth import PMU_BATCH, load_signer, sign_message
    from tac.runtime.pmu_batch import pack
    from tac_msgs.msg import PmuBatch
    from tac_ros import qos
    from tac_ros.convert import to_stamp
    from tac_supervisor.supervisor_node import SupervisorNode

    sup = ros.add(SupervisorNode(context=ros.context, parameter_overrides=[
        Parameter("case", value="kundur"), Parameter("use_sim_time", value=True),
        *_keys(tac_keys, "supervisor")]))
    plant = load_signer(tac_keys.private("plant"))
    c = sup.pmus["pmu6"]
    probe = ros.node("probe")
    pub = probe.create_publisher(PmuBatch, "/grid/pmu_batch", qos.PMU)
    clock = probe.create_publisher(Clock, "/clock", qos.CLOCK)
    assert ros.spin_until(lambda: pub.get_subscription_count() > 0)
    ros.spin_for(0.5)

    def batch(t):
        s = CoreSample(c.pmu_id, int(t * 60), c.bus, t, 60.0, 0.0, 1.0, 0.0, tuple(c.flows),
                       np.ones(len(c.flows)))
        return sign_message(plant, PMU_BATCH, pack([s], t, PmuBatch()))
    assert ros.spin_until(lambda: sup.app.before_clock >= 3 or pub.publish(batch(41.0)) or False, 5.0)
    assert sup.diag.dropped == 0 and sup.samples_in >= 3
    clock.publish(Clock(clock=to_stamp(41.05)))
    assert ros.spin_until(lambda: sup.get_clock().now().nanoseconds > 0, 5.0)
    assert ros.spin_until(lambda: sup.app.before_clock == 0 or pub.publish(batch(41.0167)) or False,
                          5.0)
    st = sup.sup.pmu_stats[list(sup.pmus).index("pmu6")]
    assert st.received + st.late >= 1 and sup.diag.dropped == 0
