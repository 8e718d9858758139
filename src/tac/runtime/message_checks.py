"""Malformed messages at the node boundary: each check says why a message must be dropped, or
None. A node passes the reason to :meth:`tac_ros.diagnostics.Diagnostics.dropped_message` (WARN
in the log and on /diagnostics, counted) and never lets a malformed message reach its core or
raise. What is checked here is shape and plausibility (lengths, ids, finite values, stamps);
a stamp on another time base is :meth:`~tac_ros.diagnostics.Diagnostics.stamp_ok`'s (an ERROR
that says which clock is wrong), so the stamp checks leave such a stamp to it.

The bounds are wide on purpose: they catch what cannot be a measurement or a state (inf,
1e308, an unknown id, a stamp from the future), never a large but real swing.
"""

from __future__ import annotations

import math
from collections.abc import Collection, Iterable, Sequence
from dataclasses import dataclass, field

from tac.runtime.clock import NS, clock_mismatch, stamp_s

#: |value| above this in a PMU sample or frame is no measurement (frequencies are ~60 Hz,
#: flows a few GW, voltages ~1 pu, angles in rad); NaN is a missing value, not malformed
MAX_ABS = 1.0e6
#: an id at or above this cannot have been counted up to (and its successor must fit a uint64)
MAX_ID = 2**63 - 1
#: a stamp or time this far (s) ahead of the receiver's clock is from the future: generous,
#: since a busy node handles a message before the /clock update that preceded it (a replayed
#: bag into a lone node lags more than 1 s), yet a minute is no lag of a graph stepping in
#: 1/30 s steps
AHEAD_S = 60.0
#: PmuFrame.QUALITY_* codes (tac.repair.quality.Quality)
QUALITY_CODES = frozenset({0, 1, 2, 3, 4, 255})
QUALITY_MISSING = 255


def stamp(st, now: float | None = None, ahead_s: float = AHEAD_S) -> str | None:
    """A ``builtin_interfaces/Time`` that no sender of the graph writes: nanoseconds not below
    1e9, negative, or (given the receiver's clock ``now``) more than ``ahead_s`` ahead of it
    (unless the stamp is on another time base altogether: that is ``stamp_ok``'s to report)."""
    if st.nanosec >= NS:
        return f"stamp nanosec {st.nanosec} is not below 1e9"
    if st.sec < 0:
        return f"negative stamp t={stamp_s(st):.9g}s"
    return ahead("stamp", stamp_s(st), now, ahead_s)


def ahead(what: str, t: float, now: float | None, ahead_s: float = AHEAD_S) -> str | None:
    """``t`` more than ``ahead_s`` after ``now`` (a clock mismatch excepted, see :func:`stamp`)."""
    if now is None or t <= now + ahead_s or clock_mismatch(t, now) is not None:
        return None
    return f"{what} t={t:.6g}s is {t - now:.6g}s ahead of this node's clock (t={now:.3f}s)"


def time_value(what: str, t: float) -> str | None:
    """A time field (sim s): finite and not negative."""
    if not math.isfinite(t) or t < 0:
        return f"{what}={t!r} is not a sim time"
    return None


def finite(fields: Iterable[tuple[str, float]]) -> str | None:
    for name, v in fields:
        if not math.isfinite(v):
            return f"{name}={v!r} is not finite"
    return None


def measurement(fields: Iterable[tuple[str, float]], max_abs: float = MAX_ABS) -> str | None:
    """Measured values: NaN (missing) is fine; inf or beyond ``max_abs`` is not a measurement."""
    for name, v in fields:
        if math.isinf(v) or abs(v) > max_abs:
            return f"{name}={v!r} is not a measurement (|value| > {max_abs:g})"
    return None


def duplicates(names: Sequence[str]) -> list[str]:
    seen, dup = set(), []
    for n in names:
        if n in seen and n not in dup:
            dup.append(n)
        seen.add(n)
    return dup


def pmu_sample(msg, pmu_id: str, bus: int, flows: Collection[str]) -> str | None:
    """A PmuSample on the topic of PMU ``pmu_id`` (at ``bus``, metering ``flows``)."""
    return pmu_fields(msg.header.frame_id, msg.bus, msg.flow_ids, msg.flow_mw,
                      (msg.frequency_hz, msg.rocof_hz_s, msg.voltage_pu, msg.voltage_angle_rad),
                      msg.header.stamp, pmu_id, bus, flows)


def pmu_fields(frame_id: str, msg_bus: int, ids: Sequence[str], mw: Sequence[float],
               scalars: Sequence[float], st, pmu_id: str, bus: int,
               flows: Collection[str]) -> str | None:
    """One PMU sample's fields (a PmuSample's, or entry i of a PmuBatch) as PMU ``pmu_id`` (at
    ``bus``, metering ``flows``) sends them: its id and bus, one value per flow id, no flow twice
    or not metered there, measurements, a stamp (``st``: ``.sec``, ``.nanosec``)."""
    if frame_id != pmu_id:
        return f"PMU id {frame_id!r} on the topic of PMU {pmu_id!r}"
    if msg_bus != bus:
        return f"bus {msg_bus}, but PMU {pmu_id} measures bus {bus}"
    if len(ids) != len(mw):
        return f"{len(mw)} flows for {len(ids)} flow ids"
    if len(set(ids)) != len(ids):
        return f"flow ids {duplicates(ids)} given twice"
    unknown = [f for f in ids if f not in flows]
    if unknown:
        return f"flow ids {unknown[:4]} are not metered by PMU {pmu_id} (it meters {sorted(flows)})"
    # the common case without a name formatted per value (3,300 samples/s on WECC-179);
    # NaN fails neither comparison: a missing value, not malformed
    if any(abs(v) > MAX_ABS for v in scalars) or any(abs(v) > MAX_ABS for v in mw):
        return measurement([*zip(("frequency_hz", "rocof_hz_s", "voltage_pu",
                                  "voltage_angle_rad"), scalars, strict=True),
                            *((f"flow[{f}]", v) for f, v in zip(ids, mw, strict=True))])
    return stamp(st)


#: PmuBatch's per-sample arrays (one entry per sample, as many as pmu_ids)
PMU_BATCH_COLUMNS = ("stamp_sec", "stamp_nanosec", "seq", "bus", "frequency_hz", "rocof_hz_s",
                     "voltage_pu", "voltage_angle_rad", "stat", "flow_count")


def pmu_batch(msg, now: float | None = None) -> str | None:
    """A PmuBatch's layout: every per-sample array as long as ``pmu_ids``, the flow counts
    summing to the flow ids and the flow values, a stamp that is a sim time. Each sample's own
    fields are :func:`pmu_fields`' (a bad one costs that sample, not the batch)."""
    n = len(msg.pmu_ids)
    for name in PMU_BATCH_COLUMNS:
        if len(getattr(msg, name)) != n:
            return f"{len(getattr(msg, name))} {name} for {n} samples"
    n_flows = sum(msg.flow_count)
    if len(msg.flow_ids) != n_flows or len(msg.flow_mw) != n_flows:
        return (f"flow counts sum to {n_flows}, but {len(msg.flow_ids)} flow ids and "
                f"{len(msg.flow_mw)} flow values")
    return stamp(msg.header.stamp, now)


def pmu_frame(msg, now: float | None) -> str | None:
    """A PmuFrame: channel names, values and quality flags of one length, no channel twice,
    known flags, NaN only where MISSING, no inf or absurd value, a stamp not in the future."""
    names, values, quality = list(msg.channel_names), list(msg.values), list(msg.quality)
    if len(values) != len(names):
        return f"{len(values)} values for {len(names)} channels"
    if len(quality) != len(names):
        return f"{len(quality)} quality flags for {len(names)} channels"
    dup = duplicates(names)
    if dup:
        return f"channels {dup[:4]} given twice"
    bad = sorted({int(q) for q in quality} - QUALITY_CODES)
    if bad:
        return f"unknown quality flags {bad[:4]}"
    for n, v, q in zip(names, values, quality, strict=True):
        if math.isnan(v) and q != QUALITY_MISSING:
            return f"channel {n} is NaN with quality {q}, not MISSING"
    why = measurement(zip(names, values, strict=True))
    return why or stamp(msg.header.stamp, now)


KIND_APPLIED, KIND_CLEARED = 0, 1  #: FaultEvent.KIND_*


def fault_event(msg, now: float | None, buses: Collection[int] | None = None) -> str | None:
    """A FaultEvent's own content (its order is :class:`FaultEvents`'): a known kind, an event
    id, a bus of the case, times that are sim times in order and not in the future."""
    if msg.kind not in (KIND_APPLIED, KIND_CLEARED):
        return f"unknown FaultEvent kind {msg.kind}"
    if not 0 < msg.event_id <= MAX_ID:
        return f"event id {msg.event_id} is not one the plant gives"
    if buses is not None and msg.bus not in buses:
        return f"bus {msg.bus} is not a bus of the case"
    why = (time_value("fault_time_s", msg.fault_time_s)
           or time_value("clear_time_s", msg.clear_time_s))
    if why:
        return why
    if not msg.clear_time_s > msg.fault_time_s:
        return (f"clear_time_s {msg.clear_time_s!r} is not after fault_time_s "
                f"{msg.fault_time_s!r}")
    why = ahead("fault_time_s", msg.fault_time_s, now)
    if why is None and msg.kind == KIND_CLEARED:  # an APPLIED one announces its clearing time
        why = ahead("clear_time_s", msg.clear_time_s, now)
    return why or stamp(msg.header.stamp, now)


@dataclass
class FaultEvents:
    """The order of a plant's FaultEvents: event ids only move forward (a copy or an older event
    is refused: a replayed APPLIED would reopen a fault that is over), and a clearing answers the
    fault applied, once. :meth:`check` first, :meth:`take` once the event is handled."""

    applied: int = 0  #: the last fault applied (0: none yet)
    cleared: bool = False

    def check(self, kind: int, event_id: int) -> str | None:
        if kind == KIND_APPLIED:
            if event_id <= self.applied:
                what = "a copy of" if event_id == self.applied else "older than"
                return f"fault {event_id} applied: {what} the last fault applied ({self.applied})"
            return None
        if self.applied == 0:
            return None  # the coordinator's own check: no fault applied (joined mid-event)
        if event_id != self.applied:
            return f"clearing of fault {event_id}, but the fault applied is {self.applied}"
        if self.cleared:
            return f"fault {event_id} cleared again"
        return None

    def take(self, kind: int, event_id: int) -> None:
        if kind == KIND_APPLIED:
            self.applied, self.cleared = event_id, False
        else:
            self.cleared = True


def dc_status(msg, dc_id: str, known: Collection[str], now: float | None) -> str | None:
    """A DcStatus on the topic of DC ``dc_id``: its own DC (one of ``known``), q 0 or 1, a
    decision id that can be one, finite values, a stamp not in the future."""
    if msg.dc_id != dc_id:
        if msg.dc_id not in known:
            return f"unknown dc_id {msg.dc_id!r}"
        return f"dc_id {msg.dc_id!r} on the topic of {dc_id!r}"
    if msg.applied_q not in (0.0, 1.0):
        return f"applied_q={msg.applied_q!r} is not 0 or 1"
    if msg.decision_id > MAX_ID:
        return f"decision id {msg.decision_id} cannot be one"
    why = finite([("p_osc_pu", msg.p_osc_pu), ("p_ref_pu", msg.p_ref_pu),
                  ("command_latency_s", msg.command_latency_s)])
    return why or stamp(msg.header.stamp, now)


@dataclass
class InOrder:
    """Per sender, stamps that never go back: a message stamped before the last one taken from
    the same sender is out of order (a zero stamp, sent before sim time started, is exempt).
    The mark never passes the receiver's clock: a stamp ahead of it (a lagging receiver, or a
    forged stamp within :data:`AHEAD_S`) cannot make the sender's next messages look old."""

    last: dict[str, float] = field(default_factory=dict)

    def check(self, key: str, t: float) -> str | None:
        held = self.last.get(key)
        if t > 0 and held is not None and t < held:
            return f"stamp t={t:.6f}s is before the last one taken (t={held:.6f}s): out of order"
        return None

    def take(self, key: str, t: float, now: float) -> None:
        if t > 0:
            self.last[key] = max(self.last.get(key, 0.0), min(t, now))


def fault_request(req, buses: Collection[int], horizon_s: float) -> str | None:
    """An InjectFault request: a bus of the case, finite non-negative times and impedance (0:
    the default), a time within the run."""
    if req.bus not in buses:
        return f"bus {req.bus} is not a bus of the case"
    for name in ("duration_s", "at_time_s", "impedance_pu"):
        v = getattr(req, name)
        if not (math.isfinite(v) and v >= 0):
            return f"{name}={v!r} must be finite and >= 0 (0: the default)"
    if req.at_time_s >= horizon_s:
        return f"at_time_s={req.at_time_s:g} is not before the horizon ({horizon_s:g} s)"
    if req.impedance_pu > MAX_ABS:
        return f"impedance_pu={req.impedance_pu:g} is not a fault impedance"
    return None


__all__ = ["AHEAD_S", "MAX_ABS", "MAX_ID", "FaultEvents", "InOrder", "ahead", "dc_status",
           "duplicates", "fault_event", "fault_request", "finite", "measurement", "pmu_frame",
           "pmu_sample", "stamp", "time_value"]
