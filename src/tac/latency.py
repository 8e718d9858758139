"""Injected latencies, in sim-time seconds: one distribution class for every link of the graph.

PMU transport, coordinator compute, command transport and actuation all use :class:`Latency`
(fixed, uniform, normal, exponential, plus a loss probability) and, where something must be held
until it is due, :class:`DelayQueue`.

YAML forms accepted by :meth:`Latency.model_validate` (and so anywhere a ``Latency`` is a field)::

    latency: 0.149                                  # fixed 149 ms, no loss
    latency: {kind: uniform, low: 0.02, high: 0.05}
    latency: {kind: normal, mean: 0.05, std: 0.01}   # clipped below at `min` (default 0)
    latency: {kind: exponential, offset: 0.02, mean: 0.03, loss: 0.01}

Exponential is ``offset + Exp(mean)`` (``mean`` is the mean of the exponential part).
"""

from __future__ import annotations

import heapq
import itertools
from collections.abc import Iterator
from typing import Any, Generic, Literal, TypeVar

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from tac.config import format_validation_error, parse_config  # noqa: F401  (re-exported)

__all__ = ["Latency", "DelayQueue", "parse_config", "format_validation_error"]

LatencyKind = Literal["fixed", "uniform", "normal", "exponential"]


class Latency(BaseModel):
    """A latency distribution (seconds of sim time) with a loss probability."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    kind: LatencyKind = "fixed"
    value: float = Field(0.0, ge=0.0, description="fixed: the latency")
    low: float = Field(0.0, ge=0.0, description="uniform: lower bound")
    high: float = Field(0.0, ge=0.0, description="uniform: upper bound")
    mean: float = Field(0.0, ge=0.0, description="normal: mean; exponential: mean of Exp part")
    std: float = Field(0.0, ge=0.0, description="normal: standard deviation")
    offset: float = Field(0.0, ge=0.0, description="exponential: constant added")
    min: float = Field(0.0, ge=0.0, description="normal: draws are clipped below at this")
    loss: float = Field(0.0, ge=0.0, le=1.0, description="probability that the item is lost")

    @model_validator(mode="before")
    @classmethod
    def _scalar_is_fixed(cls, data: Any) -> Any:
        if isinstance(data, int | float) and not isinstance(data, bool):
            return {"kind": "fixed", "value": float(data)}
        return data

    @model_validator(mode="after")
    def _check(self) -> Latency:
        if self.kind == "uniform" and self.high < self.low:
            raise ValueError(
                f"uniform latency needs high >= low (low={self.low}, high={self.high})"
            )
        return self

    # -- factories -------------------------------------------------------------------------
    @classmethod
    def fixed(cls, value: float, loss: float = 0.0) -> Latency:
        return cls(kind="fixed", value=value, loss=loss)

    @classmethod
    def uniform(cls, low: float, high: float, loss: float = 0.0) -> Latency:
        return cls(kind="uniform", low=low, high=high, loss=loss)

    @classmethod
    def normal(cls, mean: float, std: float, loss: float = 0.0, min: float = 0.0) -> Latency:
        return cls(kind="normal", mean=mean, std=std, loss=loss, min=min)

    @classmethod
    def exponential(cls, mean: float, offset: float = 0.0, loss: float = 0.0) -> Latency:
        return cls(kind="exponential", mean=mean, offset=offset, loss=loss)

    # -- properties ------------------------------------------------------------------------
    @property
    def expected(self) -> float:
        """Mean latency of the items that are not lost (normal: before clipping)."""
        if self.kind == "fixed":
            return self.value
        if self.kind == "uniform":
            return 0.5 * (self.low + self.high)
        if self.kind == "normal":
            return max(self.mean, self.min)
        return self.offset + self.mean

    # -- sampling --------------------------------------------------------------------------
    def sample(self, rng: np.random.Generator, size: int | None = None) -> float | np.ndarray:
        """Latency draw(s) in seconds; lost items are ``inf``."""
        n = 1 if size is None else int(size)
        if self.kind == "fixed":
            d = np.full(n, self.value)
        elif self.kind == "uniform":
            d = rng.uniform(self.low, self.high, n)
        elif self.kind == "normal":
            d = np.maximum(rng.normal(self.mean, self.std, n), self.min)
        else:
            d = self.offset + (rng.exponential(self.mean, n) if self.mean > 0 else np.zeros(n))
        if self.loss > 0.0:
            d = np.where(rng.random(n) < self.loss, np.inf, d)
        return float(d[0]) if size is None else d

    def draw(self, rng: np.random.Generator) -> float | None:
        """One latency in seconds, or ``None`` when the item is lost."""
        if self.kind == "fixed" and self.loss == 0.0:  # no draw either way: no array per item
            return float(self.value)
        d = self.sample(rng)
        return None if d == np.inf else float(d)


T = TypeVar("T")


class DelayQueue(Generic[T]):
    """Items held until their due (arrival) time in sim time; ties leave in push order."""

    def __init__(self) -> None:
        self._heap: list[tuple[float, int, T]] = []
        self._count = itertools.count()

    def push(self, due: float, item: T) -> None:
        heapq.heappush(self._heap, (float(due), next(self._count), item))

    def pop_due(self, now: float) -> list[tuple[float, T]]:
        """All items with ``due <= now``, earliest first, as ``(due, item)``."""
        out = []
        while self._heap and self._heap[0][0] <= now:
            due, _, item = heapq.heappop(self._heap)
            out.append((due, item))
        return out

    def next_due(self) -> float | None:
        return self._heap[0][0] if self._heap else None

    def clear(self) -> None:
        self._heap.clear()

    def __len__(self) -> int:
        return len(self._heap)

    def __iter__(self) -> Iterator[tuple[float, T]]:
        return ((d, it) for d, _, it in sorted(self._heap))
