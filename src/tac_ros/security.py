"""Authenticated commands in the nodes (the policy is tac.runtime.auth; the coordinator signs
in tac.coordinate.app, each agent checks in tac.runtime.agent). :func:`signer_for` /
:func:`verifier_for` load the key a node's parameters name, or say that the node runs insecure (WARN: once in the log, and on /diagnostics every few seconds);
without a key and without ``insecure`` the node refuses to start.
"""

from __future__ import annotations

from diagnostic_msgs.msg import DiagnosticStatus

from tac.errors import ConfigError
from tac.runtime.auth import CommandVerifier, Signer, load_public_key, load_signer, stamp_ns


def _no_key(node, param: str) -> ConfigError:
    return ConfigError(
        f"node {node.get_fully_qualified_name()}: no {param} given: commands must be "
        f"authenticated (tac.runtime.auth). Make a key pair with `tac keys init --out DIR` and "
        f"give -p {param}:=DIR/coordinator.{'key' if param == 'signing_key' else 'pub'} (the "
        f"same pair to the coordinator and every agent; `tac launch` does it from the graph "
        f"file's keys), or -p insecure:=true to run without")


INSECURE_PERIOD_S = 5.0  #: wall s between the /diagnostics WARNs of an insecure node


def _insecure(node, diag, what: str) -> None:
    """Said once in the log; on /diagnostics now and every INSECURE_PERIOD_S (a standing
    condition, and a monitor that joins later must see it too)."""
    from rclpy.clock import Clock, ClockType

    msg = f"insecure: {what} (insecure:=true, no key given)"
    node.get_logger().warning(msg)

    def say() -> None:
        diag.publish(DiagnosticStatus.WARN, msg, {"insecure": True})
    say()
    node.create_timer(INSECURE_PERIOD_S, say, clock=Clock(clock_type=ClockType.STEADY_TIME))


def signer_for(node, diag, path: str, insecure: bool) -> Signer | None:
    """The coordinator's signer from its ``signing_key``; None when insecure."""
    if path:
        try:
            return load_signer(path)
        except ConfigError as exc:
            raise ConfigError(f"node {node.get_fully_qualified_name()}: signing_key: "
                              f"{exc}") from None
    if not insecure:
        raise _no_key(node, "signing_key")
    _insecure(node, diag, "commands and decisions are sent unsigned; agents holding a key "
                          "will refuse them")
    return None


def verifier_for(node, diag, path: str, insecure: bool, window_s: float
                 ) -> CommandVerifier | None:
    """An agent's verifier from its ``verify_key``; None when insecure."""
    if path:
        try:
            return CommandVerifier(load_public_key(path), window_s)
        except ConfigError as exc:
            raise ConfigError(f"node {node.get_fully_qualified_name()}: verify_key: "
                              f"{exc}") from None
    if not insecure:
        raise _no_key(node, "verify_key")
    _insecure(node, diag, "commands are accepted unchecked: anyone on the domain can switch "
                          "this DC")
    return None


def sign_command(signer: Signer | None, msg) -> None:
    """Fill a SwitchCommand message's key_id and signature (header.stamp set first): a command
    sent by hand or by a test as the coordinator would (the coordinator itself signs its
    records, tac.coordinate.app)."""
    if signer is None:
        return
    msg.key_id = signer.key_id
    msg.signature = signer.sign_command(msg.decision_id, msg.dc_id, msg.q,
                                        stamp_ns(msg.header.stamp.sec, msg.header.stamp.nanosec))


def sign_decision(signer: Signer | None, msg) -> None:
    """Fill a CoordinationDecision message's key_id and signature (header.stamp set first)."""
    if signer is None:
        return
    msg.key_id = signer.key_id
    msg.signature = signer.sign_decision(msg.decision_id, msg.event_id, list(msg.dc_ids),
                                         list(msg.q), stamp_ns(msg.header.stamp.sec, msg.header.stamp.nanosec))
