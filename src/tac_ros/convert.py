"""Conversions between ROS messages and core values (times in float seconds)."""

from __future__ import annotations

import math

from builtin_interfaces.msg import Time

from tac.runtime.clock import stamp_s

to_seconds = stamp_s  #: a builtin_interfaces/Time in seconds (tac.runtime.clock.stamp_s)


def to_stamp(t: float) -> Time:
    if not math.isfinite(t) or t < 0:
        raise ValueError(f"cannot stamp time {t!r}")
    sec = int(math.floor(t))
    nsec = int(round((t - sec) * 1e9))
    if nsec >= 1_000_000_000:
        sec, nsec = sec + 1, nsec - 1_000_000_000
    return Time(sec=sec, nanosec=nsec)


def now_s(node) -> float:
    """The node's clock (sim time when use_sim_time) in seconds."""
    return node.get_clock().now().nanoseconds * 1e-9


def stamp_of_ns(ns: int) -> Time:
    """The Time of ``ns`` nanoseconds (a record's ``stamp_ns``)."""
    if ns < 0:
        raise ValueError(f"cannot stamp time {ns} ns")
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)
