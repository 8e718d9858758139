"""The supervisor node behind the plant node (in-process, sim time): frames stay complete under
20 % random drops plus bursts and latency; malformed samples are dropped with a diagnostic."""

from __future__ import annotations

import numpy as np
import pytest
from rclpy.parameter import Parameter

pytestmark = [pytest.mark.ros, pytest.mark.andes]


def _nodes(ros, repo):
    from tac_grid_sim.grid_sim_node import GridSimNode
    from tac_supervisor.supervisor_node import SupervisorNode

    imp = str(repo / "config" / "pmu" / "impaired.yaml")
    sim = ros.add(GridSimNode(context=ros.context, parameter_overrides=[
        Parameter("case", value="kundur"), Parameter("pmu_config", value=imp),
        Parameter("real_time_factor", value=0.5), Parameter("horizon_s", value=4.0),
        Parameter("fault_bus", value=8)]))
    sup = ros.add(SupervisorNode(context=ros.context, parameter_overrides=[
        Parameter("case", value="kundur"), Parameter("pmu_config", value=imp),
        Parameter("use_sim_time", value=True)]))
    return sim, sup


def test_frames_complete_under_drops(ros, repo):
    from tac_msgs.msg import PmuFrame

    sim, sup = _nodes(ros, repo)
    frames = []
    ros.node("probe").create_subscription(PmuFrame, "/supervisor/frames", frames.append, 500)
    assert ros.spin_until(lambda: sim.done, 120.0)
    ros.spin_for(0.3)
    later = [f for f in frames if f.header.stamp.sec >= 1]  # history exists after the first second
    assert len(later) > 100
    values = np.array([f.values for f in later])
    quality = np.array([f.quality for f in later])
    assert np.isfinite(values).all(), "a published frame has a missing value"
    assert (quality == PmuFrame.QUALITY_REPAIRED_MINIMAL_ERROR).mean() > 0.1  # drops were repaired
    stats = sup.sup.diagnostics()
    drop = np.mean([v for k, v in stats.items() if k.endswith(".drop_rate")])
    assert 0.15 < drop < 0.45


def test_malformed_sample_is_dropped_with_a_diagnostic(ros, repo):
    from diagnostic_msgs.msg import DiagnosticArray

    from tac_msgs.msg import PmuSample

    _, sup = _nodes(ros, repo)
    probe = ros.node("probe")
    diags = []
    probe.create_subscription(DiagnosticArray, "/diagnostics", diags.append, 100)
    pub = probe.create_publisher(PmuSample, "/grid/pmu/pmu6", 10)
    assert ros.spin_until(lambda: pub.get_subscription_count() > 0)
    bad = PmuSample(bus=6, flow_ids=["6-7", "5-6"], flow_mw=[1.0])
    bad.header.frame_id = "pmu6"
    pub.publish(bad)
    assert ros.spin_until(lambda: any("1 flows for 2 flow ids" in d.status[0].message
                                      for d in diags), 5.0)
