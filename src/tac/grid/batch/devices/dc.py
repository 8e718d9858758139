"""IBRDC (tac.grid.andes_dc): the switchable damping controller of an IBR, a washout and two
lead-lags on a (local or remote-difference) frequency, times its on/off ``q``, added to its
REECA1's power reference (``c.dc_dp``)."""

from __future__ import annotations

import numpy as np

from tac.grid.batch.blocks import LeadLag, clip
from tac.grid.batch.devices.base import Family


class IBRDC(Family):
    model = "IBRDC"
    states = ("WO_x", "LL1_x", "LL2_x")

    def __init__(self, m) -> None:
        super().__init__(m)
        v = m.pd.dev[self.model].v
        self.ll1, self.ll2 = LeadLag(v["T1"], v["T2"], m.t), LeadLag(v["T3"], v["T4"], m.t)
        if np.any(v["Tw"] <= 0):
            raise ValueError("IBRDC: washout Tw must be > 0")

    def equations(self, c) -> None:
        dc, S = self.p, lambda s: self.s(c, s)
        sig = c.f_bf[self.idx["busf1"]] - dc.kr * c.f_bf[self.idx["busf2"]]
        WOx = S("WO_x")
        y1, d1 = self.ll1(S("LL1_x"), -dc.K * (sig - WOx))
        y2, d2 = self.ll2(S("LL2_x"), y1)
        self.set(c, WO_x=(sig - WOx) / dc.Tw, LL1_x=d1, LL2_x=d2)
        c.dc_dp = (self.idx["ree"], dc.u * c.q * clip(y2, dc.Vmin, dc.Vmax))
