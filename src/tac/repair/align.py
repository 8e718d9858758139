"""Alignment of asynchronous PMU samples into frames by measurement time (openPDC-style).

A sample belongs to slot ``k = round(stamp * fps)`` (frame time ``T = k / fps``). The frame of
slot ``k`` is published by :meth:`FrameAligner.poll` once ``now >= T + lag``, with whatever has
arrived; every slot from the first one onwards is published, in order, even if empty. The first
slot is the earliest stamped sample received before the first frame goes out. A sample
for a slot already published is *late*; one stamped more than ``lead_time`` ahead of ``now`` is
*future* (a PMU clock gone wrong) and rejected. A clock skew under half a reporting period
still lands in the right slot (its values are then slightly misaligned, as on a real PDC); a
larger one lands in a neighbouring slot.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

__all__ = ["Entry", "FrameAligner", "ACCEPTED", "LATE", "FUTURE", "DUPLICATE"]

ACCEPTED, LATE, FUTURE, DUPLICATE = "accepted", "late", "future", "duplicate"


@dataclass(slots=True)
class Entry:
    source: int  # PMU index
    stamp: float
    arrival: float
    payload: Any


class FrameAligner:
    def __init__(
        self,
        fps: int,
        lag: float,
        lead_time: float = 1.0,
        max_gap: float = 10.0,
    ) -> None:
        self.fps = fps
        self.lag = lag
        self.lead_time = lead_time
        self.max_gap_frames = max(1, int(round(max_gap * fps)))
        self.next_slot: int | None = None  # first slot not yet published
        self.pending: dict[int, dict[int, Entry]] = {}
        self.published = False
        self.skipped = 0  # empty slots jumped over after a long silence

    def slot_of(self, stamp: float) -> int:
        return int(round(stamp * self.fps))

    def time_of(self, slot: int) -> float:
        return slot / self.fps

    def _open_slot(self, now: float) -> int:
        """First slot whose deadline is still in the future at ``now``."""
        return math.floor((now - self.lag) * self.fps + 1e-9) + 1

    def push(self, source: int, stamp: float, now: float, payload: Any) -> tuple[str, int]:
        """File one sample; returns ``(outcome, slot)``."""
        k = self.slot_of(stamp)
        if k / self.fps > now + self.lead_time:
            return FUTURE, k
        if self.next_slot is None:
            self.next_slot = k
        elif k < self.next_slot and not self.published and k >= self._open_slot(now):
            self.next_slot = k  # nothing out yet: start earlier while that deadline is ahead
        if k < self.next_slot:
            return LATE, k
        row = self.pending.setdefault(k, {})
        if source in row:
            return DUPLICATE, k
        row[source] = Entry(source, stamp, now, payload)
        return ACCEPTED, k

    def poll(self, now: float) -> list[tuple[int, dict[int, Entry]]]:
        """Frames whose deadline has passed, oldest first, as ``(slot, {source: entry})``."""
        if self.next_slot is None:
            return []
        last = self._open_slot(now) - 1
        if last - self.next_slot >= self.max_gap_frames and not self.pending:
            jump = last - self.max_gap_frames + 1
            self.skipped += jump - self.next_slot
            self.next_slot = jump
        out = []
        while self.next_slot <= last:
            out.append((self.next_slot, self.pending.pop(self.next_slot, {})))
            self.next_slot += 1
        if out:
            self.published = True
        return out

    def is_open(self, slot: int) -> bool:
        return self.next_slot is None or slot >= self.next_slot
