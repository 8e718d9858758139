"""The coordinator's decision: y0 -> the combination of DCs with the lowest estimated Total Action.

    from tac.learn import load_model
    from tac.coordinate import Coordinator, decide
    model = load_model("models/kundur/structured", case_hash=..., dc_ids=..., n_features=...)
    coord = Coordinator(model)                 # pre-builds all 2^n_c combinations and their embeddings
    d = coord.decide(y0, in_service=[True, False, True, True])
    d.q                                        # [n_c] uint8; out-of-service DCs are 0
    decide(model, y0, in_service)              # same, with a Coordinator cached per model

`y0` is the raw (unscaled) feature vector in `model.feature_names` order: the pre-fault tie-line
flows then the generator-bus frequency deviations at clearing. Out-of-service DCs are forced off
and left out of the search (the combinations where they are on are never candidates).

Methods: ``exhaustive`` (one batched evaluation of the pre-computed combinations, argmin),
``sequential`` (the paper's per-DC sequence), ``local`` (greedy best-improvement 1-/2-flip local
search with restarts, for large n_c), ``auto`` (exhaustive up to `max_exhaustive` DCs, else local).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import torch

from tac.errors import ConfigError
from tac.learn.artifact import TAModel
from tac.learn.data import all_combos

from .search import exhaustive, local_search, sequential

METHODS = ("auto", "exhaustive", "sequential", "local")


@dataclass
class Decision:
    q: np.ndarray  # [n_c] uint8, in dc_ids order
    dc_ids: list[str]
    S_hat_chosen: float
    S_hat_all_off: float
    S_hat_all: np.ndarray | None  # [2^n_c] estimate per combination (code k: bit l = DC l); NaN =
    # excluded (an out-of-service DC on); None when the method did not evaluate all of them
    excluded: list[str]  # out-of-service DC ids
    inference_ms: float
    method: str
    evaluations: int
    model_id: str = ""
    extra: dict = field(default_factory=dict)

    @property
    def code(self) -> int:
        """Index of the chosen combination in `S_hat_all` / `all_combos(n_c)`."""
        return int(sum(int(v) << i for i, v in enumerate(self.q)))


class Coordinator:
    """A model prepared for repeated decisions (tensors pre-built, inference mode, CPU friendly)."""

    def __init__(
        self,
        model: TAModel,
        method: str = "auto",
        max_exhaustive: int = 16,
        threads: int | None = None,
        local_restarts: int = 8,
    ) -> None:
        if method not in METHODS:
            raise ConfigError(f"coordinator method {method!r}: use one of {METHODS}")
        if threads is not None:
            torch.set_num_threads(threads)
        self.model = model
        self.net = model.net.eval()
        self.n_c = model.n_c
        self.method = method
        self.max_exhaustive = max_exhaustive
        self.local_restarts = local_restarts
        dev = model.device()
        self._mean = torch.as_tensor(model.scaler.mean, dtype=torch.float32, device=dev)
        self._inv_std = torch.as_tensor(1.0 / model.scaler.std, dtype=torch.float32, device=dev)
        self._mu, self._sigma = model.target.mu, model.target.sigma
        self._dev = dev
        self._e_all = None
        self._codes = None
        self._valid: dict[int, torch.Tensor] = {}
        if self.n_c <= max_exhaustive:
            with torch.inference_mode():
                c = torch.as_tensor(all_combos(self.n_c), dtype=torch.float32, device=dev)
                self._e_all = self.net.combo(c)
                self._codes = torch.arange(2**self.n_c, device=dev)

    def warm_up(self, repeats: int = 20) -> float:
        """Decide on the scaler's mean y0 (and every single-DC outage) `repeats` times, so that
        the first live decision finds allocations, kernels and caches ready; the last ms."""
        y0 = self.model.scaler.mean
        d = None
        for i in range(repeats):
            mask = np.ones(self.n_c, bool)
            if i % 2:
                mask[(i // 2) % self.n_c] = False
            d = self.decide(y0, mask)
        self.decide(y0)
        return d.inference_ms if d is not None else 0.0

    def keep_warm(self) -> float:
        """One decision on the scaler's mean y0, between events: an idle process's caches go
        cold (the plant and the DDS threads run meanwhile), and the first live decision then
        took several times the bench's p99; the ms."""
        return self.decide(self.model.scaler.mean).inference_ms

    # -- helpers ---------------------------------------------------------------------------
    def _state(self, y0) -> torch.Tensor:
        x = torch.as_tensor(np.asarray(y0, np.float32).reshape(1, -1), device=self._dev)
        if x.shape[1] != self._mean.shape[0]:
            raise ConfigError(
                f"y0 has {x.shape[1]} features, model {self.model.model_id!r} "
                f"expects {self._mean.shape[0]} ({self.model.feature_names[:3]}...)"
            )
        return self.net.state((x - self._mean) * self._inv_std)

    def _mask(self, in_service) -> np.ndarray:
        if in_service is None:
            return np.ones(self.n_c, bool)
        if isinstance(in_service, dict):
            unknown = set(in_service) - set(self.model.dc_ids)
            if unknown:
                raise ConfigError(f"in_service names unknown DCs {sorted(unknown)}")
            return np.array([bool(in_service.get(d, True)) for d in self.model.dc_ids])
        m = np.asarray(in_service, bool).reshape(-1)
        if m.shape[0] != self.n_c:
            raise ConfigError(f"in_service has {m.shape[0]} entries, model has {self.n_c} DCs")
        return m

    def _valid_mask(self, oos_bits: int) -> torch.Tensor:
        v = self._valid.get(oos_bits)
        if v is None:
            v = (self._codes & oos_bits) == 0
            self._valid[oos_bits] = v
        return v

    def score_fn(self, s: torch.Tensor):
        """Batch scorer on standardised log TA for a fixed state (used by the searches)."""

        def f(c: np.ndarray) -> np.ndarray:
            ct = torch.as_tensor(c, dtype=torch.float32, device=self._dev)
            return self.net.score(s, self.net.combo(ct))[0].cpu().numpy()

        return f

    def to_S(self, t):
        return self.model.target.to_S(t)

    # -- the decision ------------------------------------------------------------------------
    def decide(self, y0, in_service=None, method: str | None = None) -> Decision:
        t0 = time.perf_counter()
        method = method or self.method
        if method not in METHODS:
            raise ConfigError(f"coordinator method {method!r}: use one of {METHODS}")
        mask = self._mask(in_service)
        free = np.nonzero(mask)[0]
        if method == "auto":
            method = "exhaustive" if self.n_c <= self.max_exhaustive else "local"
        with torch.inference_mode():
            s = self._state(y0)
            S_all = None
            if method == "exhaustive" and self._e_all is not None:
                t = self.net.score(s, self._e_all)[0]
                oos = int(sum(1 << int(i) for i in np.nonzero(~mask)[0]))
                if oos:
                    t = t.masked_fill(~self._valid_mask(oos), float("inf"))
                k = int(torch.argmin(t))
                tv = t.cpu().numpy().astype(float)
                t_chosen, t_off = tv[k], tv[0]
                q = ((k >> np.arange(self.n_c)) & 1).astype(np.uint8)
                S_all = self.to_S(tv)
                S_all[~np.isfinite(tv)] = np.nan
                n_eval = int(np.isfinite(tv).sum())
            else:
                fn = self.score_fn(s)
                if method == "exhaustive":
                    r = exhaustive(fn, self.n_c, free)
                elif method == "sequential":
                    r = sequential(fn, self.n_c, free)
                else:
                    r = local_search(fn, self.n_c, free, restarts=self.local_restarts)
                q, t_chosen, n_eval = r.q, r.value, r.evaluations
                t_off = float(fn(np.zeros((1, self.n_c), np.uint8))[0])
        ms = (time.perf_counter() - t0) * 1e3
        return Decision(
            q=q,
            dc_ids=list(self.model.dc_ids),
            S_hat_chosen=float(self.to_S(t_chosen)),
            S_hat_all_off=float(self.to_S(t_off)),
            S_hat_all=S_all,
            excluded=[d for d, m in zip(self.model.dc_ids, mask, strict=True) if not m],
            inference_ms=ms,
            method=method,
            evaluations=n_eval,
            model_id=self.model.model_id,
        )


_CACHE: dict[int, tuple[TAModel, Coordinator]] = {}


def decide(
    model: TAModel | Coordinator, y0, in_service_mask=None, method: str = "auto"
) -> Decision:
    """Decide with `model` (a Coordinator is built once per model object and cached).

    in_service_mask: None (all in service), a bool sequence in `model.dc_ids` order, or a dict
    {dc_id: bool} (DCs not named are in service).
    """
    if isinstance(model, Coordinator):
        return model.decide(y0, in_service_mask, method)
    hit = _CACHE.get(id(model))
    if hit is None or hit[0] is not model:
        hit = (model, Coordinator(model))
        _CACHE[id(model)] = hit
    return hit[1].decide(y0, in_service_mask, method)
