"""BusFreq (ANDES BusFreq): bus frequency from the lagged, washed-out bus angle,
``f = 1 + iwn d/dt(lagged angle)``."""

from __future__ import annotations

from tac.grid.batch.devices.base import Family


class BusFreq(Family):
    model = "BusFreq"
    states = ("L_y", "WO_x")

    def equations(self, c) -> None:
        b = self.p
        Ly, Wx = self.s(c, "L_y"), self.s(c, "WO_x")
        abf = c.a_ref + (c.V[self.m.bf_pos] * c.ref_conj).angle()  # unwrapped bus angles
        self.set(c, L_y=((abf - b.a0) - Ly) / b.Tf, WO_x=(Ly - Wx) / b.Tw)
        c.f_bf = 1 + b.iwn * (Ly - Wx) / b.Tw
