"""Supervisor benchmark and replay harness: synthetic PMUs -> impaired streams -> supervisor.

The harness is event-ordered in sim time: at every reporting tick the PMUs measure, samples are
delivered at their arrival times (``push(sample, now=arrival)``) and the supervisor is polled.
Only the supervisor's own work (push + poll, process CPU time) is counted as its cost.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from tac.latency import Latency
from tac.pmu.stream import PmuFleet
from tac.pmu.synthetic import SyntheticGrid
from tac.repair.config import SupervisorConfig
from tac.repair.quality import Quality
from tac.repair.supervisor import Frame, Supervisor

__all__ = ["BenchResult", "run_synthetic", "bench_supervisor", "repair_errors"]


@dataclass
class BenchResult:
    method: str
    n_pmus: int
    fps: int
    sim_s: float
    samples: int  # samples pushed into the supervisor
    frames: int
    cpu_s: float  # supervisor push + poll, process CPU seconds
    complete_frac: float  # frames with no NaN
    repaired: int
    nrmse: float  # RMS error of repaired values / channel std over time (truth from the model)
    diagnostics: dict = field(default_factory=dict)

    @property
    def samples_per_s(self) -> float:
        return self.samples / self.cpu_s if self.cpu_s > 0 else math.inf

    @property
    def cpu_share(self) -> float:
        """Fraction of one core needed to keep up in real time (sim time = wall time)."""
        return self.cpu_s / self.sim_s


def run_synthetic(
    grid: SyntheticGrid,
    sup: Supervisor,
    fleet: PmuFleet,
    t_end: float,
    keep_frames: bool = True,
    timing: dict | None = None,
) -> tuple[list[Frame], int]:
    """Run the stream model into the supervisor up to ``t_end``; returns (frames, samples).
    ``timing["cpu_s"]``: process CPU seconds spent in the supervisor's push + poll (read once
    per frame: a clock read per sample would cost more than a push)."""
    fps = sup.cfg.fps
    frames: list[Frame] = []
    n, cpu = 0, 0.0
    for k in range(int(round(t_end * fps)) + 1):
        t = k / fps
        fleet.step(t, grid.truth_of)
        arrived = fleet.deliver(t)
        t0 = time.process_time()
        for s in arrived:
            sup.push(s, now=s.arrival)
        out = sup.poll(t)
        cpu += time.process_time() - t0
        n += len(arrived)
        if keep_frames:
            frames.extend(out)
    if timing is not None:
        timing["cpu_s"] = cpu
    return frames, n


def repair_errors(frames: list[Frame], grid: SyntheticGrid, sup: Supervisor) -> dict[int, float]:
    """Normalised RMS error of the repaired values, by quality flag (truth from ``grid``)."""
    if not frames:
        return {}
    truth = np.array([grid.values(f.time).reshape(-1) for f in frames])
    sd = truth.std(axis=0)
    sd = np.where(sd > 0, sd, 1.0)
    vals = np.array([f.values for f in frames])
    qual = np.array([f.quality for f in frames])
    err = (vals - truth) / sd
    out = {}
    for flag in (
        Quality.REPAIRED_STATISTICAL,
        Quality.REPAIRED_MINIMAL_ERROR,
        Quality.REPAIRED_DNN,
    ):
        m = qual == flag
        if m.any():
            out[int(flag)] = float(np.sqrt(np.mean(err[m] ** 2)))
    return out


def bench_supervisor(
    n_pmus: int = 40,
    fps: int = 60,
    seconds: float = 10.0,
    method: str = "minimal-error",
    drop: float = 0.2,
    flows_per_pmu: int = 2,
    lag: float = 0.1,
    latency: Latency | None = None,
    seed: int = 0,
) -> BenchResult:
    latency = latency or Latency.uniform(0.005, 0.06)
    grid = SyntheticGrid(n_pmus, flows_per_pmu, seed=seed)
    cfgs = grid.pmu_configs(fps=fps, drop_prob=drop, latency=latency, seed=seed)
    sup = Supervisor(SupervisorConfig.for_pmus(cfgs, fps=fps, lag=lag, method=method))
    timing: dict = {}
    frames, n = run_synthetic(grid, sup, PmuFleet(cfgs), seconds, timing=timing)
    flag = {
        "statistical": Quality.REPAIRED_STATISTICAL,
        "minimal-error": Quality.REPAIRED_MINIMAL_ERROR,
        "dnn": Quality.REPAIRED_DNN,
    }.get(method)
    errs = repair_errors(frames, grid, sup)
    return BenchResult(
        method=method,
        n_pmus=n_pmus,
        fps=fps,
        sim_s=seconds,
        samples=n,
        frames=len(frames),
        cpu_s=timing["cpu_s"],
        complete_frac=float(np.mean([f.complete for f in frames])) if frames else 0.0,
        repaired=sum(f.repair_count for f in frames),
        nrmse=errs.get(int(flag), math.nan) if flag is not None else math.nan,
        diagnostics=sup.diagnostics(),
    )
