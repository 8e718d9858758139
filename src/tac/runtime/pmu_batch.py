"""tac_msgs/PmuBatch: every PMU sample delivered in one plant step, in one message (a
concentrator's output). The plant packs the samples of a step (:func:`pack`); the supervisor
unpacks them, each checked as a PmuSample is (:func:`unpack`).

Why: on WECC-179, 55 PMUs at 60 fps are 3,300 messages a second, and a Python subscriber pays
~70 us of DDS receive and deserialisation per message whatever it holds. One message per
1/30 s step carries the same samples for the cost of ~30 (``tac bench graph`` measures both).
"""

from __future__ import annotations

from array import array
from collections.abc import Iterator, Mapping, Sequence
from typing import NamedTuple

import numpy as np

from tac.pmu import PmuConfig
from tac.pmu import PmuSample as CoreSample
from tac.runtime import message_checks as validate
from tac.runtime.message_checks import NS


class Stamp(NamedTuple):
    """A builtin_interfaces/Time's two fields (what :func:`tac.runtime.message_checks.stamp` reads)."""

    sec: int
    nanosec: int


def stamp_parts(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(sec, nanosec)`` of times ``t`` (s, >= 0), as ``tac_ros.convert.to_stamp`` rounds."""
    sec = np.floor(t)
    ns = np.round((t - sec) * 1e9)
    carry = ns >= NS
    return (sec + carry).astype(np.int32), np.where(carry, ns - NS, ns).astype(np.uint32)


def pack(samples: Sequence[CoreSample], t: float, m):
    """Fill ``m``, an empty PmuBatch (the caller's: this module is ROS-free), with ``samples``
    (delivered by sim time ``t``) in their order; stamps as the per-PMU topics carry them (a
    negative one, skewed before t = 0, is stamped 0). Returns ``m``."""
    sec, ns = stamp_parts(np.array([max(t, 0.0)]))
    m.header.stamp.sec, m.header.stamp.nanosec = int(sec[0]), int(ns[0])
    m.header.frame_id = "grid"
    if not samples:
        return m
    sec, ns = stamp_parts(np.maximum([s.stamp for s in samples], 0.0))
    m.pmu_ids = [s.pmu_id for s in samples]
    m.stamp_sec, m.stamp_nanosec = array("i", sec.tobytes()), array("I", ns.tobytes())
    m.seq = array("Q", [s.seq for s in samples])
    m.bus = array("i", [s.bus for s in samples])
    m.frequency_hz = array("d", [s.frequency for s in samples])
    m.rocof_hz_s = array("d", [s.rocof for s in samples])
    m.voltage_pu = array("d", [s.vm for s in samples])
    m.voltage_angle_rad = array("d", [s.va for s in samples])
    m.stat = array("H", [s.stat for s in samples])
    m.flow_count = array("H", [len(s.flow_ids) for s in samples])
    m.flow_ids = [f for s in samples for f in s.flow_ids]
    flows = [np.asarray(s.flows, dtype=np.float64).reshape(-1) for s in samples]
    m.flow_mw = array("d", np.concatenate(flows).tobytes())
    return m


def unpack(msg, pmus: Mapping[str, PmuConfig]) -> Iterator[tuple[str, CoreSample | None, str]]:
    """``(pmu_id, sample, "")`` per entry of a batch whose layout :func:`validate.pmu_batch`
    passed, or ``(pmu_id, None, why)`` for an entry that is not a sample of PMU config ``pmus``
    (unknown id, wrong bus or flows, no measurement, bad stamp): that entry only is dropped."""
    flow_ids, flow_mw = msg.flow_ids, np.frombuffer(msg.flow_mw, dtype=np.float64)
    sec, nsec, seq, bus, stat = (msg.stamp_sec, msg.stamp_nanosec, msg.seq, msg.bus, msg.stat)
    f, rocof, vm, va = msg.frequency_hz, msg.rocof_hz_s, msg.voltage_pu, msg.voltage_angle_rad
    at = 0
    for i, (pid, k) in enumerate(zip(msg.pmu_ids, msg.flow_count, strict=True)):
        ids, mw = tuple(flow_ids[at:at + k]), flow_mw[at:at + k]
        at += k
        c = pmus.get(pid)
        if c is None:
            yield pid, None, f"sample {i}: unknown PMU {pid!r}"
            continue
        scalars = (f[i], rocof[i], vm[i], va[i])
        st = Stamp(sec[i], nsec[i])
        why = validate.pmu_fields(pid, bus[i], ids, mw, scalars, st, c.pmu_id, c.bus, c.flows)
        if why is not None:
            yield pid, None, f"sample {i} (PMU {pid}): {why}"
            continue
        yield pid, CoreSample(pmu_id=pid, seq=seq[i], bus=bus[i], stamp=st.sec + st.nanosec * 1e-9,
                              frequency=scalars[0], rocof=scalars[1], vm=scalars[2],
                              va=scalars[3], flow_ids=ids, flows=mw, stat=stat[i]), ""


def count_by_pmu(msg, counts: dict[str, int]) -> None:
    """Add a batch's samples to ``counts`` per PMU id (a probe's tally)."""
    for pid in msg.pmu_ids:
        counts[pid] = counts.get(pid, 0) + 1


__all__ = ["Stamp", "count_by_pmu", "pack", "stamp_parts", "unpack"]


def split(msg, pmus: Mapping) -> tuple[list[CoreSample], list[str]]:
    """The batch's good samples, and why each bad entry is not one (:func:`unpack`)."""
    taken, why_not = [], []
    for _, s, why in unpack(msg, pmus):
        if s is None:
            why_not.append(why)
        else:
            taken.append(s)
    return taken, why_not
