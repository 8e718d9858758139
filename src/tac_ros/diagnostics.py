"""/diagnostics for the nodes: dropped messages are reported, never raised."""

from __future__ import annotations

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from tac_ros import qos, topics


class Diagnostics:
    def __init__(self, node, name: str | None = None) -> None:
        self.node = node
        self.name = name or node.get_fully_qualified_name()
        self.pub = node.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, qos.RELIABLE)
        self.dropped = 0

    def publish(self, level: int, message: str, values: dict | None = None) -> None:
        st = DiagnosticStatus(level=level, name=self.name, message=message,
                              hardware_id=self.node.get_name())
        st.values = [KeyValue(key=str(k), value=str(v)) for k, v in (values or {}).items()]
        arr = DiagnosticArray(status=[st])
        arr.header.stamp = self.node.get_clock().now().to_msg()
        self.pub.publish(arr)

    def ok(self, message: str, values: dict | None = None) -> None:
        self.publish(DiagnosticStatus.OK, message, values)

    def dropped_message(self, topic: str, reason: str) -> None:
        """A malformed message was dropped: warn in the log and on /diagnostics."""
        self.dropped += 1
        self.node.get_logger().warning(f"dropped message on {topic}: {reason}")
        self.publish(DiagnosticStatus.WARN, f"dropped message on {topic}: {reason}",
                     {"topic": topic, "reason": reason, "dropped_total": self.dropped})
