"""Closed-loop check of a DC design: the plant's modes with a set of DCs on (ANDES EIG), each
open-loop mode followed to the closed-loop eigenvalue with the most similar speed mode shape (MAC)
nearby in the complex plane (a shape alone confuses a mode with the well-damped DC / converter
modes it hybridises with, a distance alone confuses close modes)."""

from __future__ import annotations

import warnings

import numpy as np
from scipy.optimize import linear_sum_assignment

from tac.design.openloop import Mode
from tac.grid.case import Case
from tac.grid.oc import OperatingCondition

UNSTABLE = 1e-3  # 1/s: an eigenvalue right of this counts as unstable


def mac(a: dict, b: dict) -> float:
    """Modal assurance criterion of two mode vectors keyed alike (1: the same shape)."""
    keys = [k for k in a if k in b]
    x = np.array([a[k] for k in keys])
    y = np.array([b.get(k, 0j) for k in keys])
    den = float(np.vdot(x, x).real * np.vdot(y, y).real) or 1.0
    return float(abs(np.vdot(x, y)) ** 2 / den)


class ClosedLoop:
    """Modes of a case (as tuned) at one OC with any set of its DCs switched on."""

    def __init__(self, case: Case, oc: OperatingCondition) -> None:
        from tac.grid.andes_engine import AndesEngine

        self.case = case
        self.engine = AndesEngine(case, oc)
        self.n_eig = 0
        self.last_unstable = 0  # eigenvalues right of UNSTABLE at the last eig()

    def eig(self, on: list[str]) -> tuple[np.ndarray, list[dict[int, complex]]]:
        """Eigenvalues in 0.05-2.5 Hz (Im > 0) and their speed shapes (generator bus ->
        component), ``on`` DCs at q = 1."""
        eng = self.engine
        eng.reset()
        for d in self.case.dc_ids:
            eng.set_q(d, 1.0 if d in on else 0.0)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            eng.eigen()
        A = np.array(eng.ss.EIG.As, float)
        names = [str(s) for s in eng.ss.EIG.x_name]
        eng.reset()
        self.n_eig += 1
        mu, V = np.linalg.eig(A)
        self.last_unstable = int(np.sum(mu.real > UNSTABLE))
        rows = {int(b): names.index(str(eng.ss.dae.x_name[a]))
                for a, b in zip(eng.omega_addr, eng.machine_buses, strict=True)}
        f = np.abs(mu.imag) / (2 * np.pi)
        keep = np.where((f > 0.05) & (f < 2.5) & (mu.imag > 0))[0]
        shapes = [{b: complex(V[r, i]) for b, r in rows.items()} for i in keep]
        return mu[keep], shapes

    def track(self, modes: list[Mode], on: list[str]) -> list[complex]:
        """The closed-loop eigenvalue of each open-loop mode (assignment on MAC and distance)."""
        mu, shapes = self.eig(on)
        cost = np.zeros((len(modes), len(mu)))
        for i, m in enumerate(modes):
            for j, (lam, sh) in enumerate(zip(mu, shapes, strict=True)):
                cost[i, j] = (1.0 - mac(m.shape, sh)) + abs(lam - m.mu) / abs(m.mu)
        r, c = linear_sum_assignment(cost)
        out = [0j] * len(modes)
        for i, j in zip(r, c, strict=True):
            out[i] = complex(mu[j])
        return out
