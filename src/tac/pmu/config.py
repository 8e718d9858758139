"""PMU stream configuration: reporting rate and impairments, validated at load."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from tac.config import read_yaml
from tac.latency import Latency, parse_config

__all__ = [
    "REPORTING_RATES",
    "NoiseConfig",
    "BurstConfig",
    "PmuConfig",
    "PmuFleetConfig",
]

# IEEE C37.118.1 reporting rates (frames/s) for 50 and 60 Hz systems.
REPORTING_RATES = (10, 12, 15, 20, 25, 30, 50, 60, 100, 120)


class NoiseConfig(BaseModel):
    """Standard deviation of the additive Gaussian noise, per quantity (absolute units)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    frequency: float = Field(0.0, ge=0.0, description="Hz")
    rocof: float = Field(0.0, ge=0.0, description="Hz/s")
    vm: float = Field(0.0, ge=0.0, description="pu")
    va: float = Field(0.0, ge=0.0, description="rad")
    p: float = Field(0.0, ge=0.0, description="MW, each line flow")


class BurstConfig(BaseModel):
    """Gilbert–Elliott two-state loss channel, evaluated once per reported sample.

    In the good state a sample is lost with ``PmuConfig.drop_prob``; in the bad state with
    ``loss_bad``. ``p_enter`` is P(good -> bad), ``p_exit`` is P(bad -> good) per sample, so the
    mean burst length is ``1 / p_exit`` samples.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    p_enter: float = Field(0.0, ge=0.0, le=1.0)
    p_exit: float = Field(1.0, gt=0.0, le=1.0)
    loss_bad: float = Field(1.0, ge=0.0, le=1.0)

    @property
    def stationary_bad(self) -> float:
        return self.p_enter / (self.p_enter + self.p_exit)


class PmuConfig(BaseModel):
    """One PMU: where it is, what it meters, how often it reports and how its data is impaired."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    pmu_id: str = Field(min_length=1)
    bus: int
    flows: list[str] = Field(default_factory=list, description="line ids metered here, e.g. 6-7")
    fps: int = 60
    noise: NoiseConfig = NoiseConfig()
    drop_prob: float = Field(0.0, ge=0.0, le=1.0, description="random (good-state) loss")
    burst: BurstConfig | None = None
    latency: Latency = Latency()
    skew: float = Field(0.0, description="clock offset (s) added to the measurement stamp")
    nan_prob: float = Field(0.0, ge=0.0, le=1.0, description="per-value probability of NaN")
    stuck_from: float | None = Field(
        None, ge=0.0, description="from this true time on, repeat the values measured then "
        "(a stuck PMU: stamps and seq advance, the values do not; None: never)"
    )
    sync_lost_skew: float | None = Field(
        None, gt=0.0, description="set STAT_SYNC_LOST when |skew| >= this (None: never)"
    )
    seed: int = 0

    @field_validator("fps")
    @classmethod
    def _rate(cls, v: int) -> int:
        if v not in REPORTING_RATES:
            raise ValueError(f"reporting rate {v} fps is not one of {list(REPORTING_RATES)}")
        return v

    @field_validator("flows")
    @classmethod
    def _unique_flows(cls, v: list[str]) -> list[str]:
        dup = sorted({x for x in v if v.count(x) > 1})
        if dup:
            raise ValueError(f"line ids metered twice: {dup}")
        return v

    @property
    def period(self) -> float:
        return 1.0 / self.fps

    @property
    def expected_drop_rate(self) -> float:
        """Long-run fraction of samples that never arrive (drops and latency loss)."""
        if self.burst is None:
            p = self.drop_prob
        else:
            pb = self.burst.stationary_bad
            p = (1.0 - pb) * self.drop_prob + pb * self.burst.loss_bad
        return 1.0 - (1.0 - p) * (1.0 - self.latency.loss)

    @classmethod
    def from_dict(cls, data: Any, source: str = "") -> PmuConfig:
        return parse_config(cls, data, source)


class PmuFleetConfig(BaseModel):
    """All PMUs of a graph: shared ``defaults`` overridden per PMU (dicts merged one level deep).

    Per-PMU seeds default to ``seed + index`` so every stream is distinct and reproducible.
    """

    model_config = ConfigDict(extra="forbid")

    seed: int = 0
    defaults: dict[str, Any] = Field(default_factory=dict)
    pmus: list[dict[str, Any]] = Field(default_factory=list)

    @model_validator(mode="after")
    def _ids(self) -> PmuFleetConfig:
        ids = [p.get("pmu_id") for p in self.pmus]
        dup = sorted({str(x) for x in ids if ids.count(x) > 1})
        if dup:
            raise ValueError(f"duplicate pmu_id: {dup}")
        return self

    def build(self, source: str = "") -> list[PmuConfig]:
        out = []
        for i, over in enumerate(self.pmus):
            merged: dict[str, Any] = {"seed": self.seed + i}
            for k, v in self.defaults.items():
                merged[k] = dict(v) if isinstance(v, dict) else v
            for k, v in over.items():
                if isinstance(v, dict) and isinstance(merged.get(k), dict):
                    merged[k] = {**merged[k], **v}
                else:
                    merged[k] = v
            out.append(parse_config(PmuConfig, merged, source, prefix=f"pmus[{i}]"))
        return out

    @classmethod
    def from_dict(cls, data: Any, source: str = "") -> list[PmuConfig]:
        return parse_config(cls, data, source).build(source)

    @classmethod
    def from_yaml(cls, path: str | Path, key: str | None = None) -> list[PmuConfig]:
        return cls.from_dict(read_yaml(path, "PMU config", key), str(path))
