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

from __future__ import annotations

from importlib import import_module
from typing import TYPE_CHECKING

#: name -> the submodule that defines it: imported when first asked for (PEP 562), so that a
#: light module (tac.repair.quality, what the coordinator's capture reads) does not pull the
#: repair methods and scipy into tools that only need the flags
_WHERE = {"FrameAligner": "align", "METHODS": "config", "DnnConfig": "config",
          "MinimalErrorConfig": "config", "StatisticalConfig": "config",
          "SupervisorConfig": "config", "SupervisorPmu": "config", "DnnRepair": "methods",
          "History": "methods", "MinimalErrorRepair": "methods", "RepairMethod": "methods",
          "StatisticalRepair": "methods", "make_method": "methods", "Quality": "quality",
          "Frame": "supervisor", "PmuStats": "supervisor", "Supervisor": "supervisor"}

if TYPE_CHECKING:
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


def __getattr__(name: str):
    if name not in _WHERE:
        raise AttributeError(f"module 'tac.repair' has no attribute {name!r}")
    value = getattr(import_module(f"tac.repair.{_WHERE[name]}"), name)
    globals()[name] = value
    return value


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
