"""Runs a role application's effects (tac.runtime.effects) on a node: the one place where a
ROS-free application meets rclpy. Publish hands the record to the node's sink for its topic
(:func:`publish_as`: turned into its message and published); Log goes to the
node's logger; Report, Reports, Dropped and ClockMismatch go to /diagnostics
(tac_ros.diagnostics.Diagnostics, which counts the drops); After is a one-shot timer on the
node's clock (sim time)."""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping
from typing import Any

from tac.runtime.effects import (
    After,
    ClockMismatch,
    Dropped,
    Level,
    Log,
    Publish,
    Refused,
    Report,
    Reports,
)
from tac_ros.convert import now_s


def publish_as(pub, convert: Callable) -> Callable[[Any], None]:
    """A sink that publishes ``convert(record)`` on ``pub`` (looked up at each call, so a test
    may wrap ``pub.publish``)."""
    return lambda record: pub.publish(convert(record))


class EffectRunner:
    def __init__(self, node, diag, sinks: Mapping[str, Callable[[Any], None]]) -> None:
        self.node, self.diag, self.sinks = node, diag, sinks
        self._keyed: dict[str, object] = {}  # After.key -> its pending timer

    def __call__(self, effects: Iterable) -> None:
        for e in effects:
            if isinstance(e, Publish):
                self.sinks[e.topic](e.record)
            elif isinstance(e, Log):
                self._log(e.level, e.text)
            elif isinstance(e, Report):
                self.diag.publish_all([self._status(e)])
            elif isinstance(e, Reports):
                self.diag.publish_all([self._status(r) for r in e.statuses])
            elif isinstance(e, Dropped):
                self.diag.dropped_message(e.topic, e.reason)
            elif isinstance(e, ClockMismatch):
                self.diag.clock_mismatch(e.topic, e.reason)
            elif isinstance(e, Refused):
                self.diag.refused(e.topic, e.reason)
            elif isinstance(e, After):
                self._after(e)
            else:
                raise TypeError(f"not an effect: {e!r}")

    def _status(self, r: Report):
        return self.diag.status(int(r.level), r.text, dict(r.values), part=r.part)

    def _log(self, level: Level, text: str) -> None:
        # one call site per severity: rclpy refuses another severity from a call site it has
        # logged from ("Logger severity cannot be changed between calls")
        log = self.node.get_logger()
        if level == Level.OK:
            log.info(text)
        elif level == Level.WARN:
            log.warning(text)
        else:
            log.error(text)

    def _after(self, e: After) -> None:
        if e.key and e.key in self._keyed:  # a re-arm replaces the pending timer
            self.node.destroy_timer(self._keyed.pop(e.key))
        timer = None

        def fire() -> None:
            self.node.destroy_timer(timer)
            if e.key and self._keyed.get(e.key) is timer:
                del self._keyed[e.key]
            self(e.then(now_s(self.node)))
        timer = self.node.create_timer(e.delay_s, fire)
        if e.key:
            self._keyed[e.key] = timer
