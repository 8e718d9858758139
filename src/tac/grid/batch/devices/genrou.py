"""GENROU (ANDES GENROU): round-rotor machine, sub-transient EMF behind ``ra + j x''``.

Three parts, in the order the right-hand side needs them: :meth:`source` (the Norton current
the network sees), :meth:`stator` (currents, torque and the flux signals, once the bus
voltages are known) and :meth:`equations` (the rotor dynamics, once the governors and exciters
have set ``tm`` and ``vf``)."""

from __future__ import annotations

import math

import numpy as np
import torch

from tac.grid.batch.blocks import Cx
from tac.grid.batch.devices.base import Family


class Genrou(Family):
    model = "GENROU"
    states = ("delta", "omega", "e1q", "e1d", "e2d", "e2q")

    def __init__(self, m) -> None:
        super().__init__(m)
        g = m.pd.dev["GENROU"].v
        if np.any(np.abs(g["xd2"] - g["xq2"]) > 1e-9):
            raise ValueError("GENROU: x''d != x''q (ANDES requires them equal)")
        self.Zs = g["ra"] + 1j * g["xd2"]
        y = 1.0 / self.Zs
        self.yg = Cx(m.t(y.real[:, None]), m.t(y.imag[:, None]))
        self.vf0 = m.t(g["vf0"][:, None])
        self.tm0 = m.t(g["tm0"][:, None])
        self.H = g["M"] / 2.0

    def source(self, c) -> Cx:
        """E'' e^{j delta} times the source admittance; sets ``c.E``, ``c.psi2d``, ``c.psi2q``
        and ``c.rot`` (j e^{-j delta}, the network-to-dq rotation)."""
        p = self.p
        delta, e1q, e1d = self.s(c, "delta"), self.s(c, "e1q"), self.s(c, "e1d")
        e2d, e2q = self.s(c, "e2d"), self.s(c, "e2q")
        c.psi2q = p.gq1 * e1d + (1 - p.gq1) * e2q
        c.psi2d = p.gd1 * e1q + p.gd2 * (p.xd1 - p.xl) * e2d
        cd, sd = torch.cos(delta), torch.sin(delta)
        c.E = Cx(c.psi2d * cd + c.psi2q * sd, c.psi2d * sd - c.psi2q * cd)
        c.rot = Cx(sd, cd)
        return c.E * self.yg

    def stator(self, c) -> None:
        p = self.p
        Vg = c.V[self.m.g_pos]
        Idq = (c.E - Vg) * self.yg * c.rot
        Vdq = Vg * c.rot
        Id, Iq, vd, vq = Idq.re, Idq.im, Vdq.re, Vdq.im
        e1q, e1d = self.s(c, "e1q"), self.s(c, "e1d")
        e2d, e2q = self.s(c, "e2d"), self.s(c, "e2q")
        psi2d, psi2q = c.psi2d, c.psi2q
        psi2 = torch.sqrt(psi2d**2 + psi2q**2)
        Se = torch.where(psi2 >= p.SAT_A, (psi2 - p.SAT_A) ** 2 * p.SAT_B / psi2,
                         torch.zeros_like(psi2))
        c.XadIfd = e1q + (p.xd - p.xd1) * (p.gd1 * Id - p.gd2 * e2d + p.gd2 * e1q) + Se * psi2d
        c.XaqI1q = (e1d + (p.xq - p.xq1) * (p.gq2 * e1d - p.gq2 * e2q - p.gq1 * Iq)
                    + Se * psi2q * p.gqd)
        c.Id, c.Iq, c.vd, c.vq = Id, Iq, vd, vq
        c.te = vq * Iq + vd * Id
        c.vgen = Vg.abs()
        c.omega = self.s(c, "omega")
        c.tm = self.tm0.expand(-1, c.B).clone()  # governors overwrite their machines' rows
        c.vf = self.vf0.expand(-1, c.B).clone()  # exciters likewise

    def equations(self, c) -> None:
        p, omega, Id, Iq = self.p, c.omega, c.Id, c.Iq
        e1q, e1d = self.s(c, "e1q"), self.s(c, "e1d")
        e2d, e2q = self.s(c, "e2d"), self.s(c, "e2q")
        self.set(
            c,
            delta=2 * math.pi * p.fn * (omega - 1),
            omega=(c.tm - c.te - p.D * (omega - 1)) / p.M,
            e1q=(c.vf - c.XadIfd) / p.Td10,
            e1d=-c.XaqI1q / p.Tq10,
            e2d=(-e2d + e1q - (p.xd1 - p.xl) * Id) / p.Td20,
            e2q=(-e2q + e1d + (p.xq1 - p.xl) * Iq) / p.Tq20,
        )
