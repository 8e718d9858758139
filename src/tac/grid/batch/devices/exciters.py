"""Exciters -> field voltage ``c.vf`` of their machines: EXDC2, ESDC2A, EXST1, ESST3A (ANDES);
each adds its PSS's output (``c.vs_in``) to its voltage error."""

from __future__ import annotations

import math

import torch

from tac.grid.batch.blocks import Cx, Lag, LeadLag, anti_windup, clip
from tac.grid.batch.devices.base import Family


class _Exciter(Family):
    lags: tuple[str, ...] = ()

    def __init__(self, m) -> None:
        super().__init__(m)
        v = m.pd.dev[self.model].v
        self.lag = {k: Lag(v[k], m.t) for k in self.lags}
        self.ll = LeadLag(v["TC"], v["TB"], m.t)

    def equations(self, c) -> None:
        syn = self.idx["syn"]
        c.vf[syn] = self.vout(c, c.vgen[syn], c.vs_in.get(self.model, 0.0))

    def vout(self, c, v, vsout):  # pragma: no cover - interface
        raise NotImplementedError


class EXDC2(_Exciter):
    model = "EXDC2"
    states = ("vp", "LS_y", "LL_x", "LA_y", "W_x")
    limits = {"LA_y": ("VRMIN", "VRMAX")}
    lags = ("TR", "TA")

    def vout(self, c, v, vsout):
        e, S = self.p, lambda s: self.s(c, s)
        LS, dLS = self.lag["TR"](S("LS_y"), v)
        vp, Wx = S("vp"), S("W_x")
        Wy = e.KF1 * (vp - Wx) / e.TF1
        vi = e.vref - LS - Wy + vsout
        lly, dll = self.ll(S("LL_x"), vi)
        LA = S("LA_y")
        _, dla = self.lag["TA"](LA, e.KA * lly)
        vout = c.omega[self.idx["syn"]] * vp
        sevp = torch.where(vout >= e.SAT_A, (vp - e.SAT_A) ** 2 * e.SAT_B, torch.zeros_like(vp))
        dvp = (LA - e.KE * vp - sevp) / e.TE
        self.set(c, vp=dvp, LS_y=dLS, LL_x=dll, LA_y=anti_windup(dla, LA, e.VRMIN, e.VRMAX),
                 W_x=(vp - Wx) / e.TF1)
        return vout


class ESDC2A(_Exciter):
    model = "ESDC2A"
    states = ("LG_y", "LL_x", "LA_y", "INT_y", "WF_x")
    lags = ("TR", "TA")

    def vout(self, c, v, vsout):
        e, S = self.p, lambda s: self.s(c, s)
        _, dLG = self.lag["TR"](S("LG_y"), v)
        INT, WFx = S("INT_y"), S("WF_x")
        WFy = e.KF * (INT - WFx) / e.TF1
        vi = e.vref - v - WFy + vsout
        lly, dll = self.ll(S("LL_x"), vi)
        LA = S("LA_y")
        _, dla = self.lag["TA"](LA, e.KA * lly)
        se = torch.where(INT >= e.SAT_A, (INT - e.SAT_A) ** 2 * e.SAT_B, torch.zeros_like(INT))
        vfe = INT * e.KE + se
        self.set(c, LG_y=dLG, LL_x=dll, LA_y=anti_windup(dla, LA, e.VRMIN * v, e.VRMAXc * v),
                 INT_y=(LA - vfe) / e.TE, WF_x=(INT - WFx) / e.TF1)
        return INT


class EXST1(_Exciter):
    model = "EXST1"
    states = ("LG_y", "LL_x", "LR_y", "WF_x")
    lags = ("TR", "TA")

    def vout(self, c, v, vsout):
        e, S = self.p, lambda s: self.s(c, s)
        LG, dLG = self.lag["TR"](S("LG_y"), v)
        LR, WFx = S("LR_y"), S("WF_x")
        WFy = e.KF * (LR - WFx) / e.TF
        vi = e.vref - LG - WFy + vsout
        vl = clip(vi, e.VIMIN, e.VIMAX)
        lly, dll = self.ll(S("LL_x"), vl)
        LRy, dlr = self.lag["TA"](LR, e.KA * lly)
        xad = c.XadIfd[self.idx["syn"]]
        vfmax, vfmin = e.VRMAX - e.KC * xad, e.VRMIN - e.KC * xad
        self.set(c, LG_y=dLG, LL_x=dll, LR_y=dlr, WF_x=(LR - WFx) / e.TF)
        return torch.where(WFy > vfmax, vfmax, torch.where(WFy < vfmin, vfmin, LRy))


class ESST3A(_Exciter):
    model = "ESST3A"
    states = ("LG_y", "LL_x", "LAW1_y", "LAW2_y")
    limits = {"LAW1_y": ("VRMIN", "VRMAX"), "LAW2_y": ("VMMIN", "VMMAX")}
    lags = ("TR", "TA", "TM")

    def __init__(self, m) -> None:
        super().__init__(m)
        e = self.p
        th = e.THETAP * math.pi / 180
        self.kpc = Cx(e.KP * torch.cos(th), e.KP * torch.sin(th))
        # j (KI + kpc XL)
        self.jw = Cx(-self.kpc.im * e.XL, e.KI + self.kpc.re * e.XL)

    def vout(self, c, v, vsout):
        e, S, syn = self.p, lambda s: self.s(c, s), self.idx["syn"]
        LG, dLG = self.lag["TR"](S("LG_y"), v)
        vi = e.vref - LG + vsout
        vil = clip(vi, e.VIMIN, e.VIMAX)
        hg = torch.maximum(vil, e.UEL)
        lly, dll = self.ll(S("LL_x"), hg)
        L1 = S("LAW1_y")
        L1y, dl1 = self.lag["TA"](L1, e.KA * lly)
        L1y = clip(L1y, e.VRMIN, e.VRMAX)
        vdq = Cx(c.vd[syn], c.vq[syn])
        idq = Cx(c.Id[syn], c.Iq[syn])
        VE = (vdq * self.kpc + idq * self.jw).abs()
        IN = e.KC * c.XadIfd[syn] / VE
        fex = torch.where(
            IN <= 0, torch.ones_like(IN),
            torch.where(IN <= 0.433, 1 - 0.577 * IN,
                        torch.where(IN <= 0.75, torch.sqrt(torch.clamp(0.75 - IN**2, min=0)),
                                    torch.where(IN <= 1, 1.732 * (1 - IN), torch.zeros_like(IN)))))
        vb = torch.minimum(VE * fex, e.VBMAX)
        L2 = S("LAW2_y")
        vout = vb * L2
        vg = torch.minimum(e.KG * vout, e.VGMAX)
        _, dl2 = self.lag["TM"](L2, e.KM * (L1y - vg))
        self.set(c, LG_y=dLG, LL_x=dll, LAW1_y=anti_windup(dl1, L1, e.VRMIN, e.VRMAX),
                 LAW2_y=anti_windup(dl2, L2, e.VMMIN, e.VMMAX))
        return vout
