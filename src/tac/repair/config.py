"""Supervisor configuration: channel list, alignment deadline, repair method and its settings."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from tac.config import read_yaml
from tac.latency import parse_config
from tac.pmu.config import REPORTING_RATES

__all__ = [
    "QUANTITIES",
    "METHODS",
    "SupervisorPmu",
    "StatisticalConfig",
    "MinimalErrorConfig",
    "DnnConfig",
    "SupervisorConfig",
]

QUANTITIES = ("frequency", "rocof", "vm", "va")
_SHORT = {"frequency": "f", "rocof": "rocof", "vm": "vm", "va": "va"}
METHODS = ("statistical", "minimal-error", "dnn", "none")

Quantity = Literal["frequency", "rocof", "vm", "va"]
MethodName = Literal["statistical", "minimal-error", "dnn", "none"]


class SupervisorPmu(BaseModel):
    """One expected PMU and the channels it contributes (fixed: frames always have them all)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    pmu_id: str = Field(min_length=1)
    bus: int
    flows: list[str] = Field(default_factory=list)
    quantities: list[Quantity] = Field(default_factory=lambda: list(QUANTITIES))


class StatisticalConfig(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    statistic: Literal["median", "mean"] = "median"
    window: int = Field(30, ge=1, description="frames of recent history per channel")


class MinimalErrorConfig(BaseModel):
    """Conditional-Gaussian (least-squares) estimate of missing channels from the known ones."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    window: int = Field(600, ge=10, description="forgetting horizon of the moments, frames")
    refit_every: int = Field(30, ge=1, description="frames between refits of the model")
    min_history: int = Field(60, ge=2, description="frames seen before the model is used")
    ridge: float = Field(1e-3, gt=0.0, description="added to the correlation diagonal")
    baseline: int = Field(
        15, ge=0, description="EMA frames of the baseline the model is relative to (0: fixed)"
    )


class DnnConfig(BaseModel):
    """Masked-input denoising MLP trained online on the recent history."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    hidden: int = Field(128, ge=4)
    layers: int = Field(2, ge=1, le=4, description="hidden layers")
    lr: float = Field(3e-3, gt=0.0)
    batch: int = Field(64, ge=1)
    buffer: int = Field(1200, ge=16, description="frames of history trained on")
    min_history: int = Field(120, ge=8, description="frames seen before warm-up training")
    warmup_steps: int = Field(300, ge=0, description="steps before the net is used")
    warmup_chunk: int = Field(20, ge=1, description="warm-up steps per frame (bounds a poll)")
    train_every: int = Field(2, ge=1, description="frames between online training steps")
    steps: int = Field(1, ge=1, description="optimiser steps each time it trains")
    mask_prob: float = Field(0.25, gt=0.0, lt=1.0, description="PMUs hidden per training row")
    historical_fraction: float = Field(
        0.5, ge=0.0, le=1.0, description="share of each batch from load_history data"
    )
    renorm_every: int = Field(600, ge=1, description="frames between re-estimating the scaler")
    device: str = "cpu"
    threads: int = Field(1, ge=1, description="torch intra-op threads (process-wide)")
    seed: int = 0


class SupervisorConfig(BaseModel):
    """The supervisor: which PMUs, how frames are aligned, how gaps are repaired."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    pmus: list[SupervisorPmu] = Field(min_length=1)
    fps: int = 60
    lag: float = Field(0.1, ge=0.0, description="a frame for T is published at now >= T + lag")
    lead_time: float = Field(1.0, gt=0.0, description="stamps further than this ahead: rejected")
    late_policy: Literal["drop", "history"] = "history"
    method: MethodName = "minimal-error"
    channel_naming: Literal["bus", "pmu"] = "bus"
    statistical: StatisticalConfig = StatisticalConfig()
    minimal_error: MinimalErrorConfig = MinimalErrorConfig()
    dnn: DnnConfig = DnnConfig()
    latency_window: int = Field(2048, ge=16, description="recent latencies kept per PMU")
    blas_threads: int = Field(1, ge=0, description="cap numpy's BLAS threads (0: leave as is)")

    @field_validator("fps")
    @classmethod
    def _rate(cls, v: int) -> int:
        if v not in REPORTING_RATES:
            raise ValueError(f"reporting rate {v} fps is not one of {list(REPORTING_RATES)}")
        return v

    @model_validator(mode="after")
    def _unique(self) -> SupervisorConfig:
        ids = [p.pmu_id for p in self.pmus]
        dup = sorted({x for x in ids if ids.count(x) > 1})
        if dup:
            raise ValueError(f"duplicate pmu_id: {dup}")
        names = self.channel_names
        dupc = sorted({x for x in names if names.count(x) > 1})
        if dupc:
            raise ValueError(
                f"channel names collide: {dupc} (two PMUs on one bus or one line metered twice;"
                " set channel_naming: pmu)"
            )
        return self

    def pmu_channels(self, pmu: SupervisorPmu) -> list[str]:
        key = str(pmu.bus) if self.channel_naming == "bus" else pmu.pmu_id
        out = [f"{_SHORT[q]}[{key}]" for q in pmu.quantities]
        if self.channel_naming == "bus":
            out += [f"p[{f}]" for f in pmu.flows]
        else:
            out += [f"p[{pmu.pmu_id}:{f}]" for f in pmu.flows]
        return out

    @property
    def channel_names(self) -> list[str]:
        return [c for p in self.pmus for c in self.pmu_channels(p)]

    @classmethod
    def from_dict(cls, data: Any, source: str = "") -> SupervisorConfig:
        return parse_config(cls, data, source)

    @classmethod
    def from_yaml(cls, path: str | Path, key: str | None = None) -> SupervisorConfig:
        return cls.from_dict(read_yaml(path, "supervisor config", key), str(path))

    @classmethod
    def for_pmus(cls, pmus: list[Any], **kw: Any) -> SupervisorConfig:
        """From PMU stream configs (anything with pmu_id, bus, flows), e.g. the grid-sim's."""
        rows = [{"pmu_id": p.pmu_id, "bus": p.bus, "flows": list(p.flows)} for p in pmus]
        return cls.model_validate({"pmus": rows, **kw})
