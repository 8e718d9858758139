"""The IBR agent node in an in-process executor: latency, out of service, malformed commands."""

from __future__ import annotations

import time

import pytest
from rclpy.parameter import Parameter

pytestmark = pytest.mark.ros


def _agent(ros, **params):
    from tac_ibr_agents.ibr_agent_node import IbrAgentNode

    overrides = [Parameter(k, value=v) for k, v in {"dc_id": "dc7", **params}.items()]
    return ros.add(IbrAgentNode(context=ros.context, parameter_overrides=overrides))


def _probe(ros):
    from diagnostic_msgs.msg import DiagnosticArray

    from tac_msgs.msg import DcStatus, SwitchCommand

    node = ros.node("probe")
    statuses, diags = [], []
    node.create_subscription(DcStatus, "/ibr/dc7/status", statuses.append, 50)
    node.create_subscription(DiagnosticArray, "/diagnostics", diags.append, 50)
    pub = node.create_publisher(SwitchCommand, "/ibr/dc7/q_cmd", 10)
    return node, pub, statuses, diags


def _cmd(node, q, dc="dc7", decision=1):
    from tac_msgs.msg import SwitchCommand

    m = SwitchCommand(decision_id=decision, dc_id=dc, q=q)
    m.header.stamp = node.get_clock().now().to_msg()
    return m


def test_command_applied_after_injected_latency(ros):
    _agent(ros, command_latency="0.3")
    node, pub, statuses, _ = _probe(ros)
    assert ros.spin_until(lambda: pub.get_subscription_count() > 0 and statuses)
    t0 = time.monotonic()
    pub.publish(_cmd(node, 1.0))
    assert ros.spin_until(lambda: statuses[-1].applied_q == 1.0, 5.0)
    waited = time.monotonic() - t0
    assert 0.25 <= waited < 2.0
    assert statuses[-1].decision_id == 1
    assert statuses[-1].command_latency_s == pytest.approx(0.3, abs=0.02)


def test_out_of_service_agent_reports_and_ignores(ros):
    from tac_msgs.srv import SetInService

    _agent(ros)
    node, pub, statuses, _ = _probe(ros)
    cli = node.create_client(SetInService, "/ibr/dc7/set_in_service")
    assert ros.spin_until(lambda: cli.service_is_ready() and pub.get_subscription_count() > 0)
    fut = cli.call_async(SetInService.Request(in_service=False))
    assert ros.spin_until(fut.done)
    assert fut.result().success
    pub.publish(_cmd(node, 1.0))
    ros.spin_for(0.3)
    assert statuses and not statuses[-1].in_service and statuses[-1].applied_q == 0.0


@pytest.mark.parametrize(("q", "dc", "reason"), [(0.5, "dc7", "not 0 or 1"),
                                                 (float("nan"), "dc7", "not 0 or 1"),
                                                 (1.0, "other", "is not 'dc7'")])
def test_malformed_command_is_dropped_with_a_diagnostic(ros, q, dc, reason):
    _agent(ros)
    node, pub, statuses, diags = _probe(ros)
    assert ros.spin_until(lambda: pub.get_subscription_count() > 0)
    pub.publish(_cmd(node, q, dc))
    assert ros.spin_until(lambda: any(reason in d.status[0].message for d in diags), 3.0)
    ros.spin_for(0.2)
    assert all(s.applied_q == 0.0 for s in statuses)
