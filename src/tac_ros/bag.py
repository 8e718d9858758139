"""rosbag2 bags of the TAC graph, through `rosbags` (pure Python; no ros2bag wheel exists).

* :class:`BagRecorder` subscribes (serialized, no deserialisation cost) to every tac topic and
  /clock, and writes an MCAP rosbag2 bag (metadata.yaml, version 9) stamped in the node's clock
  (sim time under use_sim_time), openable by `ros2 bag info` and Foxglove.
* :class:`BagPlayer` republishes a bag with its original timing (scaled by a rate factor),
  /clock included, so a lone node replays a run exactly as it saw it.
"""

from __future__ import annotations

import importlib
import time
from dataclasses import dataclass
from pathlib import Path

from rclpy.node import Node
from rosbags.rosbag2 import Reader, StoragePlugin, Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from tac.errors import ArtifactError
from tac_ros import qos, topics
from tac_ros.workspace import install_prefix

DEFAULT_PREFIXES = ("/grid/", "/supervisor/", "/coordinator/", "/ibr/", topics.CLOCK,
                    topics.DIAGNOSTICS)


def typestore():
    """Jazzy's standard types plus tac_msgs, registered from the installed .msg text."""
    store = get_typestore(Stores.ROS2_JAZZY)
    msg_dir = install_prefix() / "share" / "tac_msgs" / "msg"
    if not msg_dir.is_dir():
        raise ArtifactError(f"{msg_dir}: tac_msgs not built (run `make setup`)")
    types = {}
    for f in sorted(msg_dir.glob("*.msg")):
        types.update(get_types_from_msg(f.read_text(), f"tac_msgs/msg/{f.stem}"))
    store.register(types)
    return store


def message_class(type_name: str):
    """'tac_msgs/msg/PmuSample' -> the rclpy message class."""
    pkg, kind, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.{kind}"), name)


def _qos_for(topic: str):
    if topic.startswith("/grid/pmu/"):
        return qos.PMU
    if topic == topics.DECISION:
        return qos.LATCHED
    return qos.RELIABLE


class BagRecorder:
    """Attach to `node`; call :meth:`discover` periodically (it is on a timer) and :meth:`close`."""

    def __init__(self, node: Node, path: str | Path, prefixes=DEFAULT_PREFIXES,
                 discover_period_s: float = 0.5) -> None:
        self.node, self.path, self.prefixes = node, Path(path), tuple(prefixes)
        self.store = typestore()
        self.writer = Writer(self.path, version=9, storage_plugin=StoragePlugin.MCAP)
        self.writer.open()
        self.conns: dict[str, object] = {}
        self.subs = []
        self.count = 0
        self._timer = node.create_timer(discover_period_s, self.discover)
        self.discover()

    def discover(self) -> None:
        for name, types in self.node.get_topic_names_and_types():
            if name in self.conns or not name.startswith(self.prefixes) or len(types) != 1:
                continue
            typ = types[0]
            try:
                cls = message_class(typ)
            except (ImportError, AttributeError, ValueError):
                continue
            self.conns[name] = self.writer.add_connection(name, typ, typestore=self.store)
            self.subs.append(self.node.create_subscription(
                cls, name, lambda data, n=name: self._write(n, data), _qos_for(name), raw=True))

    def _write(self, topic: str, data: bytes) -> None:
        self.writer.write(self.conns[topic], self.node.get_clock().now().nanoseconds, data)
        self.count += 1

    def close(self) -> None:
        self.node.destroy_timer(self._timer)
        for s in self.subs:
            self.node.destroy_subscription(s)
        self.writer.close()


@dataclass
class BagMessage:
    topic: str
    msgtype: str
    t_ns: int
    data: bytes


def read_bag(path: str | Path, topics_filter: list[str] | None = None) -> list[BagMessage]:
    path = Path(path)
    if not (path / "metadata.yaml").is_file():
        raise ArtifactError(f"{path}: not a rosbag2 bag (no metadata.yaml)")
    with Reader(path) as reader:
        conns = [c for c in reader.connections if not topics_filter or c.topic in topics_filter]
        return [BagMessage(c.topic, c.msgtype, t, bytes(raw))
                for c, t, raw in reader.messages(connections=conns)]


def decode(msg: BagMessage, store=None):
    """Deserialise a recorded message into the rclpy message class (via rclpy's own CDR)."""
    from rclpy.serialization import deserialize_message

    return deserialize_message(msg.data, message_class(msg.msgtype))


class BagPlayer:
    """Republish `messages` from `node` with their original spacing divided by `rate`."""

    def __init__(self, node: Node, messages: list[BagMessage], rate: float = 1.0) -> None:
        if rate <= 0:
            raise ValueError(f"rate must be > 0, got {rate}")
        self.node, self.messages, self.rate = node, messages, rate
        self.pubs = {}
        for m in messages:
            if m.topic not in self.pubs:
                self.pubs[m.topic] = node.create_publisher(message_class(m.msgtype), m.topic,
                                                           _qos_for(m.topic))

    def wait_for_subscribers(self, topics_needed: list[str], timeout: float, spin) -> bool:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if all(self.pubs[t].get_subscription_count() > 0 for t in topics_needed if t in self.pubs):
                return True
            spin(0.05)
        return False

    def play(self, spin) -> int:
        """Publish everything; `spin(seconds)` keeps the caller's executor turning while waiting."""
        if not self.messages:
            return 0
        t0_bag, t0_wall = self.messages[0].t_ns, time.monotonic()
        for m in self.messages:
            due = t0_wall + (m.t_ns - t0_bag) * 1e-9 / self.rate
            while (left := due - time.monotonic()) > 0:
                spin(min(left, 0.01))
            self.pubs[m.topic].publish(m.data)
        spin(0.05)
        return len(self.messages)
