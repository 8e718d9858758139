"""The converter: REECA1 electrical control (ANDES REECA1) -> REGCA1 generator/converter
(ANDES REGCA1), whose current injection enters the network solve (:meth:`REGCA1.current`)."""

from __future__ import annotations

import torch

from tac.grid.batch.blocks import Cx, anti_windup, clip
from tac.grid.batch.devices.base import Family


class REGCA1(Family):
    model = "REGCA1"
    states = ("S0_y", "S1_y")

    def current(self, c, Vi: Cx) -> Cx:
        """I = (Ip - j Iq) V/|V| with the low-voltage Ip gain and the high-voltage Iq gain."""
        r = self.p
        S0, S1 = self.s(c, "S0_y"), self.s(c, "S1_y")
        v = Vi.abs().clamp_min(1e-6)
        lvg = torch.clamp((v - r.Lvpnt0) * r.kLVG, 0.0, 1.0)
        hvg = torch.clamp(r.Khv * (v - r.Volim), 0.0, 999.0)
        iq = torch.maximum(S1 - hvg, r.Iolim)
        u = Cx(Vi.re / v, Vi.im / v)
        return Cx(S0 * lvg, -iq) * u

    def equations(self, c) -> None:
        g, reg = self.p, c.reg  # REECA1 k drives REGCA1 reg[k]
        S0, S1 = self.s(c, "S0_y")[reg], self.s(c, "S1_y")[reg]
        d0 = torch.minimum(c.iphl - S0, g.Rrpwr[reg]) / g.Tg[reg]
        e1 = c.iqhl - S1
        e1 = torch.where(g.q0[reg] > 0, torch.minimum(e1, g.Iqrmax[reg]), e1)
        e1 = torch.where(g.q0[reg] < 0, torch.maximum(e1, g.Iqrmin[reg]), e1)
        d1 = e1 / g.Tg[reg]
        dS0, dS1 = torch.zeros_like(d0), torch.zeros_like(d1)
        dS0[reg], dS1[reg] = d0, d1
        self.set(c, S0_y=dS0, S1_y=dS1)


class REECA1(Family):
    model = "REECA1"
    states = ("s0_y", "s4_y", "pfilt_y", "s5_y")
    limits = {"s5_y": ("PMIN", "PMAX")}

    def equations(self, c) -> None:
        r, S, B = self.p, lambda s: self.s(c, s), c.B
        reg = self.idx["reg"]
        v = c.V[self.m.i_pos].abs()[reg]
        Pref = r.Pref0.expand(-1, B)
        if c.dc_dp is not None:  # the damping controllers' modulation (IBRDC)
            Pref = Pref.index_add(0, *c.dc_dp)
        vp = torch.clamp(v, min=0.01)
        dip = ((v < r.Vdip) | (v > r.Vup)).to(v.dtype)
        s0, s4, pf, s5 = S("s0_y"), S("s4_y"), S("pfilt_y"), S("s5_y")
        verr = r.Vref0r - s0
        db = torch.where(verr > r.dbd2, verr - r.dbd2,
                         torch.where(verr < r.dbd1, verr - r.dbd1, torch.zeros_like(verr)))
        iqinj = dip * db * r.Kqv
        vdl1 = torch.where(
            s0 <= r.Vq1, r.Iq1.expand_as(s0),
            torch.where(s0 <= r.Vq2, (s0 - r.Vq1) * r.kVq12 + r.Iq1,
                        torch.where(s0 <= r.Vq3, (s0 - r.Vq2) * r.kVq23 + r.Iq2,
                                    torch.where(s0 <= r.Vq4, (s0 - r.Vq3) * r.kVq34 + r.Iq3,
                                                r.Iq4.expand_as(s0)))))
        vdl1c = (vdl1 < r.Imaxr).to(v.dtype)
        iqmax = r.zVDL1 * (vdl1c * vdl1 + (1 - vdl1c) * r.Imaxr) + 1e8 * (1 - r.zVDL1)
        c.iqhl = clip(s4 + iqinj, -iqmax, iqmax)
        ipmax = torch.sqrt(torch.clamp(r.Imax**2 - c.iqhl**2, min=0.0))
        c.iphl = torch.minimum(torch.clamp(s5 / vp, min=0.0), ipmax)
        c.reg = reg
        # ANDES rate limiters bound the equation value T*dy/dt, not dy/dt
        self.set(c, s0_y=(v - s0) / r.Trv, s4_y=(1 - dip) * (-r.qref0 / vp - s4) / r.Tiq,
                 pfilt_y=torch.clamp(Pref - pf, r.dPmin, r.dPmax) / r.tpfilt,
                 s5_y=anti_windup((1 - dip) * (pf - s5) / r.Tpord, s5, r.PMIN, r.PMAX))
