"""Keys in the nodes (the policy is tac.runtime.auth; who signs and who checks what is each role
application's: tac.coordinate.app, tac.runtime.agent, tac.runtime.plant_app, tac.repair.app).

Every node takes two key parameters (tac_ros.params.SignedNodeParams): ``signing_key``, its own
private key, which signs what it sends, and ``trusted_keys``, the folder of the graph's public
keys, from which it reads the keys of the senders it takes messages from. :func:`keys_for`
loads them, or says that the node runs insecure (WARN: once in the log, and on /diagnostics
every few seconds); without keys and without ``insecure`` the node refuses to start, naming
what is missing.
"""

from __future__ import annotations

from dataclasses import dataclass

from diagnostic_msgs.msg import DiagnosticStatus

from tac.errors import ConfigError
from tac.runtime.auth import (
    CommandVerifier,
    MessageVerifier,
    SignedKind,
    Signer,
    load_signer,
    load_trusted,
    sign_message,
)

INSECURE_PERIOD_S = 5.0  #: wall s between the /diagnostics WARNs of an insecure node


@dataclass
class NodeKeys:
    """A node's own signer and the public keys it trusts, by sender name."""

    signer: Signer
    trusted: dict[str, object]
    window_s: float

    def verifier(self, kind: SignedKind, senders: list[str]) -> MessageVerifier:
        return MessageVerifier(kind, {s: self.trusted[s] for s in senders}, self.window_s)

    def command_verifier(self, window_s: float) -> CommandVerifier:
        from tac.runtime.auth import KEY_COORDINATOR

        return CommandVerifier(self.trusted[KEY_COORDINATOR], window_s)


def _no_keys(node, name: str, missing: list[str]) -> ConfigError:
    return ConfigError(
        f"node {node.get_fully_qualified_name()}: no {' and no '.join(missing)} given: what "
        f"it sends and takes must be authenticated (tac.runtime.auth). Make the graph's keys "
        f"with `tac keys init --out DIR --case CASE` and give -p signing_key:=DIR/{name}.key -p "
        f"trusted_keys:=DIR (`tac launch` does it from the graph file's keys), or -p "
        f"insecure:=true to run without")


def _insecure(node, diag, what: str) -> None:
    """Said once in the log; on /diagnostics now and every INSECURE_PERIOD_S (a standing
    condition, and a monitor that joins later must see it too)."""
    from rclpy.clock import Clock, ClockType

    msg = f"insecure: {what} (insecure:=true, no keys given)"
    node.get_logger().warning(msg)

    def say() -> None:
        diag.publish(DiagnosticStatus.WARN, msg, {"insecure": True})
    say()
    node.create_timer(INSECURE_PERIOD_S, say, clock=Clock(clock_type=ClockType.STEADY_TIME))


def keys_for(node, diag, p, name: str, trusts: list[str], insecure_means: str
             ) -> NodeKeys | None:
    """The keys of the node that signs as ``name`` and takes messages from ``trusts`` (names of
    the ring: tac.runtime.auth.ring_names), from its parameters ``p``; None when insecure
    (``insecure_means``: what that leaves open, said in the WARN)."""
    missing = [k for k in ("signing_key", "trusted_keys") if not getattr(p, k)]
    if missing:
        if p.insecure and len(missing) == 2:
            _insecure(node, diag, insecure_means)
            return None
        raise _no_keys(node, name, missing)
    fqn = node.get_fully_qualified_name()
    try:
        signer = load_signer(p.signing_key)
    except ConfigError as exc:
        raise ConfigError(f"node {fqn}: signing_key: {exc}") from None
    try:
        trusted = load_trusted(p.trusted_keys, trusts)
    except ConfigError as exc:
        raise ConfigError(f"node {fqn}: trusted_keys: {exc}") from None
    return NodeKeys(signer, trusted, getattr(p, "auth_window_s", 0.0))


def trusted_for(node, diag, p, trusts: list[str], insecure_means: str) -> dict | None:
    """The public keys of ``trusts`` for a node that only checks (it signs nothing: c37_server),
    from its ``trusted_keys``; None when insecure (WARN)."""
    if not p.trusted_keys:
        if p.insecure:
            _insecure(node, diag, insecure_means)
            return None
        raise ConfigError(
            f"node {node.get_fully_qualified_name()}: no trusted_keys given: what it takes must "
            f"carry its sender's signature (-p trusted_keys:=DIR, the graph's key folder: `tac "
            f"keys init`), or -p insecure:=true to run without")
    try:
        return load_trusted(p.trusted_keys, trusts)
    except ConfigError as exc:
        raise ConfigError(f"node {node.get_fully_qualified_name()}: trusted_keys: {exc}") from None


def signed(convert, keys: NodeKeys | None, kind: SignedKind):
    """A converter (record -> message) whose messages are signed as ``kind`` with the node's
    key (unsigned when insecure)."""
    signer = keys.signer if keys is not None else None
    return lambda record: sign_message(signer, kind, convert(record))


def sign_command(signer: Signer | None, msg) -> None:
    """Fill a SwitchCommand message's key_id and signature (header.stamp set first): a command
    sent by hand or by a test as the coordinator would (the coordinator itself signs its
    records, tac.coordinate.app)."""
    from tac.runtime.auth import stamp_ns

    if signer is None:
        return
    msg.key_id = signer.key_id
    msg.signature = signer.sign_command(msg.decision_id, msg.dc_id, msg.q,
                                        stamp_ns(msg.header.stamp.sec, msg.header.stamp.nanosec))
