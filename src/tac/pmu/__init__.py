"""PMU stream model: reporting rate, noise, random and burst drops, latency, clock skew, NaNs.

    cfgs = PmuFleetConfig.from_yaml(path, key="pmus")    # or [PmuConfig(...), ...]
    fleet = PmuFleet(cfgs, t0=0.0)
    fleet.step(t, truth)        # truth: {pmu_id: PmuTruth} or truth(pmu_id, t); measures every
                                # reporting instant <= t, holds survivors until their arrival
    for s in fleet.deliver(t):  # PmuSample whose arrival time has come, in arrival order
        publish(s)

One PMU alone: ``PmuStream(cfg).due(t)`` then ``.measure(t, f, rocof, vm, va, flows)``.
"""

from tac.pmu.config import REPORTING_RATES, BurstConfig, NoiseConfig, PmuConfig, PmuFleetConfig
from tac.pmu.stream import (
    STAT_DATA_INVALID,
    STAT_PMU_ERROR,
    STAT_SORT_BY_ARRIVAL,
    STAT_SYNC_LOST,
    PmuFleet,
    PmuSample,
    PmuStream,
    PmuTruth,
    StreamStats,
)

__all__ = [
    "REPORTING_RATES",
    "BurstConfig",
    "NoiseConfig",
    "PmuConfig",
    "PmuFleetConfig",
    "STAT_DATA_INVALID",
    "STAT_PMU_ERROR",
    "STAT_SORT_BY_ARRIVAL",
    "STAT_SYNC_LOST",
    "PmuFleet",
    "PmuSample",
    "PmuStream",
    "PmuTruth",
    "StreamStats",
]
