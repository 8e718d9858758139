"""The batch model linearised: ``A = df/dx`` of its right-hand side, by torch autograd.

The batch model already eliminates the algebraic variables (network solve, converter currents,
signal-flow order: :mod:`tac.grid.batch.model`), so its right-hand side ``f(x, q)`` is the reduced
system ANDES EIG forms as ``fx - fy gy^-1 gx``; its Jacobian in ``x`` is the state matrix. It is
taken with the fault off (the post-clearing network, which is the pre-fault one: a bus fault is
cleared without tripping) at the equilibrium the model starts from, with the converter currents'
fixed point iterated to convergence (``ibr_iters``), not the integrator's two warm-started passes.

One reverse pass gives the whole matrix: the model is batched over independent samples, so with
sample ``j`` at ``x_eq`` and the loss ``sum_j f_j(x^(j))`` (row ``j`` of sample ``j``), the gradient
in sample ``j``'s state is row ``j`` of ``A``. Chunks of ``chunk`` rows bound the memory.

The damping controllers enter as ``u q clip(y2)`` on their converter's ``Pref`` with ``y2 = 0`` at
the equilibrium, so ``A(q) = A(0) + sum_k q_k (A(e_k) - A(0))``: each DC's loop term is the outer
product of its input column (the converter rows it drives) and its output row (the lead-lag
states it reads), exactly. :class:`DcLoops` holds the terms, ``1 + n_dc`` Jacobians per OC.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from tac.grid.batch.blocks import Cx
from tac.grid.batch.model import BatchModel

IBR_ITERS = 40  # converter-current fixed-point passes at the operating point (converged)


def state_names(m: BatchModel) -> list[str]:
    """``"<state> <model> <1-based device position>"`` per flat state, as ANDES EIG names them."""
    return [f"{s} {mod} {k + 1}" for mod, s in m.keys for k in range(m.pd.dev[mod].n)]


def flat(m: BatchModel, x: list) -> np.ndarray:
    """A state list (``[n_dev, 1]`` tensors, one sample) as one vector ``[n_state]``."""
    return torch.cat([xi[:, 0] for xi in x]).detach().cpu().numpy().astype(float)


def _sizes(m: BatchModel) -> list[int]:
    return [m.pd.dev[mod].n for mod, _ in m.keys]


def at_limit_rows(m: BatchModel, x=None) -> np.ndarray:
    """Flat rows of the anti-windup states sitting on a limit at ``x`` (default the equilibrium):
    ANDES EIG freezes them (their row of A is zero); autograd differentiates from inside."""
    x = flat(m, m.x0) if x is None else np.asarray(x, float)
    start = np.cumsum([0] + _sizes(m))
    rows = []
    for i, lo, hi in m.clamps:
        xi = x[start[i]:start[i + 1]]
        lo = np.broadcast_to(lo.detach().cpu().numpy()[:, 0], xi.shape)
        hi = np.broadcast_to(hi.detach().cpu().numpy()[:, 0], xi.shape)
        rows += (start[i] + np.flatnonzero((xi <= lo) | (xi >= hi))).tolist()
    return np.array(sorted(rows), int)


def jacobian(m: BatchModel, q=None, x=None, chunk: int = 256,
             ibr_iters: int = IBR_ITERS, frozen: bool = False) -> np.ndarray:
    """``df/dx`` ``[n_state, n_state]`` at state ``x`` (flat; default the equilibrium) and DC
    status ``q`` (``[n_dc]`` in the model's IBRDC order; default all off), fault off. ``frozen``:
    the rows of the states on an anti-windup limit zeroed, as ANDES EIG has them."""
    n = m.n_state
    x_eq = torch.as_tensor(flat(m, m.x0) if x is None else np.asarray(x, float), dtype=m.dtype,
                           device=m.device)
    n_dc = m.pd.dev["IBRDC"].n if "IBRDC" in m.pd.dev else 0
    qv = torch.zeros(n_dc, dtype=m.dtype, device=m.device) if q is None else m.t(q)
    a0 = m.a0_obs[m.bf_pos]
    v0 = m.V0_obs[m.i_pos] if m.ibr is not None else None
    sizes = _sizes(m)
    A = np.zeros((n, n))
    saved = m.ibr_iters
    m.ibr_iters = ibr_iters
    try:
        for r0 in range(0, n, chunk):
            rows = torch.arange(r0, min(n, r0 + chunk), device=m.device)
            B = len(rows)
            X = x_eq[:, None].expand(n, B).clone().requires_grad_(True)
            xs = list(torch.split(X, sizes, 0))
            a_ref = a0.expand(-1, B)
            ref_conj = Cx(torch.cos(a_ref), -torch.sin(a_ref))
            vg = None if v0 is None else Cx(v0.re.expand(-1, B), v0.im.expand(-1, B))
            dx, _ = m.rhs(xs, qv[:, None].expand(-1, B), None, a_ref, ref_conj, vg)
            F = torch.cat([d.expand(-1, B) for d in dx], 0)  # [n, B]
            (G,) = torch.autograd.grad(F[rows, torch.arange(B)].sum(), X)
            A[r0:r0 + B] = G.T.cpu().numpy()
    finally:
        m.ibr_iters = saved
    if frozen:
        A[at_limit_rows(m, None if x is None else x)] = 0.0
    return A


@dataclass(frozen=True)
class DcLoops:
    """``A(q) = A0 + sum_k q_k dA_k`` of one (case, OC) on the batch model; ``dA_k`` kept as its
    nonzero block (rows: the DC's input into the plant; columns: the states its output reads)."""

    A0: np.ndarray  # [n, n] every DC open
    rows: tuple[np.ndarray, ...]  # per DC (model IBRDC order)
    cols: tuple[np.ndarray, ...]
    blocks: tuple[np.ndarray, ...]  # [len(rows_k), len(cols_k)]
    names: tuple[str, ...]  # the flat states

    def A(self, q) -> np.ndarray:
        A = self.A0.copy()
        for qk, r, c, blk in zip(np.asarray(q, float), self.rows, self.cols, self.blocks,
                                 strict=True):
            if qk:
                A[np.ix_(r, c)] += qk * blk
        return A


def dc_loops(m: BatchModel, chunk: int = 256, frozen: bool = False) -> DcLoops:
    """The open-loop Jacobian and each DC's loop term (``1 + n_dc`` Jacobians)."""
    A0 = jacobian(m, chunk=chunk, frozen=frozen)
    n_dc = m.pd.dev["IBRDC"].n if "IBRDC" in m.pd.dev else 0
    rows, cols, blocks = [], [], []
    for k in range(n_dc):
        e = np.zeros(n_dc)
        e[k] = 1.0
        dA = jacobian(m, q=e, chunk=chunk, frozen=frozen) - A0
        nz = np.abs(dA) > 0
        r, c = np.flatnonzero(nz.any(axis=1)), np.flatnonzero(nz.any(axis=0))
        rows.append(r)
        cols.append(c)
        blocks.append(dA[np.ix_(r, c)])
    return DcLoops(A0, tuple(rows), tuple(cols), tuple(blocks), tuple(state_names(m)))
