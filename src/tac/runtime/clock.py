"""Sim time against wall time: a node on the wrong clock is detected and named, never turned into
absurd latencies (sim time starts at 0; wall time is ~1.7e9 s since the epoch)."""

from __future__ import annotations

MISMATCH_S = 1.0e5  #: more than a day between a stamp and the clock: not the same time base


def clock_mismatch(stamp_s: float, now_s: float) -> str | None:
    """Why a message stamped ``stamp_s`` cannot come from this node's clock (``now_s``), or None.

    A zero stamp (sent before sim time started) is never a mismatch."""
    if stamp_s <= 0 or abs(now_s - stamp_s) <= MISMATCH_S:
        return None
    if now_s > stamp_s:
        return (f"clock mismatch: message stamped {stamp_s:.3f} s (sim time) but this node's clock "
                f"reads {now_s:.0f} s (wall time): run it with use_sim_time true, as every node "
                "but grid_sim in this graph")
    return (f"clock mismatch: message stamped {stamp_s:.0f} s (wall time) but this node's clock "
            f"reads {now_s:.3f} s (sim time): the sender runs on wall time; run it with "
            "use_sim_time true")


NS = 1_000_000_000  #: nanoseconds per second


def stamp_s(stamp) -> float:
    """A stamp (``sec``, ``nanosec``: builtin_interfaces/Time or alike) in seconds."""
    return stamp.sec + stamp.nanosec * 1e-9


def to_ns(t: float) -> int:
    """Seconds to integer nanoseconds (a record's stamp)."""
    return int(round(t * NS))
