"""What a role application (tac.coordinate.app.CoordinatorApp, ...) asks its driver to do.

A role application is ROS-free: its handlers take the inputs (a message's fields, the time
``now``) and return a list of effects; a driver runs them. The ROS driver is the node
(tac_ros.effects.EffectRunner: publish, log, /diagnostics, a one-shot sim-time timer); a test
is another (it reads the list). So the policy lives in one place and is tested without rclpy.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from enum import IntEnum
from typing import Any


class Level(IntEnum):
    """A /diagnostics level, by name (diagnostic_msgs/DiagnosticStatus)."""

    OK = 0
    WARN = 1
    ERROR = 2
    STALE = 3


@dataclass(frozen=True)
class Log:
    """A line in the node's log."""

    level: Level
    text: str


@dataclass(frozen=True)
class Report:
    """One /diagnostics status of the node (``part``: of one of its components, e.g. a DC)."""

    level: Level
    text: str
    values: Mapping[str, Any] = field(default_factory=dict)
    part: str = ""


@dataclass(frozen=True)
class Reports:
    """Several statuses in one /diagnostics message (one per DC, say)."""

    statuses: tuple[Report, ...]


@dataclass(frozen=True)
class Refusal:
    """An input not taken, on ``topic``, for ``reason``; the kind says how it is reported."""

    topic: str
    reason: str


class Dropped(Refusal):
    """A malformed input was dropped: counted, WARN in the log and on /diagnostics."""


class ClockMismatch(Refusal):
    """An input stamped on another time base (sim vs wall time) was dropped: counted, ERROR in
    the log once per topic and on /diagnostics each time."""


class Refused(Refusal):
    """A message refused by authentication (unsigned, forged, replayed, stale): counted, ERROR
    in the log and on /diagnostics, rate-limited per topic (tac.runtime.refusal_log)."""


@dataclass(frozen=True)
class Publish:
    """Publish ``record`` (a plain value the driver turns into its message) on ``topic``."""

    topic: str
    record: Any


@dataclass(frozen=True)
class After:
    """Call ``then(now)`` once, ``delay_s`` of the node's clock (sim time) from now; it returns
    effects in turn."""

    delay_s: float
    then: Callable[[float], list]
    key: str = ""  #: a keyed timer replaces the pending one of the same key (a re-arm)


Effect = Log | Report | Reports | Dropped | ClockMismatch | Refused | Publish | After
