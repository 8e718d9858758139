"""Supervisor core: alignment of PMU samples into frames and repair of missing/late data.

    cfg = SupervisorConfig.for_pmus(pmu_configs, fps=60, lag=0.1, method="minimal-error")
    sup = Supervisor(cfg)                 # or SupervisorConfig.from_yaml(path, key=...)
    sup.load_history(traces, channels)    # optional: historical data (e.g. simulated faults)
    sup.push(sample, now)                 # per received tac.pmu.PmuSample (now = sim time)
    frames = sup.poll(now)                # frames whose deadline T + lag has passed
    sup.diagnostics()                     # flat dict for /diagnostics

Methods (``method``): ``statistical``, ``minimal-error``, ``dnn``, ``none``; each falls back to
statistical where it cannot estimate yet. Quality flags: :class:`Quality` (= tac_msgs/PmuFrame).
"""

from tac.repair.align import FrameAligner
from tac.repair.config import (
    METHODS,
    DnnConfig,
    MinimalErrorConfig,
    StatisticalConfig,
    SupervisorConfig,
    SupervisorPmu,
)
from tac.repair.methods import (
    DnnRepair,
    History,
    MinimalErrorRepair,
    RepairMethod,
    StatisticalRepair,
    make_method,
)
from tac.repair.quality import Quality
from tac.repair.supervisor import Frame, PmuStats, Supervisor

__all__ = [
    "METHODS",
    "DnnConfig",
    "DnnRepair",
    "Frame",
    "FrameAligner",
    "History",
    "MinimalErrorConfig",
    "MinimalErrorRepair",
    "PmuStats",
    "Quality",
    "RepairMethod",
    "StatisticalConfig",
    "StatisticalRepair",
    "Supervisor",
    "SupervisorConfig",
    "SupervisorPmu",
    "make_method",
]
