"""/diagnostics for the nodes: dropped messages are reported, never raised."""

from __future__ import annotations

import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from tac.runtime import topics
from tac.runtime.refusal_log import RefusalLog
from tac_ros import qos


class Diagnostics:
    def __init__(self, node, name: str | None = None) -> None:
        self.node = node
        self.name = name or node.get_fully_qualified_name()
        self.pub = node.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, qos.RELIABLE)
        self.dropped = 0
        self.refusals = RefusalLog()  #: refused by authentication, rate-limited reports
        self._clock_reported: set[str] = set()

    def status(self, level: int | bytes, message: str, values: dict | None = None,
               part: str = "") -> DiagnosticStatus:
        """A status of this node (``part``: of one of its components, e.g. a DC). ``level``: 0-3
        or DiagnosticStatus.OK/WARN/ERROR/STALE (a ``byte`` field: an int is converted)."""
        if isinstance(level, int):
            level = bytes([level])
        st = DiagnosticStatus(level=level, name=f"{self.name}: {part}" if part else self.name,
                              message=message, hardware_id=part or self.node.get_name())
        st.values = [KeyValue(key=str(k), value=str(v)) for k, v in (values or {}).items()]
        return st

    def publish(self, level: int | bytes, message: str, values: dict | None = None) -> None:
        self.publish_all([self.status(level, message, values)])

    def publish_all(self, statuses: list[DiagnosticStatus]) -> None:
        arr = DiagnosticArray(status=statuses)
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

    @property
    def rejected(self) -> int:
        """Messages refused by authentication so far (reported or held)."""
        return self.refusals.total

    def refused(self, topic: str, reason: str) -> None:
        """A message failed authentication (unsigned, forged, replayed, stale ...) and was
        refused: counted; ERROR in the log and on /diagnostics with the topic, the reason and
        the count, at most once per topic every few seconds (tac.runtime.refusal_log)."""
        text = self.refusals.offer(topic, reason, time.monotonic())
        if text is None:
            return
        self.node.get_logger().error(text)
        self.publish(DiagnosticStatus.ERROR, text,
                     {"topic": topic, "reason": reason, "rejected_total": self.rejected})

    def stamp_ok(self, topic: str, stamp_s: float, now_s: float) -> bool:
        """False (message dropped, ERROR in the log and on /diagnostics, once per topic) when the
        stamp and this node's clock are not the same time base (sim vs wall time)."""
        from tac.runtime.clock import clock_mismatch

        why = clock_mismatch(stamp_s, now_s)
        if why is None:
            return True
        self.clock_mismatch(topic, why)
        return False

    def clock_mismatch(self, topic: str, why: str) -> None:
        """A message on another time base was dropped: counted, ERROR in the log once per
        topic and on /diagnostics each time."""
        self.dropped += 1
        if topic not in self._clock_reported:
            self._clock_reported.add(topic)
            self.node.get_logger().error(f"{topic}: {why}")
        self.publish(DiagnosticStatus.ERROR, f"{topic}: {why}",
                     {"topic": topic, "dropped_total": self.dropped})
