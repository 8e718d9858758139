"""Feature and target standardisation, fitted on the training split only."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class Scaler:
    """z = (x - mean) / std per feature; constant features get std 1 (they carry no information)."""

    mean: np.ndarray
    std: np.ndarray

    @classmethod
    def fit(cls, x: np.ndarray) -> Scaler:
        x = np.asarray(x, float)
        mean = x.mean(axis=0)
        std = x.std(axis=0)
        std = np.where(std > 1e-12 * np.maximum(1.0, np.abs(mean)), std, 1.0)
        return cls(mean=mean, std=std)

    def transform(self, x: np.ndarray) -> np.ndarray:
        return (np.asarray(x, float) - self.mean) / self.std

    def inverse(self, z: np.ndarray) -> np.ndarray:
        return np.asarray(z, float) * self.std + self.mean

    def to_dict(self) -> dict:
        return {"mean": self.mean.tolist(), "std": self.std.tolist()}

    @classmethod
    def from_dict(cls, d: dict) -> Scaler:
        return cls(mean=np.asarray(d["mean"], float), std=np.asarray(d["std"], float))


@dataclass
class TargetScaler:
    """The model predicts t = (log S - mu) / sigma; fitted on the valid training samples.

    `to_S` clips t to [lo, hi] = the training range of t widened by `margin` (in sigma units), so a
    wildly extrapolated prediction reports a bounded S instead of overflowing; the decision's
    argmin is taken on the unclipped t.
    """

    mu: float
    sigma: float
    lo: float = -np.inf
    hi: float = np.inf

    @classmethod
    def fit(cls, S: np.ndarray, mask: np.ndarray, margin: float = 3.0) -> TargetScaler:
        logs = np.log(S[mask])
        sigma = float(logs.std())
        sigma = sigma if sigma > 1e-12 else 1.0
        mu = float(logs.mean())
        t = (logs - mu) / sigma
        return cls(mu=mu, sigma=sigma, lo=float(t.min() - margin), hi=float(t.max() + margin))

    def to_t(self, S: np.ndarray) -> np.ndarray:
        with np.errstate(invalid="ignore", divide="ignore"):
            return (np.log(S) - self.mu) / self.sigma

    def to_S(self, t: np.ndarray) -> np.ndarray:
        return np.exp(np.clip(np.asarray(t, float), self.lo, self.hi) * self.sigma + self.mu)

    def to_dict(self) -> dict:
        d = {"mu": self.mu, "sigma": self.sigma}
        if np.isfinite(self.lo) and np.isfinite(self.hi):
            d.update(lo=self.lo, hi=self.hi)
        return d

    @classmethod
    def from_dict(cls, d: dict) -> TargetScaler:
        return cls(
            mu=float(d["mu"]),
            sigma=float(d["sigma"]),
            lo=float(d.get("lo", -np.inf)),
            hi=float(d.get("hi", np.inf)),
        )
