"""The graph -> a Foxglove WebSocket server (foxglove-sdk), for `tac view`.

Every tac topic and /clock is subscribed ``raw=True`` and its CDR bytes are logged unchanged on
a ``cdr`` channel whose ros2msg schema is the installed .msg text (:mod:`.schemas`): nothing is
deserialised or re-serialised in Python. Derived JSON channels beside them: the decision as a
readable summary (:data:`topics.VIEW_DECISION`) and each DC's on/off (:func:`topics.view_dc`),
from the two message kinds decoded here (one decision per event, a few DcStatus per second).

Not slowing the graph: subscriptions are best effort (the decision: reliable, transient local,
keep-last 10, so a late viewer still gets it), so a busy viewer loses messages instead of
holding up a publisher; a topic is subscribed only once a client subscribes to its channel
(:meth:`FoxgloveBridge.sync`; the decision always), and a message logged only while one does; the
SDK queues at most ``backlog`` messages per client and drops the oldest (a slow client never
grows memory). Log times are the node's clock (sim time), and the server advertises the sim
time (Foxglove's ``time`` capability), so a live view and a bag of the run line up.
"""

from __future__ import annotations

import ipaddress
import time
from typing import TYPE_CHECKING

from tac.errors import ConfigError, TacError
from tac.runtime import topics
from tac.runtime.topics import join

if TYPE_CHECKING:
    from rclpy.node import Node

    from tac_ros.diagnostics import Diagnostics
    from tac_ros.params import ViewParams

SERVER_NAME = "tac view"
PREFIXES = ("grid", "supervisor", "coordinator", topics.AGENTS)  #: relative to the graph's ns
SYNC_PERIOD_S = 0.2  #: how soon a topic is subscribed after a client subscribes to its channel


def check_bind(host: str, allow_remote: bool) -> None:
    """Loopback only, unless told otherwise: the protocol has no authentication and the view
    forwards every topic to whoever connects."""
    try:
        loopback = host == "localhost" or ipaddress.ip_address(host).is_loopback
    except ValueError:
        loopback = False  # a host name other than localhost: it may not resolve to loopback
    if not loopback and not allow_remote:
        raise ConfigError(
            f"view: host {host!r} is not a loopback address: the live view has no "
            f"authentication and forwards every topic to whoever connects; keep the default "
            f"127.0.0.1, or set allow_remote:=true (tac view --allow-remote) to serve on "
            f"{host} anyway")


def url(host: str, port: int) -> str:
    return f"ws://{f'[{host}]' if ':' in host else host}:{port}"


class FoxgloveBridge:
    """Attach to ``node``: start the server, discover topics every ``discover_period_s``
    (steady clock), forward; :meth:`close` stops the server."""

    def __init__(self, node: Node, params: ViewParams, diag: Diagnostics) -> None:
        import foxglove
        from foxglove.websocket import Capability
        from rclpy.clock import Clock, ClockType

        check_bind(params.host, params.allow_remote)
        self.node, self.p, self.diag = node, params, diag
        self.ctx = foxglove.Context()
        self.subscribed = 0  #: client subscriptions to channels, all clients
        self.received = self.forwarded = 0
        self._latest: dict[int, bytes | dict] = {}  #: per channel: what a late subscriber gets
        self.channels: dict[str, object] = {}
        self._subs = []
        self._pending: dict[str, tuple] = {}  #: topics advertised, not yet subscribed
        self._dc_state: dict[str, tuple[dict, float]] = {}
        self._t_sent = -1
        ns = node.get_namespace()
        self.prefixes = tuple(join(ns, p) + "/" for p in PREFIXES)
        self.clock_topic = node.resolve_topic_name(topics.CLOCK)
        try:
            self.server = foxglove.start_server(
                name=SERVER_NAME, host=params.host, port=params.port, context=self.ctx,
                capabilities=[Capability.Time], server_listener=self,
                message_backlog_size=params.backlog)
        except Exception as exc:  # noqa: BLE001  (the SDK raises its own kinds: port taken, ...)
            raise ConfigError(f"view: cannot serve on {url(params.host, params.port)}: "
                              f"{exc}") from None
        self.url = url(params.host, self.server.port)
        self.decision = foxglove.Channel(topics.VIEW_DECISION, schema=_json_schema("decision"),
                                         context=self.ctx)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._timer = node.create_timer(params.discover_period_s, self.discover, clock=steady)
        self._sync_timer = node.create_timer(SYNC_PERIOD_S, self.sync, clock=steady)
        self._diag_timer = node.create_timer(params.diagnostics_period_s, self.report,
                                             clock=steady)
        self._t_report, self._n_report = time.monotonic(), 0
        self.discover()

    # -- foxglove ServerListener (called from the SDK's threads) ------------------------------
    def on_subscribe(self, client, channel) -> None:
        self.subscribed += 1
        latest = self._latest.get(channel.id)
        ch = self._by_id.get(channel.id)
        if latest is not None and ch is not None:  # a late subscriber still sees the last one
            ch.log(latest, log_time=self._now_ns())

    def on_unsubscribe(self, client, channel) -> None:
        self.subscribed = max(self.subscribed - 1, 0)

    # -- discovery ----------------------------------------------------------------------------
    @property
    def _by_id(self) -> dict[int, object]:
        return {c.id(): c for c in [*self.channels.values(), self.decision]}

    def _wanted(self, name: str) -> bool:
        return name == self.clock_topic or name == topics.DIAGNOSTICS or name.startswith(
            self.prefixes)

    def discover(self) -> None:
        """Advertise a channel for every new topic of the graph; what is subscribed at once is
        the decision only (rare, latched: a late client gets the last one); the rest waits for
        a client (:meth:`sync`)."""
        import foxglove

        from tac_tools.bag import message_class
        from tac_tools.view.schemas import ros2msg_schema

        for name, types in self.node.get_topic_names_and_types():
            if name in self.channels or not self._wanted(name) or len(types) != 1:
                continue
            typ = types[0]
            try:
                cls = message_class(typ)
                schema = foxglove.Schema(name=typ, encoding="ros2msg",
                                         data=ros2msg_schema(typ).encode())
            except (ImportError, AttributeError, ValueError, TacError) as exc:
                self.diag.publish(1, f"not forwarded: {name} [{typ}]: {exc}",
                                  {"topic": name, "type": typ})
                continue
            ch = foxglove.Channel(name, schema=schema, message_encoding="cdr", context=self.ctx)
            self.channels[name] = ch
            watchers = [ch]
            if typ == "tac_msgs/msg/DcStatus" and name.endswith("/status"):
                derived = topics.view_dc(name.rsplit("/", 2)[-2])
                self.channels[derived] = foxglove.Channel(derived, schema=_json_schema("dc"),
                                                          context=self.ctx)
                watchers.append(self.channels[derived])
            elif typ == "tac_msgs/msg/CoordinationDecision":
                watchers = []  # always subscribed
            self._pending[name] = (cls, self._handler(name, typ, ch), watchers)
        self.sync()

    def sync(self) -> None:
        """Subscribe to a topic once a client subscribes to its channel (or its derived one;
        /clock: to any channel), so an unwatched view costs the graph nothing. A subscription,
        once made, stays (tearing it down under the executor could race its queued events)."""
        for name, (cls, handler, watchers) in list(self._pending.items()):
            if name == self.clock_topic:
                wanted = self.subscribed > 0
            else:
                wanted = not watchers or any(c.has_sinks() for c in watchers)
            if wanted:
                del self._pending[name]
                self._subs.append(self.node.create_subscription(
                    cls, name, handler, _qos(name), raw=True))

    def _handler(self, name: str, typ: str, ch):
        if name == self.clock_topic:
            return lambda data: self._on_clock(ch, data)
        if typ == "tac_msgs/msg/CoordinationDecision":
            return lambda data: self._on_decision(ch, data)
        if typ == "tac_msgs/msg/DcStatus" and name.endswith("/status"):
            dc = name.rsplit("/", 2)[-2]
            return lambda data: self._on_status(ch, dc, data)
        return lambda data: self._forward(ch, data)

    # -- forwarding ---------------------------------------------------------------------------
    def _now_ns(self) -> int:
        return self.node.get_clock().now().nanoseconds

    def _forward(self, ch, data: bytes) -> None:
        self.received += 1
        if ch.has_sinks():
            ch.log(data, log_time=self._now_ns())
            self.forwarded += 1

    def _on_clock(self, ch, data: bytes) -> None:
        self._forward(ch, data)
        now = self._now_ns()
        if now != self._t_sent:
            self._t_sent = now
            self.server.broadcast_time(now)

    def _decode(self, name: str, data: bytes, cls):
        from rclpy.serialization import deserialize_message

        try:
            return deserialize_message(data, cls)
        except Exception as exc:  # noqa: BLE001  (rclpy raises several kinds on bad CDR)
            self.diag.dropped_message(name, f"not a {cls.__name__}: {exc}")
            return None

    def _on_decision(self, ch, data: bytes) -> None:
        from tac_msgs.msg import CoordinationDecision
        from tac_tools.view.derived import decision_summary

        self._forward(ch, data)
        self._latest[ch.id()] = data
        msg = self._decode(ch.topic(), data, CoordinationDecision)
        if msg is None:
            return
        summary, why = decision_summary(msg)
        if why is not None:
            return self.diag.dropped_message(ch.topic(), why)
        self._latest[self.decision.id()] = summary
        self.decision.log(summary, log_time=self._now_ns())
        self.node.get_logger().info(summary["text"])

    def _on_status(self, ch, dc: str, data: bytes) -> None:
        from tac_msgs.msg import DcStatus
        from tac_tools.view.derived import dc_on_off

        self._forward(ch, data)
        msg = self._decode(ch.topic(), data, DcStatus)
        if msg is None:
            return
        state, why = dc_on_off(msg, dc)
        if why is not None:
            return self.diag.dropped_message(ch.topic(), why)
        out = self.channels[topics.view_dc(dc)]
        last, t_last = self._dc_state.get(dc, (None, 0.0))
        now = time.monotonic()
        if state != last or now - t_last >= 1.0:  # on change, else at most 1 Hz
            self._dc_state[dc] = (state, now)
            self._latest[out.id()] = state
            out.log(state, log_time=self._now_ns())

    # -- health -------------------------------------------------------------------------------
    def report(self) -> None:
        now = time.monotonic()
        rate = (self.forwarded - self._n_report) / max(now - self._t_report, 1e-9)
        self._t_report, self._n_report = now, self.forwarded
        self.diag.ok(f"serving {self.url}", {
            "url": self.url, "channels": len(self.channels) + 1,
            "subscriptions": self.subscribed, "received_total": self.received,
            "forwarded_total": self.forwarded, "forwarded_per_s": f"{rate:.1f}"})

    def close(self) -> None:
        for t in (self._timer, self._sync_timer, self._diag_timer):
            self.node.destroy_timer(t)
        for s in self._subs:
            self.node.destroy_subscription(s)
        self.server.stop()


def _json_schema(kind: str):
    from tac_tools.view.derived import DC_SCHEMA, DECISION_SCHEMA

    return DECISION_SCHEMA if kind == "decision" else DC_SCHEMA


def _qos(name: str):
    from tac_ros import qos

    return qos.LATCHED if name.endswith("/" + topics.DECISION) else qos.VIEW
