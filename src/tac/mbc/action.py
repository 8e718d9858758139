"""Total Action from eigenvalues and eigenvectors (paper eq. 3).

The oscillation energy of :mod:`tac.energy` is a quadratic form of the state deviation:
``E = sum_j H_j w_s (dw_j - dw_COI)^2 = |C x|^2`` with ``C = diag(sqrt(H w_s)) (I - 1 H^T / sum H)``
on the machine speeds. With ``x = M z``, ``z(t) = exp(Lambda t) z0`` and ``z0 = M^-1 x0``::

    S_inf = -1/2 sum_ij z0i z0j g_ij / (lambda_i + lambda_j),   g = 2 M^T C^T C M

(``g`` the transformed inertia matrix: ``E = 1/2 x^T (2 C^T C) x``). Over a finite horizon tau
(the simulated S is taken to t_end) each term becomes ``z0i z0j g_ij / 2 * (e^{(li+lj) tau} - 1) /
(li + lj)``, which also holds for slightly unstable or zero modes. Computed via the modal output
vectors ``c_i = C m_i z0i`` (``c_i . c_j = z0i z0j g_ij / 2``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tac.energy import W_S_60HZ
from tac.mbc.linear import LinearModel


@dataclass(frozen=True)
class ModalAction:
    S: float
    horizon: float | None  # None: S_inf
    n_dropped: int  # non-decaying modes left out of S_inf (horizon None only)
    dropped_weight: float  # their share of sum_i |c_i| (0..1)


def energy_output(model: LinearModel, H: np.ndarray, w_s: float = W_S_60HZ) -> np.ndarray:
    """C [p, n] with E = |C x|^2 (COI-relative speeds weighted by sqrt(H w_s))."""
    H = np.asarray(H, float)
    p = H.size
    P = np.eye(p) - np.outer(np.ones(p), H) / H.sum()
    C = np.zeros((p, model.n))
    C[:, model.omega_idx] = np.sqrt(H * w_s)[:, None] * P
    return C


def modal_outputs(model: LinearModel, x0: np.ndarray, H, w_s: float = W_S_60HZ) -> np.ndarray:
    """c [p, n] complex: column i = C m_i z0i, with z0 = M^-1 x0 (x0 in the model's states)."""
    z0 = np.linalg.solve(model.N, np.asarray(x0, float))
    return (energy_output(model, H, w_s) @ model.N) * z0[None, :]


def inertia_matrix(model: LinearModel, H, w_s: float = W_S_60HZ) -> np.ndarray:
    """The transformed inertia matrix g = 2 M^T C^T C M [n, n] of eq. 3."""
    CM = energy_output(model, H, w_s) @ model.N
    return 2.0 * CM.T @ CM


def _pair_integral(L: np.ndarray, tau: float | None) -> np.ndarray:
    """int_0^tau exp(L t) dt elementwise (tau None: -1/L, L with negative real part)."""
    if tau is None:
        return -1.0 / L
    small = np.abs(L * tau) < 1e-6
    Ls = np.where(small, 1.0, L)
    return np.where(small, tau * (1 + L * tau / 2), np.expm1(L * tau) / Ls)


def total_action_eig(
    model: LinearModel,
    x0: np.ndarray,
    H,
    w_s: float = W_S_60HZ,
    horizon: float | None = None,
    stab_tol: float = 1e-6,
) -> ModalAction:
    """Eq. 3: S from the initial deviation ``x0`` (model states), over ``horizon`` s or to infinity.

    For S_inf, modes with Re(lambda) > -stab_tol are left out (reported in the result): the sum
    diverges for them (zero modes such as the angle reference carry no COI-relative speed).
    """
    c = modal_outputs(model, x0, H, w_s)
    mu = model.mu
    n_drop, share = 0, 0.0
    if horizon is None:
        keep = mu.real < -stab_tol
        w = np.linalg.norm(c, axis=0)
        n_drop = int(np.sum(~keep & (w > 1e-12 * max(w.max(), 1e-300))))
        share = float(w[~keep].sum() / w.sum()) if w.sum() > 0 else 0.0
        c, mu = c[:, keep], mu[keep]
    G = c.T @ c  # c_i . c_j (no conjugate: x is real)
    S = np.sum(G * _pair_integral(mu[:, None] + mu[None, :], horizon))
    return ModalAction(float(S.real), horizon, n_drop, share)


def energy_trace(model: LinearModel, x0: np.ndarray, H, t: np.ndarray,
                 w_s: float = W_S_60HZ) -> np.ndarray:
    """Linear E(t) [T] from the modes (t measured from the initial instant)."""
    c = modal_outputs(model, x0, H, w_s)
    y = (c[None, :, :] * np.exp(np.outer(t, model.mu))[:, None, :]).sum(axis=-1).real
    return (y**2).sum(axis=-1)


def total_action_vanloan(model: LinearModel, x0: np.ndarray, H, horizon: float,
                         w_s: float = W_S_60HZ) -> float:
    """Cross-check of eq. 3 without eigenvectors: x0^T (int_0^tau e^{A^T t} C^T C e^{A t} dt) x0,
    Van Loan's block exponential on a short step, then doubling W(2t) = W + Phi^T W Phi."""
    from scipy.linalg import expm

    A = model.A
    n = A.shape[0]
    C = energy_output(model, H, w_s)
    rate = max(float(np.max(np.abs(model.mu))), 1e-9)
    k = max(0, int(np.ceil(np.log2(horizon * rate / 2.0))))
    dt = horizon / 2**k
    blk = np.zeros((2 * n, 2 * n))
    blk[:n, :n] = -A.T
    blk[:n, n:] = C.T @ C
    blk[n:, n:] = A
    F = expm(blk * dt)
    Phi = F[n:, n:]
    W = Phi.T @ F[:n, n:]
    for _ in range(k):
        W = W + Phi.T @ W @ Phi
        Phi = Phi @ Phi
    x0 = np.asarray(x0, float)
    return float(x0 @ W @ x0)
