"""Fixed-step RK4 over the batch, with the switching events on step boundaries.

Why RK4 at ``h = 1/120 s``: the fastest time constants in the cases are 16-20 ms (BusFreq, REECA1
filters, ST2CUT washouts, GENROU T''d0); RK4 is stable for ``h |lambda| < 2.78``, i.e. down to
``T = 6 ms`` at this step, and its phase / damping error on a 1 Hz swing is ~1e-7 per cycle, far
below ANDES's own trapezoidal error at its ``1/30 s`` step. An explicit scheme needs no Jacobian,
so one step costs four right-hand sides, each a handful of ``[B, n]`` tensor ops.
"""

from __future__ import annotations

import warnings

import torch

from tac.grid.batch.model import BatchModel

FAULT_KEYS = ("row", "col_obs", "coef", "col_full")


class Stepper:
    """The integration state of one batch: x (a list of ``[n_dev, B]`` tensors, one per state
    variable), the unwrapped bus angles and the IBR voltage guess."""

    def __init__(self, model: BatchModel, B: int, h: float, traces: dict | None = None):
        self.m = model
        self.h = h
        self.B = B
        self.x = [x0.expand(-1, B).clone() for x0 in model.x0]
        self.a_ref = model.a0_obs[model.bf_pos].expand(-1, B).clone()  # BusFreq bus angles
        self.v_guess = None
        self.t = 0.0
        n_dc = model.pd.dev["IBRDC"].n if "IBRDC" in model.pd.dev else 0
        self.q = torch.zeros(n_dc, B, dtype=model.dtype, device=model.device)
        self.fault = None  # dict(row, col_obs, coef) while a fault is on
        self.bad = torch.zeros(B, dtype=torch.bool, device=model.device)
        self.bad_t = torch.full((B,), float("nan"), dtype=model.dtype, device=model.device)
        self._w = model.pos_of[("GENROU", "omega")]
        # TorchScript traces of the step (see _traced_rk4), shared by the steppers of one model
        # and batch size; None: eager
        self._traces = traces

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
        self.fault = {"row": m.Zk_row_inj[:, k], "col_obs": m.Zk_col_obs[:, k], "coef": coef,
                      "col_full": m.Zk_col_full[:, k]}

    def _rk4(self, x, q, a_ref, v_guess, h, fault):
        """One RK4 step from ``x`` (a pure function of tensors, so that it can be traced):
        the clamped new state, the unwrapped BusFreq angles and the bus voltages."""
        m = self.m
        ref_conj = torch.polar(torch.ones_like(a_ref), -a_ref)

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
        return xn, a_ref + torch.angle(V[m.bf_pos] * ref_conj), V

    def _traced_rk4(self):
        """:meth:`_rk4` as a TorchScript trace for the current (fault on?, first step?) case.

        A batch of one (the plant node's engine) costs ~640 tiny tensor ops per right-hand
        side, and eager dispatch of each dominates; the traced graph runs the same ops, in the
        same order (bit-identical results), at under half the cost. ``torch.compile`` was
        measured too: no faster here (Inductor does not fuse complex ops) and ~1 min to
        compile. Traces are made once per case, ahead of the fault (:meth:`warm_up`)."""
        key = (self.fault is not None, self.v_guess is None)
        fn = self._traces.get(key)
        if fn is None:
            fk = FAULT_KEYS if self.fault is not None else ()
            first = self.v_guess is None

            def flat(x, q, a_ref, h, v_guess, *fault):
                return self._rk4(x, q, a_ref, None if first else v_guess, h,
                                 dict(zip(fk, fault, strict=True)) if fk else None)

            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # deprecation of jit.trace; tracer hints
                fn = torch.jit.trace(flat, self._args(), check_trace=False)
            self._traces[key] = fn
        return fn

    def _args(self):
        h = torch.tensor(self.h, dtype=self.m.dtype, device=self.m.device)
        fault = tuple(self.fault[k] for k in FAULT_KEYS) if self.fault is not None else ()
        vg = self.v_guess if self.v_guess is not None else self.a_ref  # (unused on a first step)
        return (self.x, self.q, self.a_ref, h, vg, *fault)

    def warm_up(self, fault_row: int = 0) -> None:
        """Make the traces (fault off and on) now, not at the fault; the state is unchanged."""
        if self._traces is None:
            return
        saved = (self.fault, self.v_guess)
        self.set_fault(None)
        self._traced_rk4()
        if self.v_guess is None and "REGCA1" in self.m.p:  # then every later step
            self.v_guess = self.m.V0_obs[self.m.i_pos].expand(-1, self.B).clone()
            self._traced_rk4()
        if self.m.fault_buses:
            self.set_fault(torch.tensor([fault_row] * self.B, device=self.m.device))
            self._traced_rk4()
        self.fault, self.v_guess = saved

    def step(self):
        """One RK4 step; returns the bus voltages of the last stage."""
        h, x = self.h, self.x
        if self._traces is not None:
            xn, a_new, V = self._traced_rk4()(*self._args())
            xn = list(xn)
        else:
            xn, a_new, V = self._rk4(x, self.q, self.a_ref, self.v_guess, h, self.fault)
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
