"""Fixed-step RK4 over the batch, with the switching events on step boundaries.

Why RK4 at ``h = 1/120 s``: the fastest time constants in the cases are 16-20 ms (BusFreq, REECA1
filters, ST2CUT washouts, GENROU T''d0); RK4 is stable for ``h |lambda| < 2.78``, i.e. down to
``T = 6 ms`` at this step, and its phase / damping error on a 1 Hz swing is ~1e-7 per cycle, far
below ANDES's own trapezoidal error at its ``1/30 s`` step. An explicit scheme needs no Jacobian,
so one step costs four right-hand sides, each a handful of ``[B, n]`` tensor ops.
"""

from __future__ import annotations

import logging
import warnings

import torch

from tac.grid.batch.blocks import Cx
from tac.grid.batch.model import BatchModel

FAULT_KEYS = ("row", "col_obs", "coef", "col_full")
JIT_KINDS = ("eager", "trace", "compile")


class Stepper:
    """The integration state of one batch: x (a list of ``[n_dev, B]`` tensors, one per state
    variable), the unwrapped bus angles and the IBR voltage guess.

    ``jit``: how a step runs — ``"eager"`` (op by op), ``"trace"`` (a TorchScript trace: the
    plant node's batch of one, where dispatch dominates) or ``"compile"`` (``torch.compile``:
    the device equations fused into a few loops, for large batches); ``cache``: the traced /
    compiled steps, shared by the steppers of one model (see :meth:`_jitted`)."""

    def __init__(self, model: BatchModel, B: int, h: float, cache: dict | None = None,
                 jit: str = "eager"):
        if jit not in JIT_KINDS:
            raise ValueError(f"Stepper: jit {jit!r} (use one of {JIT_KINDS})")
        self.m = model
        self.h = h
        self.B = B
        self.x = [x0.expand(-1, B).clone() for x0 in model.x0]
        self.a_ref = model.a0_obs[model.bf_pos].expand(-1, B).clone()  # BusFreq bus angles
        self.v_guess: Cx | None = None
        self.t = 0.0
        n_dc = model.pd.dev["IBRDC"].n if "IBRDC" in model.pd.dev else 0
        self.q = torch.zeros(n_dc, B, dtype=model.dtype, device=model.device)
        self.fault = None  # dict(row, col_obs, coef, col_full) of Cx while a fault is on
        self.bad = torch.zeros(B, dtype=torch.bool, device=model.device)
        self.bad_t = torch.full((B,), float("nan"), dtype=model.dtype, device=model.device)
        self._w = model.pos_of[("GENROU", "omega")]
        self.jit = jit
        self._cache = {} if cache is None and jit != "eager" else cache

    def set_fault(self, k: torch.Tensor | None, on: torch.Tensor | None = None) -> None:
        """Fault on at fault-table rows ``k`` ``[B]`` (``on`` masks samples without a fault)."""
        m = self.m
        if k is None:
            self.fault = None
            return
        y = m.fault_yk[k]
        coef = y / (1 + y * m.Zkk[k])
        if on is not None:
            coef = torch.where(on, coef, torch.zeros_like(coef))
        self.fault = {"row": Cx.of(m.Zk_row_inj[:, k]), "col_obs": Cx.of(m.Zk_col_obs[:, k]),
                      "coef": Cx.of(coef), "col_full": Cx.of(m.Zk_col_full[:, k])}

    def _jitted(self):
        """:func:`rk4` traced or compiled for the current (fault on?, first step?) case.

        Traced (batch of one, the plant node's engine): ~640 tiny tensor ops per right-hand
        side, and eager dispatch of each dominates; the trace runs the same ops in the same
        order (bit-identical results) at under half the cost; it bakes in the model, so it is
        made per model (``cache``), ahead of the fault (:meth:`warm_up`). Compiled (large
        batches): the elementwise device equations, each op a pass over ``[n, B]`` in eager
        mode, fuse into a few loops around the network's matmuls; the model is an argument,
        so one compilation serves every OC of a case (same shapes) in the process."""
        fk = FAULT_KEYS if self.fault is not None else ()
        first = self.v_guess is None
        if self.jit == "compile":
            return _compiled(fk, first)
        key = (fk, first, self.B)
        fn = self._cache.get(key)
        if fn is None:
            m = self.m

            def traced(*args):
                return _flat(fk, first)(m, *args)

            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # deprecation of jit.trace; tracer hints
                fn = torch.jit.trace(traced, self._args(), check_trace=False)
            self._cache[key] = fn
        return fn

    def _jitted_step(self):
        fn, args = self._jitted(), self._args()
        if self.jit == "trace":
            xn, a_new, Vr, Vi = fn(*args)
            return list(xn), a_new, Cx(Vr, Vi)
        try:
            xn, a_new, Vr, Vi = fn(self.m, *args)
        except Exception as exc:  # no C++ compiler, an unsupported platform: eager, said once
            if not _compile_failed(exc):
                raise
            self.jit = "eager"
            return None, None, None
        return list(xn), a_new, Cx(Vr, Vi)

    def _args(self):
        h = torch.tensor(self.h, dtype=self.m.dtype, device=self.m.device)
        fault = ()
        if self.fault is not None:
            fault = tuple(t for k in FAULT_KEYS for t in self.fault[k])
        vg = self.v_guess if self.v_guess is not None else Cx(self.a_ref, self.a_ref)  # unused
        return (self.x, self.q, self.a_ref, h, vg.re, vg.im, *fault)

    @torch.inference_mode()
    def warm_up(self, fault_row: int = 0) -> None:
        """Make the traced / compiled steps (fault off and on, first step) now, not at the
        fault; the state is unchanged."""
        if self.jit == "eager":
            return
        saved = (self.fault, self.v_guess)

        def make():
            fn = self._jitted()
            if self.jit == "compile":
                fn(self.m, *self._args())

        self.set_fault(None)
        make()
        if self.v_guess is None and "REGCA1" in self.m.p:  # then every later step
            v0 = self.m.V0_obs[self.m.i_pos]
            self.v_guess = Cx(v0.re.expand(-1, self.B).clone(), v0.im.expand(-1, self.B).clone())
            make()
        if self.m.fault_buses:
            self.set_fault(torch.tensor([fault_row] * self.B, device=self.m.device))
            make()
        self.fault, self.v_guess = saved

    @torch.inference_mode()
    def bus_angles(self) -> torch.Tensor:
        """The BusFreq buses' angles ``[n_bf, B]`` (rad, unwrapped against the last step's) from
        a network solve at the current state: what a PMU sees now (the feature's input)."""
        ref_conj = Cx(torch.cos(self.a_ref), -torch.sin(self.a_ref))
        _, V = self.m.rhs(self.x, self.q, self.fault, self.a_ref, ref_conj, self.v_guess)
        return self.a_ref + (V[self.m.bf_pos] * ref_conj).angle()

    @torch.inference_mode()
    def step(self):
        """One RK4 step; returns the observed bus voltages of the last stage (:class:`Cx`).

        In inference mode (no autograd bookkeeping per op: at B = 1, where per-op dispatch is
        the cost, ~13 % of a traced step); the state it leaves is made of inference tensors, which
        every later use reads or replaces, never updates in place."""
        h, x = self.h, self.x
        if self.jit != "eager":
            xn, a_new, V = self._jitted_step()
        if self.jit == "eager":
            xn, a_new, V = rk4(self.m, x, self.q, self.a_ref, self.v_guess, h, self.fault)
        self.a_ref = a_new
        self.v_guess = V[self.m.i_pos] if "REGCA1" in self.m.p else None  # next step's guess
        w = xn[self._w]
        bad = ~torch.isfinite(w).all(dim=0) | ((w - 1).abs() > 0.1).any(dim=0)
        for xi in xn[:: max(1, len(xn) // 8)]:  # a sample of the others (NaN spreads within a sample)
            bad |= ~torch.isfinite(xi).all(dim=0)
        new = bad & ~self.bad
        if new.any():
            self.bad_t = torch.where(new, torch.full_like(self.bad_t, self.t + h), self.bad_t)
            self.bad |= new
            xn = [torch.where(self.bad, a, b) for a, b in zip(x, xn, strict=True)]  # freeze them
        self.x = xn
        self.t += h
        return V


def rk4(m: BatchModel, x, q, a_ref, v_guess, h, fault):
    """One RK4 step of ``m`` from ``x`` (a pure function of tensors, so that it can be traced
    and compiled): the clamped new state, the unwrapped BusFreq angles and the bus voltages."""
    ref_conj = Cx(torch.cos(a_ref), -torch.sin(a_ref))

    def f(xx):
        return m.rhs(xx, q, fault, a_ref, ref_conj, v_guess)

    k1, _ = f(x)
    k2, _ = f(torch._foreach_add(x, torch._foreach_mul(k1, 0.5 * h)))
    k3, _ = f(torch._foreach_add(x, torch._foreach_mul(k2, 0.5 * h)))
    k4, V = f(torch._foreach_add(x, torch._foreach_mul(k3, h)))
    acc = torch._foreach_add(k1, k4)
    torch._foreach_add_(acc, torch._foreach_mul(torch._foreach_add(k2, k3), 2.0))
    xn = list(torch._foreach_add(x, torch._foreach_mul(acc, h / 6.0)))
    m.clamp(xn)
    # unwrap the bus angles against the previous step's
    return xn, a_ref + (V[m.bf_pos] * ref_conj).angle(), V


def _flat(fk: tuple, first: bool):
    """:func:`rk4` on flat tensor arguments (the fault's pairs in ``fk`` order)."""

    def flat(m, x, q, a_ref, h, vg_re, vg_im, *fault):
        pairs = [Cx(fault[2 * i], fault[2 * i + 1]) for i in range(len(fk))]
        xn, a_new, V = rk4(m, x, q, a_ref, None if first else Cx(vg_re, vg_im), h,
                           dict(zip(fk, pairs, strict=True)) if fk else None)
        return xn, a_new, V.re, V.im

    return flat


_COMPILED: dict = {}
_log = logging.getLogger(__name__)


def _compile_failed(exc: Exception) -> bool:
    """Whether ``exc`` is torch.compile failing to build the step (then the batch runs eager
    from here on, with one warning), not an error of the simulation itself."""
    from torch._dynamo.exc import BackendCompilerFailed, TorchRuntimeError, Unsupported

    if not isinstance(exc, BackendCompilerFailed | Unsupported | TorchRuntimeError | OSError):
        return False
    _COMPILED["failed"] = True
    _log.warning("batch engine: torch.compile failed (%s: %s); stepping eagerly",
                 type(exc).__name__, str(exc).splitlines()[0] if str(exc) else "")
    return True


def _compiled(fk: tuple, first: bool):
    """The compiled step for (fault on?, first step?), one per process: Dynamo guards on the
    model's structure and its tensors' shapes, so a new OC of the same case reuses it."""
    if _COMPILED.get("failed"):
        raise OSError("torch.compile failed before in this process")
    fn = _COMPILED.get((fk, first))
    if fn is None:
        torch._dynamo.config.cache_size_limit = max(torch._dynamo.config.cache_size_limit, 64)
        fn = torch.compile(_flat(fk, first), dynamic=False, fullgraph=True)
        _COMPILED[(fk, first)] = fn
    return fn
