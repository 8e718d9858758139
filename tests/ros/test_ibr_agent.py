"""The IBR agent node in an in-process executor: latency, out of service, malformed commands,
authenticated commands (tac.runtime.auth): the agent holds the test's public key and the probe
signs as the coordinator does."""

from __future__ import annotations

import time

import pytest
from rclpy.parameter import Parameter

pytestmark = pytest.mark.ros


@pytest.fixture
def signer(tac_keys):
    from tac.runtime.auth import load_signer

    return load_signer(tac_keys.private("coordinator"))


@pytest.fixture
def agent(ros, tac_keys):
    """Factory: an agent of dc7 with its keys from the test's ring (unless given)."""
    from tac_ibr_agents.ibr_agent_node import IbrAgentNode

    def make(**params):
        values = {"dc_id": "dc7", **tac_keys.params("dc7"), **params}
        overrides = [Parameter(k, value=v) for k, v in values.items()]
        return ros.add(IbrAgentNode(context=ros.context, parameter_overrides=overrides))
    return make


def _probe(ros):
    from diagnostic_msgs.msg import DiagnosticArray

    from tac_msgs.msg import DcStatus, SwitchCommand

    node = ros.node("probe")
    statuses, diags = [], []
    node.create_subscription(DcStatus, "/ibr/dc7/status", statuses.append, 50)
    node.create_subscription(DiagnosticArray, "/diagnostics", diags.append, 50)
    pub = node.create_publisher(SwitchCommand, "/ibr/dc7/q_cmd", 10)
    return node, pub, statuses, diags


def _cmd(node, q, dc="dc7", decision=1, signer=None):
    from tac_msgs.msg import SwitchCommand
    from tac_ros.security import sign_command

    m = SwitchCommand(decision_id=decision, dc_id=dc, q=q)
    m.header.stamp = node.get_clock().now().to_msg()
    sign_command(signer, m)
    return m


def test_command_applied_after_injected_latency(ros, agent, signer):
    agent(command_latency="0.3")
    node, pub, statuses, _ = _probe(ros)
    assert ros.spin_until(lambda: pub.get_subscription_count() > 0 and statuses)
    t0 = time.monotonic()
    pub.publish(_cmd(node, 1.0, signer=signer))
    assert ros.spin_until(lambda: statuses[-1].applied_q == 1.0, 5.0)
    waited = time.monotonic() - t0
    assert 0.25 <= waited < 2.0
    assert statuses[-1].decision_id == 1
    assert statuses[-1].command_latency_s == pytest.approx(0.3, abs=0.02)


def test_out_of_service_agent_reports_and_ignores(ros, agent, signer):
    from tac_msgs.srv import SetInService

    agent()
    node, pub, statuses, _ = _probe(ros)
    cli = node.create_client(SetInService, "/ibr/dc7/set_in_service")
    assert ros.spin_until(lambda: cli.service_is_ready() and pub.get_subscription_count() > 0)
    fut = cli.call_async(SetInService.Request(in_service=False))
    assert ros.spin_until(fut.done)
    assert fut.result().success
    pub.publish(_cmd(node, 1.0, signer=signer))
    ros.spin_for(0.3)
    assert statuses and not statuses[-1].in_service and statuses[-1].applied_q == 0.0


@pytest.mark.parametrize(("q", "dc", "reason"), [(0.5, "dc7", "not 0 or 1"),
                                                 (float("nan"), "dc7", "not 0 or 1"),
                                                 (1.0, "other", "is not 'dc7'")])
def test_malformed_command_is_dropped_with_a_diagnostic(ros, agent, signer, q, dc, reason):
    agent()
    node, pub, statuses, diags = _probe(ros)
    assert ros.spin_until(lambda: pub.get_subscription_count() > 0)
    pub.publish(_cmd(node, q, dc, signer=signer))
    assert ros.spin_until(lambda: any(reason in d.status[0].message for d in diags), 3.0)
    ros.spin_for(0.2)
    assert all(s.applied_q == 0.0 for s in statuses)


def _errors(diags, *words):
    from diagnostic_msgs.msg import DiagnosticStatus

    return [s for d in diags for s in d.status if s.level == DiagnosticStatus.ERROR
            and all(w in s.message for w in words)]


def test_unsigned_forged_and_replayed_commands_are_refused_with_an_error(ros, agent, signer):
    from tac.runtime.auth import Signer

    a = agent()
    node, pub, statuses, diags = _probe(ros)
    assert ros.spin_until(lambda: pub.get_subscription_count() > 0 and statuses)
    good = _cmd(node, 1.0, decision=2, signer=signer)
    pub.publish(good)
    assert ros.spin_until(lambda: statuses[-1].applied_q == 1.0, 5.0)
    pub.publish(_cmd(node, 0.0, decision=3))  # unsigned
    pub.publish(_cmd(node, 0.0, decision=3, signer=Signer.generate()))  # another key
    altered = _cmd(node, 1.0, decision=3, signer=signer)
    altered.q = 0.0
    pub.publish(altered)
    pub.publish(good)  # the genuine command, replayed
    pub.publish(_cmd(node, 0.0, decision=1, signer=signer))  # an older decision
    for words in (["unsigned"], ["wrong key id"], ["bad signature"], ["replayed", "decision 2"]):
        assert ros.spin_until(lambda w=words: _errors(diags, "/ibr/dc7/q_cmd", *w), 5.0), words
    # the second replay within the report period is counted, held for the next report
    assert ros.spin_until(lambda: a.diag.rejected == 5, 5.0)
    assert a.diag.refusals.held("/ibr/dc7/q_cmd") == 1
    st = _errors(diags, "replayed")[-1]
    kv = {v.key: v.value for v in st.values}
    assert kv["topic"] == "/ibr/dc7/q_cmd" and kv["rejected_total"] == "4"
    ros.spin_for(0.3)
    assert (a.core.q, a.core.decision_id) == (1.0, 2)  # never applied
    assert statuses[-1].applied_q == 1.0 and statuses[-1].decision_id == 2


def test_an_agent_without_a_key_refuses_to_start_unless_insecure(ros):
    from diagnostic_msgs.msg import DiagnosticArray

    from tac.errors import ConfigError
    from tac_ibr_agents.ibr_agent_node import IbrAgentNode

    with pytest.raises(ConfigError, match="no signing_key and no trusted_keys given.*"
                       "insecure:=true"):
        IbrAgentNode(context=ros.context, parameter_overrides=[Parameter("dc_id", value="dc7")])
    probe = ros.node("probe")
    diags = []
    probe.create_subscription(DiagnosticArray, "/diagnostics", diags.append, 50)
    a = ros.add(IbrAgentNode(context=ros.context, parameter_overrides=[
        Parameter("dc_id", value="dc7"), Parameter("insecure", value=True)]))
    assert a.core.verifier is None
    assert ros.spin_until(lambda: any("insecure" in s.message for d in diags for s in d.status),
                          8.0), "no insecure WARN on /diagnostics"


def test_a_bad_key_file_refuses_to_start_naming_it(ros, tmp_path, tac_keys):
    import shutil

    from tac.errors import ConfigError
    from tac_ibr_agents.ibr_agent_node import IbrAgentNode

    ring = tmp_path / "ring"
    shutil.copytree(tac_keys.dir, ring)
    bad = ring / "coordinator.pub"
    bad.write_text("not a key")
    with pytest.raises(ConfigError, match=f"trusted_keys: public key file {bad}: not a PEM"):
        IbrAgentNode(context=ros.context, parameter_overrides=[
            Parameter("dc_id", value="dc7"), Parameter("signing_key", value=str(ring / "dc7.key")),
            Parameter("trusted_keys", value=str(ring))])
    with pytest.raises(ConfigError, match="signing_key: private key file .*dc7.pub: is a public "
                                          "key; signing_key takes the private key"):
        IbrAgentNode(context=ros.context, parameter_overrides=[
            Parameter("dc_id", value="dc7"), Parameter("signing_key", value=str(ring / "dc7.pub")),
            Parameter("trusted_keys", value=str(ring))])
