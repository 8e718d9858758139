"""The PMU stream model: true measurements in, impaired and delayed samples out.

Timing model (all sim-time seconds):

* reporting instants are ``k / fps`` (true time);
* the sample's ``stamp`` is the PMU's clock at that instant: ``t + skew``;
* it leaves the PMU at true time ``t`` and arrives at ``arrival = t + latency``, so a receiver
  that computes ``arrival - stamp`` sees ``latency - skew`` (a clock running ahead looks faster);
* a dropped sample (random, burst or latency loss) yields nothing; ``seq`` still advances, so
  a receiver can count gaps;
* a stuck PMU (``stuck_from``) repeats the values of its first report at or after that time,
  with fresh stamps and seq (nothing in the STAT word says so).

Every impairment draws from its own seeded generator, so changing, say, the noise leaves the
drop pattern and the latencies unchanged.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from tac.latency import DelayQueue
from tac.pmu.config import PmuConfig

__all__ = [
    "STAT_DATA_INVALID",
    "STAT_PMU_ERROR",
    "STAT_SYNC_LOST",
    "STAT_SORT_BY_ARRIVAL",
    "PmuTruth",
    "PmuSample",
    "StreamStats",
    "PmuStream",
    "PmuFleet",
]

# STAT word bits (subset of IEEE C37.118.2), same values as tac_msgs/PmuSample.
STAT_DATA_INVALID = 0x8000
STAT_PMU_ERROR = 0x4000
STAT_SYNC_LOST = 0x2000
STAT_SORT_BY_ARRIVAL = 0x1000


class PmuTruth(NamedTuple):
    """True quantities at a PMU's bus at one instant; ``flows`` in the order of its config."""

    frequency: float  # Hz
    rocof: float  # Hz/s
    vm: float  # pu
    va: float  # rad
    flows: Sequence[float] | np.ndarray = ()  # MW


@dataclass
class PmuSample:
    """One reported measurement, as carried by ``tac_msgs/PmuSample``."""

    pmu_id: str
    seq: int
    bus: int
    stamp: float  # measurement time on the PMU clock (carries skew)
    frequency: float
    rocof: float
    vm: float
    va: float
    flow_ids: tuple[str, ...] = ()
    flows: np.ndarray = field(default_factory=lambda: np.zeros(0))
    stat: int = 0
    arrival: float = math.nan  # sim time it reaches the receiver (model only)
    t_true: float = math.nan  # true measurement time (model only)

    @property
    def values(self) -> np.ndarray:
        """``[frequency, rocof, vm, va, *flows]``."""
        return np.concatenate(([self.frequency, self.rocof, self.vm, self.va], self.flows))


@dataclass
class StreamStats:
    reported: int = 0  # reporting instants measured
    sent: int = 0  # samples that will arrive
    dropped_random: int = 0
    dropped_burst: int = 0
    lost_latency: int = 0
    nan_values: int = 0

    @property
    def dropped(self) -> int:
        return self.dropped_random + self.dropped_burst + self.lost_latency

    @property
    def drop_rate(self) -> float:
        return self.dropped / self.reported if self.reported else 0.0


class PmuStream:
    """One PMU: call :meth:`measure` at each reporting instant (see :meth:`due`)."""

    def __init__(self, cfg: PmuConfig, t0: float = 0.0) -> None:
        self.cfg = cfg
        ss = np.random.SeedSequence(cfg.seed)
        r_loss, r_lat, r_noise, r_nan = (np.random.default_rng(s) for s in ss.spawn(4))
        self._r_loss, self._r_lat, self._r_noise, self._r_nan = r_loss, r_lat, r_noise, r_nan
        self._bad = False  # Gilbert–Elliott state
        self._seq = 0
        self._k_next = math.ceil(t0 * cfg.fps - 1e-9)  # next reporting instant index
        self.stats = StreamStats()
        n = cfg.noise
        self._noise = np.array([n.frequency, n.rocof, n.vm, n.va] + [n.p] * len(cfg.flows))
        self._noisy = bool(self._noise.any())
        self._stat = 0
        if cfg.sync_lost_skew is not None and abs(cfg.skew) >= cfg.sync_lost_skew:
            self._stat |= STAT_SYNC_LOST
        self._flow_ids = tuple(cfg.flows)
        self._held: np.ndarray | None = None  # a stuck PMU's values (cfg.stuck_from)

    @property
    def pmu_id(self) -> str:
        return self.cfg.pmu_id

    @property
    def next_time(self) -> float:
        """True time of the next reporting instant not yet measured."""
        return self._k_next / self.cfg.fps

    def due(self, t_now: float) -> list[float]:
        """Reporting instants up to ``t_now`` (inclusive) not yet handed out; advances."""
        k_last = math.floor(t_now * self.cfg.fps + 1e-9)
        out = [k / self.cfg.fps for k in range(self._k_next, k_last + 1)]
        self._k_next = max(self._k_next, k_last + 1)
        return out

    def _lost(self) -> str | None:
        r = self._r_loss.random(2)
        b = self.cfg.burst
        if b is not None:  # state for this sample, then loss in that state
            self._bad = (r[0] >= b.p_exit) if self._bad else (r[0] < b.p_enter)
            if self._bad:
                return "burst" if r[1] < b.loss_bad else None
        return "random" if r[1] < self.cfg.drop_prob else None

    def measure(
        self,
        t: float,
        frequency: float,
        rocof: float,
        vm: float,
        va: float,
        flows: Sequence[float] | np.ndarray | Mapping[str, float] = (),
    ) -> PmuSample | None:
        """Impair the true values measured at true time ``t``; ``None`` when the sample is lost."""
        cfg = self.cfg
        if isinstance(flows, Mapping):
            flows = [flows[f] for f in self._flow_ids]
        flows = np.asarray(flows, dtype=float).reshape(-1)
        if flows.size != len(self._flow_ids):
            raise ValueError(
                f"PMU {cfg.pmu_id}: {flows.size} flows given, config meters {len(self._flow_ids)}"
            )
        seq = self._seq
        self._seq += 1
        self.stats.reported += 1
        why = self._lost()
        lat = cfg.latency.draw(self._r_lat)
        if why is not None or lat is None:
            if why == "burst":
                self.stats.dropped_burst += 1
            elif why == "random":
                self.stats.dropped_random += 1
            else:
                self.stats.lost_latency += 1
            return None
        v = np.concatenate(([frequency, rocof, vm, va], flows))
        if self._noisy:
            v = v + self._r_noise.standard_normal(v.size) * self._noise
        if cfg.stuck_from is not None and t >= cfg.stuck_from - 1e-9:
            if self._held is None:
                self._held = v.copy()
            v = self._held.copy()
        if cfg.nan_prob > 0.0:
            nan = self._r_nan.random(v.size) < cfg.nan_prob
            if nan.any():
                v[nan] = np.nan
                self.stats.nan_values += int(nan.sum())
        self.stats.sent += 1
        return PmuSample(
            pmu_id=cfg.pmu_id,
            seq=seq,
            bus=cfg.bus,
            stamp=t + cfg.skew,
            frequency=float(v[0]),
            rocof=float(v[1]),
            vm=float(v[2]),
            va=float(v[3]),
            flow_ids=self._flow_ids,
            flows=v[4:],
            stat=self._stat,
            arrival=t + lat,
            t_true=t,
        )

    def measure_truth(self, t: float, truth: PmuTruth) -> PmuSample | None:
        return self.measure(t, truth.frequency, truth.rocof, truth.vm, truth.va, truth.flows)


TruthSource = Mapping[str, PmuTruth] | Callable[[str, float], PmuTruth]


class PmuFleet:
    """All PMU streams of a plant plus the transport delay line, stepped on sim time.

    ``step(t_now, truth)`` measures every reporting instant up to ``t_now`` and holds the
    surviving samples; ``deliver(now)`` returns those whose arrival time has come, in arrival
    order. ``truth`` is either ``truth(pmu_id, t)`` (evaluated at each reporting instant) or a
    snapshot ``{pmu_id: PmuTruth}`` valid at ``t_now``: an instant between the previous
    snapshot's time and ``t_now`` then gets the linear interpolation of the two (``interpolate``;
    otherwise the snapshot as it is), so a plant stepped more coarsely than the reporting period
    does not stamp later values with earlier times.
    """

    def __init__(
        self, cfgs: Sequence[PmuConfig], t0: float = 0.0, interpolate: bool = True
    ) -> None:
        ids = [c.pmu_id for c in cfgs]
        if len(set(ids)) != len(ids):
            raise ValueError(f"duplicate pmu_id in {ids}")
        self.streams = {c.pmu_id: PmuStream(c, t0) for c in cfgs}
        self.queue: DelayQueue[PmuSample] = DelayQueue()
        self.interpolate = interpolate
        self._prev: tuple[float, Mapping[str, PmuTruth]] | None = None

    def _snapshot_at(
        self, pid: str, t: float, t_now: float, truth: Mapping[str, PmuTruth]
    ) -> PmuTruth:
        cur = truth[pid]
        prev = self._prev
        if not self.interpolate or prev is None or t >= t_now - 1e-12 or t <= prev[0]:
            return cur
        old = prev[1].get(pid)
        if old is None:
            return cur
        w = (t - prev[0]) / (t_now - prev[0])
        flows = np.asarray(old.flows, float) + w * (
            np.asarray(cur.flows, float) - np.asarray(old.flows, float)
        )
        return PmuTruth(*(a + w * (b - a) for a, b in zip(old[:4], cur[:4], strict=True)), flows)

    def step(self, t_now: float, truth: TruthSource) -> int:
        n = 0
        for pid, s in self.streams.items():
            for t in s.due(t_now):
                if callable(truth):
                    tr = truth(pid, t)
                else:
                    tr = self._snapshot_at(pid, t, t_now, truth)
                smp = s.measure_truth(t, tr)
                if smp is not None:
                    self.queue.push(smp.arrival, smp)
                    n += 1
        if not callable(truth):
            self._prev = (t_now, dict(truth))
        return n

    def deliver(self, now: float) -> list[PmuSample]:
        return [s for _, s in self.queue.pop_due(now)]
