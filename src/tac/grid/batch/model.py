"""The plant's DAE in torch, vectorised over a batch axis (samples = combinations x faults).

Same device equations as ANDES 2.0.0, one module per device family
(:mod:`tac.grid.batch.devices`, each citing the ANDES model it mirrors), with the algebraic
variables eliminated in signal-flow order so that only the network needs a solve:

* every GENROU is a sub-transient EMF behind ``ra + j x''`` (ANDES requires ``x''d = x''q``), i.e.
  a Norton source; constant-impedance loads, shunts and lines are linear, so the network is one
  pre-inverted admittance matrix ``Z = (Y + Y_gen)^-1`` per OC (Kron-reduced to the buses that
  matter) and a fault is a rank-1 (Sherman-Morrison) update of it, per sample;
* the converter (REGCA1) injects a current whose magnitude depends on ``|V|`` (LVG, HVG) and whose
  angle follows ``V``: a short fixed-point iteration on the injection buses;
* everything else is explicit: exciters, governors, PSS, the frequency measurement (BusFreq), the
  converter controls (REECA1) and the damping controller (IBRDC).

All of it is real arithmetic (phasors as (re, im) pairs, :class:`tac.grid.batch.blocks.Cx`), so
that one right-hand side is one graph ``torch.compile`` can fuse. Zero time constants turn a lag
/ lead-lag into its static gain, as in ANDES; anti-windup limits stop the derivative at the
limit and clamp the state after each step.
"""

from __future__ import annotations

import numpy as np
import torch

from tac.grid.batch.blocks import Cx, Params, clip, cmatmul, stacked
from tac.grid.batch.devices import ORDER
from tac.grid.batch.devices.base import Ctx
from tac.grid.batch.plantdata import PlantData


class BatchModel:
    """The batched right-hand side ``dx/dt = f(x, q, fault)`` of one (case, OC)."""

    def __init__(self, pd: PlantData, device: str = "cpu", dtype=torch.float64):
        self.pd = pd
        self.device = torch.device(device)
        self.dtype = dtype
        self.cdtype = torch.complex128 if dtype == torch.float64 else torch.complex64
        t = self.t
        self.p = {m: Params(d.v, t) for m, d in pd.dev.items()}
        self.link = {m: d.link for m, d in pd.dev.items()}
        self.idx = {m: {k: self.ti(a) for k, a in lk.items() if k not in ("_idx", "_on")
                        and not k.endswith("_model")} for m, lk in self.link.items()}
        present = [F for F in ORDER if F.model in pd.dev]
        # --- state: one contiguous [n_dev, B] tensor per (model, state variable) ---
        self.keys = [(F.model, s) for F in present for s in F.states]
        self.pos_of = {k: i for i, k in enumerate(self.keys)}
        self.x0 = [t(pd.dev[m].v[s][:, None]) for m, s in self.keys]
        self.n_state = sum(pd.dev[m].n for m, _ in self.keys)
        self.ibr_iters = 2  # fixed-point passes for the converter currents (see network)
        self._network()  # before the families: they look up their buses in it
        self.families = [F(self) for F in present]
        self.fam = {f.model: f for f in self.families}
        self.gen = self.fam["GENROU"]
        self.ibr = self.fam.get("REGCA1")
        self.H = self.gen.H
        self.ng = self.gen.n
        self.clamps = [(self.pos_of[(f.model, s)], f.p.__dict__[lo], f.p.__dict__[hi])
                       for f in self.families for s, (lo, hi) in f.limits.items()]

    # -- helpers --------------------------------------------------------------------------------
    def t(self, a) -> torch.Tensor:
        return torch.as_tensor(np.asarray(a, float), dtype=self.dtype, device=self.device)

    def ti(self, a) -> torch.Tensor:
        return torch.as_tensor(np.asarray(a, int), dtype=torch.long, device=self.device)

    def tc(self, a) -> torch.Tensor:
        return torch.as_tensor(np.asarray(a, complex), dtype=self.cdtype, device=self.device)

    def get(self, x, m, s):
        return x[self.pos_of[(m, s)]]

    def _network(self) -> None:
        pd = self.pd
        g = pd.dev["GENROU"].v
        gb = self.link["GENROU"]["bus"]
        ib = self.link["REGCA1"]["bus"] if "REGCA1" in pd.dev else np.zeros(0, int)
        inj = list(dict.fromkeys(gb.tolist() + ib.tolist()))
        bfb = self.link["BusFreq"]["bus"]
        extra = self.link["ST2CUT"]["buss"].tolist() if "ST2CUT" in pd.dev else []
        obs = list(dict.fromkeys(inj + bfb.tolist() + extra))
        self.inj_bus, self.obs_bus = inj, obs
        pos_i = {b: k for k, b in enumerate(inj)}
        pos_o = {b: k for k, b in enumerate(obs)}
        self.g_pos = self.ti([pos_i[b] for b in gb])  # gen -> injection slot (= obs slot)
        self.i_pos = self.ti([pos_i[b] for b in ib])
        self.bf_pos = self.ti([pos_o[b] for b in bfb])
        Yb = pd.Y.copy()
        np.add.at(Yb, (gb, gb), 1.0 / (g["ra"] + 1j * g["xd2"]))
        Z = np.linalg.inv(Yb)
        self.Z = Z
        self.Zoi = self.t(stacked(Z[np.ix_(obs, inj)]))  # V_obs = Zoi @ I_inj
        self.Zii = self.t(stacked(Z[np.ix_(inj, inj)]))
        self.Zfi = self.t(stacked(Z[:, inj]))  # all buses (measurements of the plant engine)
        # fault table: the columns / rows of Z at each fault bus (complex: per-fault setup only)
        fb = sorted(pd.fault_y)
        self.fault_buses = fb
        ku = [pd.bus_uid(b) for b in fb]
        self.Zk_row_inj = self.tc(Z[np.ix_(ku, inj)].T) if fb else None  # [ni, nf]
        self.Zk_col_obs = self.tc(Z[np.ix_(obs, ku)]) if fb else None  # [no, nf]
        self.Zkk = self.tc(Z[ku, ku]) if fb else None
        self.fault_yk = self.tc([pd.fault_y[b] for b in fb]) if fb else None
        self.Zk_col_full = self.tc(Z[:, ku]) if fb else None  # [nb, nf]
        V0 = pd.V0[obs][:, None]
        self.V0_obs = Cx(self.t(V0.real), self.t(V0.imag))
        self.a0_obs = self.t(np.angle(pd.V0[obs])[:, None])

    def clamp(self, x: list) -> None:
        for i, lo, hi in self.clamps:
            x[i] = clip(x[i], lo, hi)

    # -- the right-hand side ----------------------------------------------------------------------
    def network(self, c: Ctx, iters: int | None = None, full: bool = False):
        """Bus voltages at the observed buses (``c.V``, [n_obs, B] pairs); with ``full``, at
        every bus (returned, for measurements)."""
        fault, B = c.fault, c.B
        ni = len(self.inj_bus)
        Ig = self.gen.source(c)
        zeros = torch.zeros(ni, B, dtype=self.dtype, device=self.device)
        I_inj = Cx(zeros.index_add(0, self.g_pos, Ig.re), zeros.index_add(0, self.g_pos, Ig.im))

        def minus_fault(V, cur, col):  # Sherman-Morrison: V - coef (row . cur) col
            s = fault["row"] * cur
            u = fault["coef"] * Cx(s.re.sum(0), s.im.sum(0))
            return V - col * u

        def plus_ibr(cur, Vi):
            Ii = self.ibr.current(c, Vi)
            return Cx(cur.re.index_add(0, self.i_pos, Ii.re), cur.im.index_add(0, self.i_pos, Ii.im))

        if self.ibr is not None:
            Vi = c.v_guess if c.v_guess is not None else self.V0_obs[self.i_pos]
            Vi = Cx(Vi.re.expand(-1, B), Vi.im.expand(-1, B))
            for _ in range(self.ibr_iters if iters is None else iters):
                It = plus_ibr(I_inj, Vi)
                Vinj = cmatmul(self.Zii, It)
                if fault is not None:
                    Vinj = minus_fault(Vinj, It, fault["col_obs"][:ni])
                Vi = Vinj[self.i_pos]
            I_inj = plus_ibr(I_inj, Vi)
        if full:
            V = cmatmul(self.Zfi, I_inj)
            return minus_fault(V, I_inj, fault["col_full"]) if fault is not None else V
        V = cmatmul(self.Zoi, I_inj)
        c.V = minus_fault(V, I_inj, fault["col_obs"]) if fault is not None else V
        return c.V

    def rhs(self, x, q, fault, a_ref, ref_conj, v_guess=None):
        """dx/dt (a list like ``x``) and the observed bus voltages. ``q`` ``[n_dc, B]``;
        ``fault``: ``{row, col_obs, coef, col_full}`` as :class:`Cx` or None; ``a_ref``
        ``[n_bf, B]``: unwrapped angles of the BusFreq buses at the start of the step and
        ``ref_conj = exp(-j a_ref)`` (BusFreq differentiates the angle); ``v_guess``: the
        converter buses' voltages of the previous step (:class:`Cx`) or None."""
        c = Ctx(x, q, fault, a_ref, ref_conj, v_guess)
        self.network(c)
        self.gen.stator(c)
        for f in self.families:
            f.equations(c)
        return c.dx, c.V
