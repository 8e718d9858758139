"""Turbine governors -> mechanical torque ``c.tm`` of their machines: TGOV1, IEEEG1 (ANDES)."""

from __future__ import annotations

from tac.grid.batch.blocks import Lag, LeadLag, anti_windup, clip
from tac.grid.batch.devices.base import Family


class TGOV1(Family):
    model = "TGOV1"
    states = ("LAG_y", "LL_x")
    limits = {"LAG_y": ("VMIN", "VMAX")}

    def __init__(self, m) -> None:
        super().__init__(m)
        v = m.pd.dev[self.model].v
        self.lag, self.ll = Lag(v["T1"], m.t), LeadLag(v["T2"], v["T3"], m.t)

    def equations(self, c) -> None:
        g, syn = self.p, self.idx["syn"]
        wd = c.omega[syn] - g.wref
        pd_ = (g.pref + g.paux - wd) * g.gain
        LAG, LLx = self.s(c, "LAG_y"), self.s(c, "LL_x")
        _, d1 = self.lag(LAG, pd_)
        y, d2 = self.ll(LLx, LAG)
        self.set(c, LAG_y=anti_windup(d1, LAG, g.VMIN, g.VMAX), LL_x=d2)
        c.tm[syn] = y - g.Dt * wd


class IEEEG1(Family):
    model = "IEEEG1"
    states = ("LL_x", "IAW_y", "L4_y", "L5_y", "L6_y", "L7_y")
    limits = {"IAW_y": ("PMIN", "PMAX")}

    def __init__(self, m) -> None:
        super().__init__(m)
        v = m.pd.dev[self.model].v
        self.ll = LeadLag(v["T2"], v["T1"], m.t)
        self.l4, self.l5, self.l6, self.l7 = (Lag(v[k], m.t) for k in ("T4", "T5", "T6", "T7"))

    def equations(self, c) -> None:
        g, syn, S = self.p, self.idx["syn"], lambda s: self.s(c, s)
        wd = g.wref - c.omega[syn]
        lly, dll = self.ll(S("LL_x"), wd, g.K)
        vs = (lly + g.tm012 + g.paux - S("IAW_y")) / g.T3
        vsl = clip(vs, g.UC, g.UO)
        IAW = S("IAW_y")
        y4, d4 = self.l4(S("L4_y"), IAW)
        y5, d5 = self.l5(S("L5_y"), y4)
        y6, d6 = self.l6(S("L6_y"), y5)
        y7, d7 = self.l7(S("L7_y"), y6)
        self.set(c, LL_x=dll, IAW_y=anti_windup(vsl, IAW, g.PMIN, g.PMAX), L4_y=d4, L5_y=d5,
                 L6_y=d6, L7_y=d7)
        c.tm[syn] = g.K1n * y4 + g.K3n * y5 + g.K5n * y6 + g.K7n * y7
