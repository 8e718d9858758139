"""Parameters while a node runs: structural ones are read-only (a set is refused with the
reason), tunable ones (lag time, injected latencies, in_service) take effect, descriptors carry
descriptions and ranges."""

from __future__ import annotations

import pytest
from rclpy.parameter import Parameter

pytestmark = pytest.mark.ros


def _set(ros, probe, target, **values):
    from rclpy.parameter_client import AsyncParameterClient

    client = AsyncParameterClient(probe, target)
    assert ros.spin_until(client.services_are_ready, 10.0)
    fut = client.set_parameters([Parameter(k, value=v) for k, v in values.items()])
    assert ros.spin_until(fut.done, 10.0)
    return fut.result().results


def test_read_only_refused_tunable_applied(ros, tac_keys):
    from tac_ibr_agents.ibr_agent_node import IbrAgentNode
    from tac_supervisor.supervisor_node import SupervisorNode

    sup = ros.add(SupervisorNode(context=ros.context, parameter_overrides=[
        Parameter(k, value=v) for k, v in tac_keys.params("supervisor").items()]))
    agent = ros.add(IbrAgentNode(context=ros.context, parameter_overrides=[
        Parameter("dc_id", value="dc7"),
        *[Parameter(k, value=v) for k, v in tac_keys.params("dc7").items()]]))
    probe = ros.node("param_probe")
    (r,) = _set(ros, probe, "/supervisor", repair_method="none")
    assert not r.successful and "read-only" in r.reason
    assert sup.params.repair_method == "minimal-error"
    (r,) = _set(ros, probe, "/supervisor", lag_time_s=0.25)
    assert r.successful, r.reason
    assert sup.sup.cfg.lag == 0.25 and sup.sup.aligner.lag == 0.25
    (r,) = _set(ros, probe, "/supervisor", lag_time_s=-1.0)
    assert not r.successful and sup.sup.cfg.lag == 0.25  # out of range: refused, nothing changed
    (r,) = _set(ros, probe, "/ibr_agent", in_service=False)
    assert r.successful and agent.core.in_service is False
    (r,) = _set(ros, probe, "/ibr_agent", command_latency="{kind: fixed, value: 0.2}")
    assert r.successful, r.reason
    assert agent.core.latency.draw(agent.core.rng) == pytest.approx(0.2)
    (r,) = _set(ros, probe, "/ibr_agent", command_latency="{kind: nope}")
    assert not r.successful and "command_latency" in r.reason


def test_descriptors_carry_description_and_range(ros):
    from tac_supervisor.supervisor_node import SupervisorNode

    sup = ros.add(SupervisorNode(context=ros.context, parameter_overrides=[
        Parameter("insecure", value=True)]))
    d = sup.describe_parameter("lag_time_s")
    assert "deadline" in d.description and not d.read_only
    assert d.floating_point_range[0].from_value == 0.0
    d = sup.describe_parameter("case")
    assert d.read_only and "read-only" in d.description
