"""ST2CUT (ANDES ST2CUT) power system stabiliser -> the input of its exciter (``c.vs_in``)."""

from __future__ import annotations

import numpy as np
import torch

from tac.grid.batch.blocks import Lag, LeadLag, clip
from tac.grid.batch.devices.base import Family
from tac.grid.batch.plantdata import EXCITERS


class ST2CUT(Family):
    model = "ST2CUT"
    states = ("L1_y", "L2_y", "WO_x", "LL1_x", "LL2_x", "LL3_x")

    def __init__(self, m) -> None:
        super().__init__(m)
        v, t = m.pd.dev[self.model].v, m.t
        mode = v["MODE"].astype(int)
        self.mode = [t((mode == k).astype(float)[:, None]) for k in range(6)]
        self.l1, self.l2 = Lag(v["T1"], t), Lag(v["T2"], t)
        self.ll1, self.ll2 = LeadLag(v["T5"], v["T6"], t), LeadLag(v["T7"], v["T8"], t)
        self.ll3 = LeadLag(v["T9"], v["T10"], t)
        if np.any(v["T4"] <= 0):
            raise ValueError("ST2CUT: washout T4 must be > 0")
        lk = m.link[self.model]
        self.to = {}  # exciter model -> (PSS rows, exciter rows)
        for ex in EXCITERS:
            sel = np.flatnonzero(lk["avr_model"] == ex)
            if len(sel):
                self.to[ex] = (m.ti(sel), m.ti(lk["avr"][sel]))
        self.vpos = m.ti([m.obs_bus.index(b) for b in lk["buss"].tolist()])

    def equations(self, c) -> None:
        s_, syn, md, S = self.p, self.idx["syn"], self.mode, lambda s: self.s(c, s)
        f_pss = c.f_bf[self.idx["busfreq"]]
        v_pss = c.V[self.vpos].abs()
        sig = (md[1] * (c.omega[syn] - 1) + md[2] * (f_pss - 1) + md[3] * c.te[syn] / s_.SnSb
               + md[4] * (c.tm[syn] - s_.tm0) + md[5] * v_pss)
        y1, d1 = self.l1(S("L1_y"), s_.K1 * sig)
        y2, d2 = self.l2(S("L2_y"), torch.zeros_like(sig))
        IN = y1 + y2
        WOx = S("WO_x")
        wo = s_.T3 * (IN - WOx) / s_.T4
        y_1, dl1 = self.ll1(S("LL1_x"), wo)
        y_2, dl2 = self.ll2(S("LL2_x"), y_1)
        y_3, dl3 = self.ll3(S("LL3_x"), y_2)
        vss = clip(y_3, s_.LSMIN, s_.LSMAX)
        vsout = torch.where((v_pss >= s_.VOL) & (v_pss <= s_.VOU), vss, torch.zeros_like(vss))
        self.set(c, L1_y=d1, L2_y=d2, WO_x=(IN - WOx) / s_.T4, LL1_x=dl1, LL2_x=dl2, LL3_x=dl3)
        for ex, (src, dst) in self.to.items():
            acc = torch.zeros(self.m.pd.dev[ex].n, c.B, dtype=self.m.dtype, device=self.m.device)
            c.vs_in[ex] = acc.index_add(0, dst, vsout[src])
