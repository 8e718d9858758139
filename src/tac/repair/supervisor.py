"""The supervisor core: per-PMU intake, alignment into frames, repair, quality flags, statistics.

The ROS node is a thin adapter::

    sup = Supervisor(SupervisorConfig.from_yaml(...))
    on PmuSample message:   sup.push(sample_from_msg(msg), now=sim_now)
    on a timer (>= fps):    for frame in sup.poll(sim_now): publish(frame_to_msg(frame))
    on the diagnostics timer: publish(sup.diagnostics())

Everything is in sim-time seconds; ``now`` is the receive (arrival) time.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np

from tac.pmu.stream import STAT_DATA_INVALID, STAT_PMU_ERROR, PmuSample
from tac.repair._blas import limit_blas_threads
from tac.repair.align import ACCEPTED, DUPLICATE, FUTURE, LATE, FrameAligner
from tac.repair.config import SupervisorConfig
from tac.repair.methods import History, RepairMethod, StatisticalRepair, make_method
from tac.repair.quality import Quality

__all__ = ["Frame", "PmuStats", "Supervisor", "UNKNOWN", "MALFORMED"]

UNKNOWN, MALFORMED = "unknown", "malformed"


@dataclass
class Frame:
    """One aligned, repaired frame: ``values[i]`` of ``channels[i]`` with ``quality[i]``."""

    index: int  # slot: time = index / fps
    time: float
    channels: tuple[str, ...]
    values: np.ndarray  # float64 [n]; NaN only where quality is MISSING
    quality: np.ndarray  # uint8 [n], Quality values
    repair_count: int
    worst_latency: float  # max (arrival - stamp) of the samples in it, s; NaN if none
    pmus_present: int
    late_accepted: int = 0

    @property
    def complete(self) -> bool:
        return not np.isnan(self.values).any()

    def value(self, channel: str) -> float:
        return float(self.values[self.channels.index(channel)])


@dataclass
class PmuStats:
    received: int = 0  # samples accepted into a frame (on time or late-accepted)
    late: int = 0  # arrived after their frame was published
    duplicate: int = 0
    invalid: int = 0  # STAT data-invalid / PMU-error, or NaN values
    frames_missing: int = 0  # published frames without this PMU
    frames_seen: int = 0  # published frames since this PMU's first sample
    first_seq: int = -1
    max_seq: int = -1
    lat: np.ndarray = field(default_factory=lambda: np.zeros(0))
    lat_n: int = 0

    def add_latency(self, x: float) -> None:
        self.lat[self.lat_n % len(self.lat)] = x
        self.lat_n += 1

    def latencies(self) -> np.ndarray:
        return self.lat[: min(self.lat_n, len(self.lat))]

    @property
    def drop_rate(self) -> float:
        """1 - samples that ever arrived / samples sent (by sequence number)."""
        if self.first_seq < 0:
            return math.nan
        expected = self.max_seq - self.first_seq + 1
        return max(0.0, 1.0 - (self.received + self.late) / expected)

    @property
    def missing_rate(self) -> float:
        return self.frames_missing / self.frames_seen if self.frames_seen else math.nan


_Q_OK = np.uint8(Quality.OK)
_Q_LATE = np.uint8(Quality.LATE_ACCEPTED)
_Q_MISSING = np.uint8(Quality.MISSING)


class Supervisor:
    def __init__(self, cfg: SupervisorConfig) -> None:
        self.cfg = cfg
        if cfg.blas_threads:
            limit_blas_threads(cfg.blas_threads)
        self.channels: tuple[str, ...] = tuple(cfg.channel_names)
        self.n = len(self.channels)
        self.pmu_ids = [p.pmu_id for p in cfg.pmus]
        self._index = {pid: i for i, pid in enumerate(self.pmu_ids)}
        self._cols: list[np.ndarray] = []
        self._quantities: list[tuple[str, ...]] = []
        self._flows: list[tuple[str, ...]] = []
        groups = np.zeros(self.n, dtype=np.int64)
        c = 0
        for i, p in enumerate(cfg.pmus):
            w = len(p.quantities) + len(p.flows)
            self._cols.append(np.arange(c, c + w))
            groups[c : c + w] = i
            c += w
            self._quantities.append(tuple(p.quantities))
            self._flows.append(tuple(p.flows))
        self.groups = groups
        fps = cfg.fps
        settle = max(1, math.ceil(cfg.lag * fps))
        me = cfg.minimal_error
        cap = max(cfg.statistical.window, me.min_history + settle, me.refit_every + settle + 1)
        if cfg.method == "dnn":
            cap = max(cap, cfg.dnn.buffer)
        self.history = History(self.n, cap)
        self.fallback = StatisticalRepair(self.history, cfg.statistical)
        if cfg.method == "statistical":
            self.method: RepairMethod | None = self.fallback
        else:
            self.method = make_method(
                cfg.method,
                self.history,
                minimal_error=cfg.minimal_error,
                dnn=cfg.dnn,
                groups=groups,
                settle=settle,
            )
        # the configured method, then the statistical fallback; "none" repairs nothing
        self._chain: list[RepairMethod] = []
        if self.method is not None:
            self._chain = (
                [self.method] if self.method is self.fallback else [self.method, self.fallback]
            )
        self.aligner = FrameAligner(fps, cfg.lag, cfg.lead_time)
        self.pmu_stats = [PmuStats(lat=np.zeros(cfg.latency_window)) for _ in self.pmu_ids]
        self.frames = 0
        self.unknown = 0
        self.malformed = 0
        self.future = 0
        self.duplicate = 0  # a second sample of a PMU for one slot (dropped)
        self.late = 0
        self.late_used = 0
        self.missing_values = 0
        self.complete_frames = 0
        self.repairs = {"statistical": 0, "minimal-error": 0, "dnn": 0}
        self.last_reject = ""

    # -- intake ----------------------------------------------------------------------------

    def set_lag(self, lag: float) -> None:
        """A new lag time (wait deadline) from the next frame on; the repair's settle window,
        sized at start, stays."""
        if not lag >= 0:
            raise ValueError(f"lag time {lag!r} must be >= 0")
        self.cfg = self.cfg.model_copy(update={"lag": lag})
        self.aligner.lag = lag
    def _values(self, i: int, s: PmuSample) -> np.ndarray | None:
        flows = np.asarray(s.flows, dtype=float).reshape(-1)
        if len(s.flow_ids) != flows.size:
            return None
        q = [getattr(s, name) for name in self._quantities[i]]
        want = self._flows[i]
        if tuple(s.flow_ids) == want:
            fv = flows
        else:
            pos = {f: j for j, f in enumerate(s.flow_ids)}
            fv = np.array([flows[pos[f]] if f in pos else np.nan for f in want])
        v = np.concatenate((np.asarray(q, dtype=float), fv))
        if s.stat & (STAT_DATA_INVALID | STAT_PMU_ERROR):
            v[:] = np.nan
        return v

    def push(self, sample: PmuSample, now: float) -> str:
        """Take one sample received at sim time ``now``; returns what became of it.

        ``accepted``, ``late`` (frame already out; its values update the history when
        ``late_policy`` is ``history``), ``duplicate``, ``future``, ``unknown`` (PMU not in
        the config) or ``malformed`` (wrong lengths, non-finite stamp).
        """
        return self._push(sample, now)

    def _push(self, sample: PmuSample, now: float) -> str:
        i = self._index.get(sample.pmu_id)
        if i is None:
            self.unknown += 1
            self.last_reject = f"unknown PMU {sample.pmu_id!r}"
            return UNKNOWN
        stamp = float(sample.stamp)
        v = self._values(i, sample) if math.isfinite(stamp) else None
        if v is None:
            self.malformed += 1
            self.last_reject = (
                f"PMU {sample.pmu_id}: {len(sample.flow_ids)} flow ids, "
                f"{np.asarray(sample.flows).size} flows, stamp {sample.stamp}"
            )
            return MALFORMED
        st = self.pmu_stats[i]
        outcome, slot = self.aligner.push(i, stamp, now, v)
        if outcome == FUTURE:
            self.future += 1
            self.last_reject = f"PMU {sample.pmu_id}: stamp {stamp:.3f} ahead of now {now:.3f}"
            return FUTURE
        if outcome == DUPLICATE:
            st.duplicate += 1
            self.duplicate += 1
            self.last_reject = (f"PMU {sample.pmu_id}: a second sample for slot {slot} "
                                f"(stamp {stamp:.3f})")
            return DUPLICATE
        seq = int(sample.seq)
        if st.first_seq < 0 or seq < st.first_seq:
            st.first_seq = seq
        st.max_seq = max(st.max_seq, seq)
        st.add_latency(now - stamp)
        if np.isnan(v).any():
            st.invalid += 1
        if outcome == LATE:
            st.late += 1
            self.late += 1
            if self.cfg.late_policy == "history" and self.history.update(slot, self._cols[i], v):
                self.late_used += 1
            return LATE
        st.received += 1
        return ACCEPTED

    def load_history(self, values: np.ndarray, channels: Sequence[str] | None = None) -> None:
        """Give the repair method historical data: rows of consecutive frames at ``fps`` (e.g.
        PMU traces of simulated faults from the training set), columns ``channels`` (default:
        this supervisor's channels; channels it lacks are NaN, extra ones ignored)."""
        v = np.asarray(values, dtype=float)
        if channels is not None:
            if v.ndim != 2 or v.shape[1] != len(channels):
                raise ValueError(f"values {v.shape} do not match {len(channels)} channels")
            pos = {c: j for j, c in enumerate(channels)}
            out = np.full((len(v), self.n), np.nan)
            for i, c in enumerate(self.channels):
                if c in pos:
                    out[:, i] = v[:, pos[c]]
            v = out
        if self.method is not None:
            self.method.load_history(v)

    # -- output ----------------------------------------------------------------------------
    def poll(self, now: float) -> list[Frame]:
        """Publish every frame whose deadline ``T + lag`` has passed at ``now``."""
        return [self._frame(slot, row) for slot, row in self.aligner.poll(now)]

    def _frame(self, slot: int, row: dict) -> Frame:
        t = self.aligner.time_of(slot)
        x = np.full(self.n, np.nan)
        q = np.full(self.n, _Q_MISSING, dtype=np.uint8)
        worst = -math.inf
        deadline = t + self.cfg.lag
        n_late = 0
        for i, e in row.items():
            cols = self._cols[i]
            x[cols] = e.payload
            if e.arrival > deadline + 1e-9:
                q[cols] = _Q_LATE
                n_late += 1
            else:
                q[cols] = _Q_OK
            worst = max(worst, e.arrival - e.stamp)
        self.frames += 1
        for i, st in enumerate(self.pmu_stats):
            if st.first_seq >= 0:
                st.frames_seen += 1
                if i not in row:
                    st.frames_missing += 1
        measured = x.copy()
        miss = np.flatnonzero(np.isnan(x))
        q[miss] = _Q_MISSING
        n_rep = 0
        if len(miss):
            todo = miss
            for m in self._chain:
                if len(todo) == 0:
                    break
                est = m.estimate(x, todo)
                ok = np.isfinite(est)
                if ok.any():
                    x[todo[ok]] = est[ok]
                    q[todo[ok]] = np.uint8(m.flag)
                    self.repairs[m.name] += int(ok.sum())
                    n_rep += int(ok.sum())
                todo = todo[~ok]
            self.missing_values += len(todo)
        self.history.append(slot, measured)
        if self.method is not None:
            self.method.on_frame(x)
        if n_rep == len(miss):
            self.complete_frames += 1
        return Frame(
            index=slot,
            time=t,
            channels=self.channels,
            values=x,
            quality=q,
            repair_count=n_rep,
            worst_latency=worst if row else math.nan,
            pmus_present=len(row),
            late_accepted=n_late,
        )

    # -- statistics ------------------------------------------------------------------------
    def latency_percentiles(self, qs: Iterable[float] = (50, 90, 99)) -> dict[str, float]:
        lat = [st.latencies() for st in self.pmu_stats]
        allv = np.concatenate(lat) if lat else np.zeros(0)
        out = {f"p{q:g}": float(np.percentile(allv, q)) if allv.size else math.nan for q in qs}
        out["max"] = float(allv.max()) if allv.size else math.nan
        return out

    def diagnostics(self) -> dict[str, float | int | str]:
        """Flat key -> value map for /diagnostics (latencies in seconds)."""
        d: dict[str, float | int | str] = {
            "method": self.cfg.method,
            "method_ready": int(bool(self.method and self.method.ready)),
            "frames": self.frames,
            "complete_frames": self.complete_frames,
            "late": self.late,
            "late_used": self.late_used,
            "future": self.future,
            "duplicate": self.duplicate,
            "unknown": self.unknown,
            "malformed": self.malformed,
            "missing_values": self.missing_values,
        }
        if self.last_reject:
            d["last_reject"] = self.last_reject
        for k, v in self.repairs.items():
            d[f"repairs.{k}"] = v
        for k, v in self.latency_percentiles().items():
            d[f"latency.{k}"] = v
        for pid, st in zip(self.pmu_ids, self.pmu_stats, strict=True):
            lat = st.latencies()
            d[f"pmu.{pid}.drop_rate"] = st.drop_rate
            d[f"pmu.{pid}.missing_rate"] = st.missing_rate
            d[f"pmu.{pid}.late"] = st.late
            d[f"pmu.{pid}.invalid"] = st.invalid
            d[f"pmu.{pid}.latency.p50"] = float(np.median(lat)) if lat.size else math.nan
            d[f"pmu.{pid}.latency.p99"] = float(np.percentile(lat, 99)) if lat.size else math.nan
        return d
