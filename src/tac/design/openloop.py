"""The open-loop plant a DC designer looks at: modes, mode shapes, and each DC's residues.

ANDES's EIG gives the state matrix ``A`` of the plant with every DC open (``q = 0``). The DCs' input
and output vectors come from the same routine, so every reduction ANDES makes (algebraic
elimination, folded zero-time-constant states) applies to them too:

- output ``c`` (a bus frequency, pu): the row of a DC's washout state, ``Tw x' = sig - x``, is
  ``(dsig/dx) / Tw``; *probe* DCs (open, unit gain, on any IBR) give the frequency of any bus;
- input ``b`` (P modulation, pu system base, added to the IBR's ``Pref``): with ``q = 1`` and no
  lead-lag, ``P_osc = -K (sig - x)``, so the washout state's column of ``A(q=1) - A(q=0)`` is ``K b``.

The residue of mode ``i`` of the transfer function ``sig / P_mod`` is ``R_i = (c v_i)(w_i^H b)`` and a
DC ``P_mod = H(s) sig`` moves the eigenvalue by ``R_i H(lambda_i)`` to first order.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sl

from tac.grid.case import Case, DCSpec
from tac.grid.oc import OperatingCondition

PROBE = "probe"


@dataclass(frozen=True)
class Mode:
    """One electromechanical mode of the open-loop plant."""

    index: int  # column in OpenLoop.V
    mu: complex
    shape: dict[int, complex]  # generator bus -> speed mode shape, largest = 1

    @property
    def freq(self) -> float:
        return abs(self.mu.imag) / (2 * np.pi)

    @property
    def zeta(self) -> float:
        return float(-self.mu.real / abs(self.mu))


def damping(mu: complex) -> float:
    return float(-mu.real / abs(mu))


class OpenLoop:
    """Open-loop modes and residues of a case at one OC (ANDES EIG, two runs)."""

    def __init__(self, case: Case, oc: OperatingCondition, probe_buses: list[int]) -> None:
        from tac.grid.andes_engine import AndesEngine

        sp = case.spec
        host = sp.ibrs[0].id
        self.case, self.oc = case, oc
        self.probe_buses = list(dict.fromkeys(probe_buses))
        # the real DCs at unit gain without lead-lag on their local frequency (b), probes (c)
        dcs = [d.model_copy(update=dict(K=1.0, T1=0.0, T2=0.0, T3=0.0, T4=0.0, input="local",
                                        bus2=None)) for d in sp.dcs]
        dcs += [DCSpec(id=f"{PROBE}{b}", ibr=host, input="local", bus1=b, K=1.0, Tw=5.0,
                       p_max_mw=100.0) for b in self.probe_buses]
        probe_case = Case(sp.model_copy(update=dict(dcs=dcs, dc_design=None)), None,
                          network=case.network)
        self.engine = AndesEngine(probe_case, oc)
        A0, names = self._state_matrix(probe_case, [])
        A1, names1 = self._state_matrix(probe_case, case.dc_ids)
        if names1 != names:
            raise RuntimeError("ANDES EIG reduced different states with the DCs closed")
        wo = {n.split()[-1]: i for i, n in enumerate(names) if n.startswith("WO_x IBRDC ")}
        dc_states = {i for i, n in enumerate(names) if " IBRDC " in n}
        self.plant = np.array([i for i in range(len(names)) if i not in dc_states])
        self.x_names = [names[i] for i in self.plant]
        self.A = A0[np.ix_(self.plant, self.plant)]
        self.b = {d: (A1 - A0)[self.plant, wo[d]] for d in case.dc_ids}
        tw = {d.id: d.Tw for d in dcs}
        self.c_bus: dict[int, np.ndarray] = {}
        for d in dcs:
            bus = d.bus1 if d.bus1 is not None else next(i.bus for i in sp.ibrs if i.id == d.ibr)
            self.c_bus.setdefault(int(bus), tw[d.id] * A0[wo[d.id], self.plant])
        mu, W, V = sl.eig(self.A, left=True, right=True)
        W = W / np.einsum("ij,ij->j", W.conj(), V).conj()  # w_i^H v_i = 1
        self.mu, self.V, self.W = mu, V, W
        eng = self.engine
        speed = {str(eng.ss.dae.x_name[a]): int(b)
                 for a, b in zip(eng.omega_addr, eng.machine_buses, strict=True)}
        self.speed_rows = {b: self.x_names.index(n) for n, b in speed.items()}

    def _state_matrix(self, case: Case, closed: list[str]) -> tuple[np.ndarray, list[str]]:
        eng = self.engine
        eng.reset()
        for d in case.dc_ids:
            eng.set_q(d, 1.0 if d in closed else 0.0)
        with warnings.catch_warnings():  # EIG's left eigenvectors (unused here) are ill-posed
            warnings.simplefilter("ignore")
            eng.eigen()
        A = np.array(eng.ss.EIG.As, float)
        names = [str(s) for s in eng.ss.EIG.x_name]
        eng.reset()
        return A, names

    def modes(self, n: int = 8, fmin: float = 0.1, fmax: float = 2.0) -> list[Mode]:
        """The ``n`` least-damped electromechanical modes (``fmin < f < fmax``, Im > 0)."""
        mu = self.mu
        with np.errstate(divide="ignore", invalid="ignore"):
            z = np.where(np.abs(mu) > 0, -mu.real / np.abs(mu), 1.0)
        f = np.abs(mu.imag) / (2 * np.pi)
        out = []
        for i in np.argsort(z):
            if fmin < f[i] < fmax and mu[i].imag > 0:
                out.append(Mode(int(i), complex(mu[i]), self.shape(int(i))))
                if len(out) == n:
                    break
        return out

    def shape(self, i: int) -> dict[int, complex]:
        """Speed mode shape of mode ``i`` at each generator bus, scaled so the largest is 1."""
        v = {b: complex(self.V[r, i]) for b, r in self.speed_rows.items()}
        big = max(v.values(), key=abs)
        return {b: x / big for b, x in v.items()}

    def c(self, bus1: int, bus2: int | None = None) -> np.ndarray:
        """Output vector of ``f(bus1)`` or ``f(bus1) - f(bus2)`` (pu frequency)."""
        for b in (bus1, bus2):
            if b is not None and b not in self.c_bus:
                raise KeyError(f"bus {b} has no frequency probe (probes: {sorted(self.c_bus)})")
        c = self.c_bus[bus1]
        return c if bus2 is None else c - self.c_bus[bus2]

    def residue(self, dc_id: str, mode: Mode, bus1: int, bus2: int | None = None) -> complex:
        """Residue at ``mode`` of sig/P_mod for DC ``dc_id`` with input f(bus1) [- f(bus2)]."""
        i = mode.index
        return complex((self.c(bus1, bus2) @ self.V[:, i]) * (self.W[:, i].conj() @ self.b[dc_id]))

    def observability(self, mode: Mode, bus1: int, bus2: int | None = None) -> float:
        """|c v_i| of a signal for a mode (its right eigenvector scaled to unit largest speed)."""
        big = max(abs(self.V[r, mode.index]) for r in self.speed_rows.values())
        return float(abs(self.c(bus1, bus2) @ self.V[:, mode.index]) / big)
