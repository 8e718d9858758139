"""The paper's three repair methods behind one interface, and the history they learn from.

A method sees the supervisor's :class:`History` (one row per published frame, measured values
only, NaN where nothing was measured) through :meth:`RepairMethod.on_frame`, and fills a frame's
missing channels with :meth:`RepairMethod.estimate`, which returns NaN where it cannot (not yet
trained, channel never seen); the supervisor then falls back to the statistical method.

* ``statistical``: median (or mean) of the channel's last ``window`` measured values; the last
  value ever measured when the window holds none.
* ``minimal-error``: the least-squares (conditional-Gaussian) estimate of the missing channels
  given the known ones, ``z_m = -P_mm^{-1} P_mk z_k`` with ``P`` the regularised inverse
  correlation of the standardised channels, fitted on exponentially forgotten pairwise moments
  of the history (so rows with gaps still count).
* ``dnn``: a small MLP fed ``[z * known, known]`` and trained online as a masked denoiser: whole
  PMUs are hidden at random in history rows and the net learns to restore them.
"""

from __future__ import annotations

import math
import warnings
from abc import ABC, abstractmethod

import numpy as np
from scipy.linalg import lapack

from tac.repair.config import DnnConfig, MinimalErrorConfig, StatisticalConfig
from tac.repair.quality import Quality

__all__ = [
    "History",
    "RepairMethod",
    "StatisticalRepair",
    "MinimalErrorRepair",
    "DnnRepair",
    "make_method",
]


class History:
    """Ring buffer of the last ``capacity`` frames' measured values (NaN = not measured)."""

    def __init__(self, n_channels: int, capacity: int) -> None:
        self.n = n_channels
        self.capacity = capacity
        self.vals = np.full((capacity, n_channels), np.nan)
        self.slots = np.full(capacity, -1, dtype=np.int64)
        self.count = 0  # rows ever appended
        self.newest_slot = -1
        self.last_value = np.full(n_channels, np.nan)  # last measured value ever, per channel

    def append(self, slot: int, values: np.ndarray) -> None:
        i = self.count % self.capacity
        self.vals[i] = values
        self.slots[i] = slot
        self.count += 1
        self.newest_slot = slot
        known = ~np.isnan(values)
        self.last_value[known] = values[known]

    def update(self, slot: int, cols: np.ndarray, values: np.ndarray) -> bool:
        """Write a late measurement into the row of ``slot`` if it is still held."""
        back = self.newest_slot - slot
        if back < 0 or back >= min(self.count, self.capacity):
            return False
        i = (self.count - 1 - back) % self.capacity
        if self.slots[i] != slot:
            return False
        row = self.vals[i]
        row[cols] = np.where(np.isnan(values), row[cols], values)
        return True

    def _index(self, start: int, stop: int) -> np.ndarray:
        return np.arange(start, stop) % self.capacity

    def last(self, n: int, cols: np.ndarray | None = None) -> np.ndarray:
        """The most recent ``n`` rows (fewer if not held), oldest first."""
        n = min(n, self.count, self.capacity)
        idx = self._index(self.count - n, self.count)
        return self.vals[idx] if cols is None else self.vals[np.ix_(idx, cols)]

    def rows(self, start: int, stop: int) -> np.ndarray:
        """Rows by append number ``[start, stop)``, clipped to what is still held."""
        start = max(start, self.count - self.capacity)
        return self.vals[self._index(start, stop)] if stop > start else self.vals[:0]


def _nanstat(v: np.ndarray, statistic: str) -> np.ndarray:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return np.nanmedian(v, axis=0) if statistic == "median" else np.nanmean(v, axis=0)


def _spd_inv(a: np.ndarray) -> np.ndarray | None:
    """Inverse of a symmetric positive-definite matrix via Cholesky; None if not SPD."""
    c, info = lapack.dpotrf(a, lower=0, clean=0, overwrite_a=0)
    if info != 0:
        return None
    inv, info = lapack.dpotri(c, lower=0)
    if info != 0:
        return None
    return np.triu(inv) + np.triu(inv, 1).T


class RepairMethod(ABC):
    name: str = ""
    flag: Quality = Quality.MISSING

    def __init__(self, history: History) -> None:
        self.history = history

    def on_frame(self, repaired: np.ndarray | None = None) -> None:  # noqa: B027 - optional hook
        """A new row has been appended to the history (learn from it); ``repaired`` is the
        frame as published (measured values plus the repairs)."""

    def load_history(self, values: np.ndarray) -> None:  # noqa: B027 - optional hook
        """Learn from historical data (rows = consecutive frames, NaN = not measured) before or
        beside the online history, e.g. PMU traces of simulated faults."""

    @property
    def ready(self) -> bool:
        return True

    @abstractmethod
    def estimate(self, x: np.ndarray, missing: np.ndarray) -> np.ndarray:
        """Estimates of ``x[missing]`` (``missing``: channel indices); NaN where none."""


class StatisticalRepair(RepairMethod):
    name = "statistical"
    flag = Quality.REPAIRED_STATISTICAL

    def __init__(self, history: History, cfg: StatisticalConfig | None = None) -> None:
        super().__init__(history)
        self.cfg = cfg or StatisticalConfig()

    @property
    def ready(self) -> bool:
        return self.history.count > 0

    def estimate(self, x: np.ndarray, missing: np.ndarray) -> np.ndarray:
        if self.history.count == 0:
            return np.full(len(missing), np.nan)
        est = _nanstat(self.history.last(self.cfg.window, missing), self.cfg.statistic)
        gap = np.isnan(est)
        if gap.any():
            est[gap] = self.history.last_value[missing[gap]]
        return est


class MinimalErrorRepair(RepairMethod):
    """Least-squares estimate of missing channels from the known ones (conditional Gaussian).

    The model is fitted on deviations ``d = x - b`` from a per-channel baseline ``b`` (an EMA
    of the published, repaired frames over ``baseline`` frames; with ``baseline: 0`` a fixed
    first value, i.e. a stationary model). A missing channel is estimated as ``b_m + d_m`` with
    ``d_m`` the conditional mean given the known ``d_k``: with no correlation learnt yet this is
    the baseline itself, and slow drifts or a new operating point after a fault are absorbed by
    the baseline rather than extrapolated by a stale regression.

    Moments are exponentially forgotten over ``window`` frames. Rows with gaps are folded in
    the EM way: their missing entries are imputed with the current model and the conditional
    covariance is added, so the fitted covariance stays consistent (plain pairwise moments make
    the small eigenvalues, which the regression relies on, unreliable). The first fit, on
    ``min_history`` rows, starts from pairwise moments and runs ``em_iters`` EM passes.
    """

    name = "minimal-error"
    flag = Quality.REPAIRED_MINIMAL_ERROR
    em_iters = 3

    def __init__(
        self, history: History, cfg: MinimalErrorConfig | None = None, settle: int = 1
    ) -> None:
        super().__init__(history)
        self.cfg = cfg or MinimalErrorConfig()
        self.settle = max(0, settle)  # rows this young may still get late data: not folded yet
        n = history.n
        self.lam = 1.0 - 1.0 / self.cfg.window
        self.alpha = 1.0 / self.cfg.baseline if self.cfg.baseline > 0 else 0.0
        self.base = np.full(n, np.nan)  # baseline for the next frame
        self.base_rows = np.full((history.capacity, n), np.nan)  # baseline each row was seen with
        self._reset_moments()
        self.folded = 0  # history rows folded into the moments
        self.refits = 0
        self.mu = np.zeros(n)
        self.sd = np.ones(n)
        self.valid = np.zeros(n, dtype=bool)
        self.P: np.ndarray | None = None
        self.prior: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None = None
        self._bootstrapped = False

    def load_history(self, values: np.ndarray, weight: float | None = None) -> None:
        """Fixed prior moments from historical rows, added to the online ones at every refit
        with a total weight of ``weight`` frames (default: ``window``, i.e. as much as the
        online history at full strength). The model is usable at once."""
        v = np.asarray(values, dtype=float)
        if v.ndim != 2 or v.shape[1] != self.history.n or len(v) < 3:
            raise ValueError(f"historical data must be [T >= 3, {self.history.n}], got {v.shape}")
        base = np.full_like(v, np.nan)  # the baseline each row would have been seen with
        b = v[0].copy()
        for t in range(1, len(v)):
            base[t] = b
            ok = ~np.isnan(v[t])
            new = ok & np.isnan(b)
            b[new] = v[t, new]
            upd = ok & ~new
            b[upd] += self.alpha * (v[t, upd] - b[upd])
        y = (v - base)[1:]
        m = ~np.isnan(y)
        y0 = np.where(m, y, 0.0)
        mf = m.astype(float)
        k = (self.cfg.window if weight is None else weight) / len(y)
        self.prior = (k * y0.sum(0), k * mf.sum(0), k * (y0.T @ y0), k * (mf.T @ mf))
        self._refit()

    def _reset_moments(self) -> None:
        n = self.history.n
        self.s1 = np.zeros(n)
        self.n1 = np.zeros(n)
        self.s2 = np.zeros((n, n))
        self.n2 = np.zeros((n, n))

    @property
    def ready(self) -> bool:
        return self.P is not None

    def on_frame(self, repaired: np.ndarray | None = None) -> None:
        h = self.history
        self.base_rows[(h.count - 1) % h.capacity] = self.base
        if repaired is None:  # no published frame given: follow the measured values
            repaired = h.vals[(h.count - 1) % h.capacity]
        ok = ~np.isnan(repaired)
        new = ok & np.isnan(self.base)
        self.base[new] = repaired[new]
        upd = ok & ~new
        self.base[upd] += self.alpha * (repaired[upd] - self.base[upd])
        upto = h.count - self.settle
        if not self._bootstrapped:
            if upto >= self.cfg.min_history:
                self._bootstrapped = True
                start = max(0, upto - h.capacity, h.count - h.capacity)
                rows, base = self._rows(start, upto)
                if self.P is None:  # no prior: start from pairwise moments
                    self._fold(rows, base, impute=False)
                    self._refit()
                for _ in range(self.em_iters):
                    self._reset_moments()
                    self._fold(rows, base, impute=True)
                    self._refit()
                self.folded = upto
        elif upto - self.folded >= self.cfg.refit_every:
            self._fold(*self._rows(self.folded, upto), impute=True)
            self.folded = upto
            self._refit()

    def _rows(self, start: int, stop: int) -> tuple[np.ndarray, np.ndarray]:
        h = self.history
        start = max(start, h.count - h.capacity)
        idx = np.arange(start, stop) % h.capacity
        return h.vals[idx], self.base_rows[idx]

    def _fold(self, v: np.ndarray, base: np.ndarray, impute: bool) -> None:
        if len(v) == 0:
            return
        b = len(v)
        w = self.lam ** np.arange(b - 1, -1, -1, dtype=float)
        decay = self.lam**b
        extra = np.zeros_like(self.s2)
        y = v - base
        if impute and self.P is not None:
            for r in range(b):
                miss = np.flatnonzero(np.isnan(y[r]) & self.valid)
                if len(miss) == 0:
                    continue
                est, cz = self._conditional_d(y[r], miss, with_cov=True)
                y[r, miss] = est
                sdm = self.sd[miss]
                extra[np.ix_(miss, miss)] += w[r] * cz * np.outer(sdm, sdm)
        m = ~np.isnan(y)
        y0 = np.where(m, y, 0.0)
        mw = m * w[:, None]
        yw = y0 * w[:, None]
        self.s1 = decay * self.s1 + yw.sum(axis=0)
        self.n1 = decay * self.n1 + mw.sum(axis=0)
        self.s2 = decay * self.s2 + yw.T @ y0 + extra
        self.n2 = decay * self.n2 + mw.T @ m.astype(float)

    def _refit(self) -> None:
        s1, n1, s2, n2 = self.s1, self.n1, self.s2, self.n2
        if self.prior is not None:
            p1, q1, p2, q2 = self.prior
            s1, n1, s2, n2 = s1 + p1, n1 + q1, s2 + p2, n2 + q2
        valid = n1 > 1.0
        mu = np.where(valid, s1 / np.maximum(n1, 1e-12), 0.0)
        pair_ok = n2 > 0.5
        e2 = np.where(pair_ok, s2 / np.maximum(n2, 1e-12), 0.0)
        cov = np.where(pair_ok, e2 - np.outer(mu, mu), 0.0)
        var = np.clip(np.diag(cov).copy(), 0.0, None)
        level = np.nan_to_num(np.abs(self.history.last_value))
        floor = (1e-9 * (1.0 + level)) ** 2
        sd = np.sqrt(np.maximum(var, floor))
        r = np.clip(cov / np.outer(sd, sd), -1.0, 1.0)
        r[~valid, :] = 0.0
        r[:, ~valid] = 0.0
        np.fill_diagonal(r, 1.0)
        r[np.diag_indices_from(r)] += self.cfg.ridge
        p_ = _spd_inv(r) if self.P is not None else None  # EM moments: PSD, Cholesky is enough
        if p_ is None:  # pairwise moments need not be PSD: clip the spectrum, then ridge
            ev, vec = np.linalg.eigh(r - self.cfg.ridge * np.eye(len(r)))
            ev = np.clip(ev, 0.0, None) + self.cfg.ridge
            p_ = (vec / ev) @ vec.T
        self.P = p_
        self.mu, self.sd, self.valid = mu, sd, valid
        self.refits += 1

    def _conditional_d(
        self, d: np.ndarray, mi: np.ndarray, with_cov: bool = False
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """Conditional mean of the deviations ``d[mi]`` given the other valid, known ones, and
        optionally its covariance in standardised units."""
        assert self.P is not None
        known = ~np.isnan(d) & self.valid
        known[mi] = False
        ki = np.flatnonzero(known)
        zk = (d[ki] - self.mu[ki]) / self.sd[ki]
        p_mm = self.P[np.ix_(mi, mi)]
        p_mk = self.P[np.ix_(mi, ki)]
        if with_cov:
            cz = _spd_inv(p_mm)
            if cz is None:
                cz = np.linalg.pinv(p_mm)
            zm = -cz @ (p_mk @ zk)
        else:
            cz = None
            zm = -np.linalg.solve(p_mm, p_mk @ zk)
        return self.mu[mi] + self.sd[mi] * zm, cz

    def estimate(self, x: np.ndarray, missing: np.ndarray) -> np.ndarray:
        out = np.full(len(missing), np.nan)
        if self.P is None:
            return out
        ok = self.valid[missing] & ~np.isnan(self.base[missing])
        if ok.any():
            mi = missing[ok]
            out[ok] = self.base[mi] + self._conditional_d(x - self.base, mi)[0]
        return out


class DnnRepair(RepairMethod):
    name = "dnn"
    flag = Quality.REPAIRED_DNN

    def __init__(self, history: History, groups: np.ndarray, cfg: DnnConfig | None = None) -> None:
        super().__init__(history)
        import torch  # noqa: PLC0415 - only the DNN method needs torch

        self.torch = torch
        self.cfg = cfg = cfg or DnnConfig()
        if torch.get_num_threads() != cfg.threads:
            torch.set_num_threads(cfg.threads)
        n = history.n
        self.groups = np.asarray(groups, dtype=np.int64)  # channel -> PMU index
        self.n_groups = int(self.groups.max()) + 1 if n else 0
        self.device = torch.device(cfg.device)
        gen = torch.Generator().manual_seed(cfg.seed)
        layers: list[torch.nn.Module] = []
        width = 2 * n
        for _ in range(cfg.layers):
            lin = torch.nn.Linear(width, cfg.hidden)
            layers += [lin, torch.nn.SiLU()]
            width = cfg.hidden
        layers.append(torch.nn.Linear(width, n))
        self.net = torch.nn.Sequential(*layers)
        with torch.no_grad():
            for p in self.net.parameters():
                if p.dim() == 2:
                    bound = 1.0 / math.sqrt(p.shape[1])
                    p.copy_(torch.empty(p.shape).uniform_(-bound, bound, generator=gen))
                else:
                    p.zero_()
        self.net.to(self.device)
        self.opt = torch.optim.Adam(self.net.parameters(), lr=cfg.lr)
        self.rng = np.random.default_rng(cfg.seed)
        self.mu = np.zeros(n)
        self.sd = np.ones(n)
        self.valid = np.zeros(n, dtype=bool)
        self.trained = False
        self.frames = 0
        self.steps_done = 0
        self.last_loss = math.nan
        self.hist: np.ndarray | None = None  # historical rows (load_history)
        self._warm = 0  # warm-up steps done
        self.zclip = 20.0  # standardised inputs/outputs are clipped to +-zclip

    @property
    def ready(self) -> bool:
        return self.trained

    def load_history(self, values: np.ndarray) -> None:
        """Train on historical rows now (``warmup_steps``); later online steps keep drawing
        ``historical_fraction`` of each batch from them."""
        v = np.asarray(values, dtype=float)
        if v.ndim != 2 or v.shape[1] != self.history.n or len(v) < 1:
            raise ValueError(f"historical data must be [T, {self.history.n}], got {v.shape}")
        self.hist = v
        self._renorm()
        self._train(self.cfg.warmup_steps)
        self.trained = True

    def on_frame(self, repaired: np.ndarray | None = None) -> None:
        self.frames += 1
        cfg = self.cfg
        if self.history.count < cfg.min_history:
            return
        if not self.trained:  # warm-up, spread over frames so that no poll blocks long
            if self._warm == 0:
                self._renorm()
            k = min(cfg.warmup_chunk, cfg.warmup_steps - self._warm)
            self._train(k)
            self._warm += k
            self.trained = self._warm >= cfg.warmup_steps
            return
        if self.frames % cfg.renorm_every == 0:
            self._renorm()
        if self.frames % cfg.train_every == 0:
            self._train(cfg.steps)

    def _renorm(self) -> None:
        v = self.history.last(self.cfg.buffer)
        if self.hist is not None:
            v = np.concatenate((v, self.hist))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            mu = np.nanmean(v, axis=0)
            sd = np.nanstd(v, axis=0)
        self.valid = np.isfinite(mu)
        self.mu = np.where(self.valid, mu, 0.0)
        floor = 1e-9 * (1.0 + np.abs(self.mu))
        self.sd = np.where(np.isfinite(sd), np.maximum(sd, floor), 1.0)

    def _train(self, steps: int) -> None:
        torch, cfg = self.torch, self.cfg
        v = self.history.last(cfg.buffer)
        hist = self.hist
        if (len(v) == 0 and hist is None) or steps <= 0:
            return
        n_h = 0
        if hist is not None:
            n_h = cfg.batch if len(v) == 0 else int(round(cfg.batch * cfg.historical_fraction))
        self.net.train()
        for _ in range(steps):
            rows = (
                v[self.rng.integers(0, len(v), size=cfg.batch - n_h)] if n_h < cfg.batch else None
            )
            if n_h:
                hrows = hist[self.rng.integers(0, len(hist), size=n_h)]
                rows = hrows if rows is None else np.concatenate((rows, hrows))
            z = np.clip((rows - self.mu) / self.sd, -self.zclip, self.zclip)
            m = ~np.isnan(z) & self.valid
            hide_g = self.rng.random((cfg.batch, self.n_groups)) < cfg.mask_prob
            hide = hide_g[:, self.groups] | (self.rng.random(z.shape) < 0.05)
            seen = m & ~hide
            target = m & hide
            z0 = np.where(m, z, 0.0)
            inp = np.concatenate((z0 * seen, seen), axis=1).astype(np.float32)
            zt = torch.from_numpy(z0.astype(np.float32)).to(self.device)
            wt = torch.from_numpy(target.astype(np.float32)).to(self.device)
            out = self.net(torch.from_numpy(inp).to(self.device))
            loss = (((out - zt) ** 2) * wt).sum() / wt.sum().clamp(min=1.0)
            self.opt.zero_grad(set_to_none=True)
            loss.backward()
            self.opt.step()
            self.steps_done += 1
        self.last_loss = float(loss.detach())

    def estimate(self, x: np.ndarray, missing: np.ndarray) -> np.ndarray:
        out = np.full(len(missing), np.nan)
        if not self.trained:
            return out
        torch = self.torch
        z = np.clip((x - self.mu) / self.sd, -self.zclip, self.zclip)
        seen = ~np.isnan(z) & self.valid
        seen[missing] = False
        inp = np.concatenate((np.where(seen, z, 0.0), seen)).astype(np.float32)[None, :]
        self.net.eval()
        with torch.no_grad():
            zo = self.net(torch.from_numpy(inp).to(self.device))[0].cpu().numpy()
        zo = np.clip(zo, -self.zclip, self.zclip)
        ok = self.valid[missing]
        out[ok] = self.mu[missing[ok]] + self.sd[missing[ok]] * zo[missing[ok]]
        return out


def make_method(
    name: str,
    history: History,
    *,
    statistical: StatisticalConfig | None = None,
    minimal_error: MinimalErrorConfig | None = None,
    dnn: DnnConfig | None = None,
    groups: np.ndarray | None = None,
    settle: int = 1,
) -> RepairMethod | None:
    """The method called ``name`` (``statistical``, ``minimal-error``, ``dnn``; ``none``: None)."""
    if name == "none":
        return None
    if name == "statistical":
        return StatisticalRepair(history, statistical)
    if name == "minimal-error":
        return MinimalErrorRepair(history, minimal_error, settle=settle)
    if name == "dnn":
        if groups is None:
            groups = np.arange(history.n)
        return DnnRepair(history, groups, dnn)
    raise ValueError(
        f"unknown repair method {name!r}; choose one of statistical, minimal-error, dnn, none"
    )
