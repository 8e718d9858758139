"""Fixed-step RK4 over the batch, with the switching events on step boundaries.

Why RK4 at ``h = 1/120 s``: the fastest time constants in the cases are 16-20 ms (BusFreq, REECA1
filters, ST2CUT washouts, GENROU T''d0); RK4 is stable for ``h |lambda| < 2.78``, i.e. down to
``T = 6 ms`` at this step, and its phase / damping error on a 1 Hz swing is ~1e-7 per cycle, far
below ANDES's own trapezoidal error at its ``1/30 s`` step. An explicit scheme needs no Jacobian,
so one step costs four right-hand sides, each a handful of ``[B, n]`` tensor ops.
"""

from __future__ import annotations

import torch

from tac.grid.batch.model import BatchModel


class Stepper:
    """The integration state of one batch: x (a list of ``[n_dev, B]`` tensors, one per state
    variable), the unwrapped bus angles and the IBR voltage guess."""

    def __init__(self, model: BatchModel, B: int, h: float):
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

    def _f(self, x):
        return self.m.rhs(x, self.q, self.fault, self.a_ref, self._ref_conj, self.v_guess)

    def step(self):
        """One RK4 step; returns the bus voltages of the last stage."""
        h, x = self.h, self.x
        self._ref_conj = torch.polar(torch.ones_like(self.a_ref), -self.a_ref)
        k1, _ = self._f(x)
        k2, _ = self._f(torch._foreach_add(x, k1, alpha=0.5 * h))
        k3, _ = self._f(torch._foreach_add(x, k2, alpha=0.5 * h))
        k4, V = self._f(torch._foreach_add(x, k3, alpha=h))
        acc = torch._foreach_add(k1, k4)
        torch._foreach_add_(acc, torch._foreach_add(k2, k3), alpha=2.0)
        xn = list(torch._foreach_add(x, acc, alpha=h / 6.0))
        self.m.clamp(xn)
        # unwrap the bus angles against the previous step's, keep the IBR voltages as next guess
        self.a_ref = self.a_ref + torch.angle(V[self.m.bf_pos] * self._ref_conj)
        self.v_guess = V[self.m.i_pos] if "REGCA1" in self.m.p else None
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
