"""The coordinator's decision: y0 -> the combination of DCs with the lowest estimated Total Action.

    from tac.learn import load_model
    from tac.coordinate import Coordinator, decide
    model = load_model("models/kundur/structured", case_hash=..., dc_ids=..., n_features=...)
    coord = Coordinator(model)                 # pre-builds all 2^n_c combinations and their embeddings
    d = coord.decide(y0, in_service=[True, False, True, True])
    d.q                                        # [n_c] uint8; out-of-service DCs are 0
    decide(model, y0, in_service)              # same, with a Coordinator cached per model

`y0` is the raw (unscaled) feature vector in `model.y0_names` order: the pre-fault tie-line
flows then the generator-bus frequency deviations at clearing. Out-of-service DCs are forced off
and left out of the search (the combinations where they are on are never candidates). A
delay-aware model (`model.delay_aware`) is also given the expected switching delay
``delay`` = t_switch - t_clear (s; default: the middle of its training delays), clipped to the
delays it was trained on; a delay-blind model ignores it (its pick is the same at every delay).

Methods: ``exhaustive`` (one batched evaluation of the pre-computed combinations, argmin),
``sequential`` (the paper's per-DC sequence), ``local`` (greedy best-improvement 1-/2-flip local
search with restarts, for large n_c), ``auto`` (exhaustive up to `max_exhaustive` DCs, else local).

On a CPU model the decision runs on a numpy twin of the net (`fast.FastNet`: members stacked, the
combination embeddings tabulated, the headless structured score one matvec), ~10x faster than
the torch ops. Its values equal the torch net's within float32 rounding; for up to
`EXACT_COMBOS` combinations an argmin whose runner-up is within `TIE_TOL` of it (where rounding
could swap them) is re-decided on the torch path, so the decisions are the torch path's exactly
(beyond, and in the searches, the argmin of the numpy values: they differ only where two
combinations are within float32 rounding). Beyond `max_exhaustive` DCs there is no table: the
searches run the combination towers in numpy on their batches, each combination once per
decision (n_c = 20: ~2500 distinct of ~9000 evaluations, p50 ~6-13 ms on one shared core).
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass, field

import numpy as np
import torch

from tac.combos import all_combos
from tac.errors import ConfigError
from tac.learn.artifact import TAModel

from .fast import FastNet, Unsupported
from .search import exhaustive, local_search, sequential

METHODS = ("auto", "exhaustive", "sequential", "local")
MEMO_MAX_NC = 22  #: a search keeps its values by code (2^n_c x 8 bytes) up to this many DCs
EXACT_COMBOS = 1 << 12  #: up to this many combinations a near-tie is re-decided on the torch path
TIE_TOL = 1e-5  #: near-tie: runner-up - best <= tol * (1 + |best|) (standardised log TA), tol =
# max(TIE_TOL, 8 x the relative numpy-torch difference measured at start); wecc179/default: the
# values differ by <= 1.5e-6 (~3 float32 ulp, 5000 random y0), ~0.2 % of y0 are near-ties


@dataclass
class Decision:
    q: np.ndarray  # [n_c] uint8, in dc_ids order
    dc_ids: list[str]
    S_hat_chosen: float
    S_hat_all_off: float
    S_hat_all: np.ndarray | None  # [2^n_c] estimate per combination (code k: bit l = DC l); NaN =
    # excluded (an out-of-service DC on); None when the method did not evaluate all of them
    excluded: list[str]  # out-of-service DC ids
    inference_ms: float  # wall time of the decision
    method: str
    evaluations: int
    model_id: str = ""
    extra: dict = field(default_factory=dict)
    cpu_ms: float = float("nan")  # the deciding thread's CPU time (wall - cpu: preempted)

    @property
    def code(self) -> int:
        """Index of the chosen combination in `S_hat_all` / `all_combos(n_c)`."""
        return int(sum(int(v) << i for i, v in enumerate(self.q)))


class Coordinator:
    """A model prepared for repeated decisions (tensors pre-built, inference mode, CPU friendly).

    fast: decide on the numpy twin of the net where it has one (CPU models; see the module doc);
    False keeps every decision on the torch path. Not for concurrent use from several threads
    without need: the numpy path works in buffers of the coordinator (a lock serialises it).
    """

    def __init__(
        self,
        model: TAModel,
        method: str = "auto",
        max_exhaustive: int = 16,
        threads: int | None = None,
        local_restarts: int = 8,
        fast: bool = True,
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
        self.fast: FastNet | None = None
        if fast and dev.type == "cpu":
            try:
                self.fast = FastNet(self.net, self.n_c)
            except Unsupported:
                self.fast = None
        self._np_mean = np.asarray(model.scaler.mean, np.float32)
        self._np_inv_std = np.asarray(1.0 / model.scaler.std, np.float32)
        self._F = int(self._np_mean.shape[0])
        self._E = None  # [2^n_c, D] float32: the numpy path's pre-computed combinations
        self._masks: dict[bytes, tuple] = {}
        self._all_in = np.ones(self.n_c, bool)
        self._all_in.flags.writeable = False
        self._pow2 = np.int64(1) << np.arange(self.n_c, dtype=np.int64)
        K = 2**self.n_c
        if self.n_c <= max_exhaustive:
            if self.fast is not None:
                self._E = self.fast.table(np.arange(K))
                self._tbuf = np.empty(K, np.float32)
            if self.fast is None or K <= EXACT_COMBOS:  # the torch path's (near-tie re-decision)
                with torch.inference_mode():
                    c = torch.as_tensor(all_combos(self.n_c), dtype=torch.float32, device=dev)
                    self._e_all = self.net.combo(c)
            self._codes = torch.arange(K, device=dev)
        self._guard = K <= EXACT_COMBOS
        self.near_ties = 0  #: decisions the numpy path handed to the torch path
        self._lock = threading.Lock()
        self._memo: tuple[np.ndarray, np.ndarray] | None = None
        self._gen = 0
        self.tie_tol = TIE_TOL
        if self._guard and self._E is not None and self._e_all is not None:
            self.tie_tol = max(TIE_TOL, 8 * self._rounding())
        tg = model.target
        self._lo, self._hi = getattr(tg, "lo", -np.inf), getattr(tg, "hi", np.inf)
        self._S_ok = True
        probe = np.array([-1e30, -50.0, -3.3, -0.1, 0.0, 0.7, 2.5, 50.0, 1e30, np.inf, -np.inf])
        with np.errstate(all="ignore"):
            self._S_ok = np.array_equal(self._S_of(probe.copy()), self.to_S(probe))
        self._combos = all_combos(self.n_c) if self._E is not None and K <= 1 << 16 else None
        self._y0_mean = np.asarray(model.scaler.mean[: len(model.y0_names)], float)
        taus = model.switch_delays if model.delay_aware else []
        self.delay_range = (min(taus), max(taus)) if taus else None
        self.default_delay = float(np.median(taus)) if taus else None

    def _with_delay(self, y0, delay: float | None):
        """y0 as the net takes it: a delay-aware model's inputs end with the (clipped) delay."""
        if self.delay_range is None:
            return y0
        tau = self.default_delay if delay is None else float(delay)
        if not math.isfinite(tau):
            raise ConfigError(f"switching delay {delay!r}: not a finite number of seconds")
        tau = min(max(tau, self.delay_range[0]), self.delay_range[1])
        return np.append(np.asarray(y0, float).reshape(-1), tau)

    def warm_up(self, repeats: int = 20) -> float:
        """Decide on the scaler's mean y0 (and every single-DC outage) `repeats` times, so that
        the first live decision finds allocations, kernels and caches ready; the last ms."""
        y0 = self._y0_mean
        d = None
        for i in range(repeats):
            mask = np.ones(self.n_c, bool)
            if i % 2:
                mask[(i // 2) % self.n_c] = False
            d = self.decide(y0, mask)
            if self.fast is not None and self._guard and i < 4:  # the near-tie path too
                self._decide_torch(self._with_delay(y0, None), mask, self._auto(self.method),
                                   time.perf_counter())
        self.decide(y0)
        return d.inference_ms if d is not None else 0.0

    def keep_warm(self) -> float:
        """One decision on the scaler's mean y0, between events: an idle process's caches go
        cold (the plant and the DDS threads run meanwhile), and the first live decision then
        took several times the bench's p99; the ms."""
        return self.decide(self._y0_mean).inference_ms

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

    def _mask_info(self, mask: np.ndarray) -> tuple:
        """(excluded ids, penalty [K] float32: +inf where an out-of-service DC is on, that
        [K] bool, the number of the others) for this mask (penalty, bool None: all in service)."""
        key = mask.tobytes()
        info = self._masks.get(key)
        if info is None:
            oos = int(self._pow2[~mask].sum())
            excluded = [d for d, m in zip(self.model.dc_ids, mask, strict=True) if not m]
            pen = invalid = None
            n_valid = 2 ** int(mask.sum())
            if oos and self._E is not None:
                invalid = (np.arange(2**self.n_c, dtype=np.int64) & oos) != 0
                pen = np.where(invalid, np.float32(np.inf), np.float32(0)).astype(np.float32)
            info = (excluded, pen, invalid, n_valid)
            if len(self._masks) < 4096:
                self._masks[key] = info
        return info

    def _valid_mask(self, oos_bits: int) -> torch.Tensor:
        v = self._valid.get(oos_bits)
        if v is None:
            v = (self._codes & oos_bits) == 0
            self._valid[oos_bits] = v
        return v

    def _search(self, fn, method: str, free: np.ndarray):
        """The non-tabulated methods on a batch scorer ``fn``."""
        if method == "exhaustive":
            return exhaustive(fn, self.n_c, free)
        if method == "sequential":
            return sequential(fn, self.n_c, free)
        return local_search(fn, self.n_c, free, restarts=self.local_restarts)

    def score_fn(self, s: torch.Tensor):
        """Batch scorer on standardised log TA for a fixed state (used by the searches)."""

        def f(c: np.ndarray) -> np.ndarray:
            ct = torch.as_tensor(c, dtype=torch.float32, device=self._dev)
            return self.net.score(s, self.net.combo(ct))[0].cpu().numpy()

        return f

    def np_score_fn(self, xa: np.ndarray):
        """`score_fn` on the numpy path, for [x, 1] (x standardised, float32 [F+1])."""
        fast, E, pow2 = self.fast, self._E, self._pow2
        st = fast.copy_state(fast.state(xa))
        bits = np.arange(self.n_c, dtype=np.int64)

        def score(codes: np.ndarray) -> np.ndarray:
            if E is not None:
                return fast.score(st, E[codes])
            return fast.score_combos(st, (codes[:, None] >> bits) & 1)

        if self.n_c > MEMO_MAX_NC:
            return lambda c: score(np.asarray(c).astype(np.int64) @ pow2)
        # each combination once per decision (a local search meets most of them several
        # times, ~4x on n_c = 20): values by code, valid where stamp == this decision's number
        if self._memo is None:
            self._memo = (np.zeros(2**self.n_c, np.int32), np.zeros(2**self.n_c, np.float32))
        stamp, vals = self._memo
        self._gen = self._gen + 1 if self._gen < 2**31 - 1 else 1
        if self._gen == 1:
            stamp[:] = 0
        gen = self._gen

        def f(c: np.ndarray) -> np.ndarray:
            codes = np.asarray(c).astype(np.int64) @ pow2
            need = stamp[codes] != gen
            if need.any():
                new = np.unique(codes[need])
                vals[new] = score(new)
                stamp[new] = gen
            return vals[codes]

        return f

    def to_S(self, t):
        return self.model.target.to_S(t)

    def _rounding(self, n: int = 16) -> float:
        """max |t_numpy - t_torch| / (1 + |t_torch|) over all combinations of n random x."""
        x = np.random.default_rng(0).standard_normal((n, self._F)).astype(np.float32)
        with torch.inference_mode():
            tt = self.net.score(self.net.state(torch.as_tensor(x)), self._e_all).numpy()
        err = 0.0
        for i in range(n):
            t = self.fast.score(self.fast.state_of(x[i]), self._E)
            err = max(err, float(np.max(np.abs(t - tt[i]) / (1 + np.abs(tt[i])))))
        return err

    def _S_of(self, tv: np.ndarray) -> np.ndarray:
        """`to_S` of a float64 array, in place (the same float ops as TargetScaler.to_S:
        clip, * sigma, + mu, exp; np.clip costs more than the rest together); checked against
        it once (self._S_ok), else to_S."""
        if not self._S_ok:
            return self.to_S(tv)
        np.maximum(tv, self._lo, out=tv)
        np.minimum(tv, self._hi, out=tv)
        tv *= self._sigma
        tv += self._mu
        return np.exp(tv, out=tv)

    def _bits_of(self, k: int) -> np.ndarray:
        return ((k >> np.arange(self.n_c)) & 1).astype(np.uint8)

    def _auto(self, method: str) -> str:
        if method == "auto":
            return "exhaustive" if self.n_c <= self.max_exhaustive else "local"
        return method

    def _x(self, y0) -> np.ndarray:
        """[x, 1]: y0 standardised in float32 as the torch path does (a buffer of self.fast)."""
        y = y0 if isinstance(y0, np.ndarray) else np.asarray(y0)
        if y.size != self._F:
            raise ConfigError(
                f"y0 has {y.size} features, model {self.model.model_id!r} "
                f"expects {self._F} ({self.model.feature_names[:3]}...)"
            )
        xa = self.fast._xa
        x = xa[:-1]
        np.copyto(x, y.reshape(-1), casting="unsafe")  # float32(y0), then in float32:
        x -= self._np_mean
        x *= self._np_inv_std
        return xa

    # -- the decision ------------------------------------------------------------------------
    def decide(self, y0, in_service=None, method: str | None = None,
               delay: float | None = None) -> Decision:
        c0 = time.thread_time()
        t0 = time.perf_counter()
        y0 = self._with_delay(y0, delay)  # as it is for a delay-blind model
        method = method or self.method
        if method not in METHODS:
            raise ConfigError(f"coordinator method {method!r}: use one of {METHODS}")
        mask = self._all_in if in_service is None else self._mask(in_service)
        method = self._auto(method)
        d = None
        if self.fast is not None:
            with self._lock:  # the numpy path works in buffers of this coordinator
                d = self._decide_fast(y0, mask, method, t0)
            if d is None:
                self.near_ties += 1
        if d is None:
            d = self._decide_torch(y0, mask, method, t0)
        d.cpu_ms = (time.thread_time() - c0) * 1e3
        if self.delay_range is not None:
            d.extra["delay_s"] = float(y0[-1])
        return d

    def _decide_fast(self, y0, mask: np.ndarray, method: str, t0: float) -> Decision | None:
        """The numpy path; None where the torch path must decide (a near-tie, non-finite)."""
        x = self._x(y0)
        excluded, pen, invalid, n_valid = self._mask_info(mask)
        S_all = None
        if method == "exhaustive" and self._E is not None:
            t = self.fast.score(self.fast.state(x), self._E, out=self._tbuf)
            v_max = t[int(t.argmax())]  # NaN or +inf anywhere -> here (before the mask's +inf)
            if pen is not None:
                t += pen
            k = int(t.argmin())
            v1 = t[k]
            if self._guard:
                t[k] = np.inf
                v2 = t[int(t.argmin())]
                t[k] = v1
                if not v2 - v1 > self.tie_tol * (1.0 + abs(v1)):  # near-tie or NaN: torch decides
                    return None
            if not (math.isfinite(v1) and math.isfinite(v_max)):  # torch counts, marks them
                return None
            tv = t.astype(float)
            S_all = self._S_of(tv)
            if invalid is not None:
                S_all[invalid] = np.nan
            n_eval = n_valid
            q = self._combos[k].copy() if self._combos is not None else self._bits_of(k)
            S_chosen = float(S_all[k])
            S_off = float(S_all[0])
        else:
            fn = self.np_score_fn(x)
            r = self._search(fn, method, np.nonzero(mask)[0])
            q, n_eval = r.q, r.evaluations
            S_chosen = float(self.to_S(r.value))
            S_off = float(self.to_S(float(fn(np.zeros((1, self.n_c), np.uint8))[0])))
        ms = (time.perf_counter() - t0) * 1e3
        return Decision(
            q=q,
            dc_ids=list(self.model.dc_ids),
            S_hat_chosen=S_chosen,
            S_hat_all_off=S_off,
            S_hat_all=S_all,
            excluded=list(excluded),
            inference_ms=ms,
            method=method,
            evaluations=n_eval,
            model_id=self.model.model_id,
        )

    def _decide_torch(self, y0, mask: np.ndarray, method: str, t0: float) -> Decision:
        """The torch path (the reference: GPU models, nets without a numpy twin, near-ties)."""
        free = np.nonzero(mask)[0]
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
                r = self._search(fn, method, free)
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
    model: TAModel | Coordinator, y0, in_service_mask=None, method: str = "auto",
    delay: float | None = None,
) -> Decision:
    """Decide with `model` (a Coordinator is built once per model object and cached).

    in_service_mask: None (all in service), a bool sequence in `model.dc_ids` order, or a dict
    {dc_id: bool} (DCs not named are in service). delay: see the module doc.
    """
    if isinstance(model, Coordinator):
        return model.decide(y0, in_service_mask, method, delay)
    hit = _CACHE.get(id(model))
    if hit is None or hit[0] is not model:
        hit = (model, Coordinator(model))
        _CACHE[id(model)] = hit
    return hit[1].decide(y0, in_service_mask, method, delay)
