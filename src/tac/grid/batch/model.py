"""The plant's DAE in torch, vectorised over a batch axis (samples = combinations x faults).

Same device equations as ANDES 2.0.0 (each block below cites the ANDES model it mirrors), with the
algebraic variables eliminated in signal-flow order so that only the network needs a solve:

* every GENROU is a sub-transient EMF behind ``ra + j x''`` (ANDES requires ``x''d = x''q``), i.e.
  a Norton source; constant-impedance loads, shunts and lines are linear, so the network is one
  pre-inverted admittance matrix ``Z = (Y + Y_gen)^-1`` per OC (Kron-reduced to the buses that
  matter) and a fault is a rank-1 (Sherman-Morrison) update of it, per sample;
* the converter (REGCA1) injects a current whose magnitude depends on ``|V|`` (LVG, HVG) and whose
  angle follows ``V``: a short fixed-point iteration on the injection buses;
* everything else is explicit: exciters, governors, PSS, the frequency measurement (BusFreq), the
  converter controls (REECA1) and the damping controller (IBRDC).

Zero time constants turn a lag / lead-lag into its static gain, as in ANDES; anti-windup limits
stop the derivative at the limit and clamp the state after each step.
"""

from __future__ import annotations

import math

import numpy as np
import torch

from tac.grid.batch.plantdata import EXCITERS, PlantData

# state variables integrated per model (their initial values come from ANDES)
STATES = {
    "GENROU": ("delta", "omega", "e1q", "e1d", "e2d", "e2q"),
    "TGOV1": ("LAG_y", "LL_x"),
    "IEEEG1": ("LL_x", "IAW_y", "L4_y", "L5_y", "L6_y", "L7_y"),
    "EXDC2": ("vp", "LS_y", "LL_x", "LA_y", "W_x"),
    "ESDC2A": ("LG_y", "LL_x", "LA_y", "INT_y", "WF_x"),
    "EXST1": ("LG_y", "LL_x", "LR_y", "WF_x"),
    "ESST3A": ("LG_y", "LL_x", "LAW1_y", "LAW2_y"),
    "ST2CUT": ("L1_y", "L2_y", "WO_x", "LL1_x", "LL2_x", "LL3_x"),
    "BusFreq": ("L_y", "WO_x"),
    "REGCA1": ("S0_y", "S1_y"),
    "REECA1": ("s0_y", "s4_y", "pfilt_y", "s5_y"),
    "IBRDC": ("WO_x", "LL1_x", "LL2_x"),
}


class _P:
    """Attribute access to one model's parameters as column tensors ``[n, 1]``."""

    def __init__(self, vals: dict, t):
        for k, v in vals.items():
            setattr(self, k, t(np.asarray(v, float)[:, None]))


def _clip(x, lo, hi):
    return torch.minimum(torch.maximum(x, lo), hi)


class Lag:
    """``T y' = K u - y``; ``T = 0``: ``y = K u``."""

    def __init__(self, T, t):
        T = np.asarray(T, float)[:, None]
        self.pos = t((T > 0).astype(float))
        self.neg = t((T <= 0).astype(float))
        self.kind = "lag" if np.all(T > 0) else "static" if np.all(T <= 0) else "mixed"
        self.inv = t(np.where(T > 0, 1.0 / np.where(T > 0, T, 1.0), 0.0))

    def __call__(self, x, ku):
        # all-lag / all-static blocks skip the blend (same values, fewer tiny ops at B = 1)
        if self.kind == "lag":
            y = x
        elif self.kind == "static":
            y = ku
        else:
            y = self.pos * x + self.neg * ku
        return y, (ku - x) * self.inv


class LeadLag:
    """``K (1 + s Tn) / (1 + s Td)``; ``Td = 0``: ``y = K u``."""

    def __init__(self, Tn, Td, t):
        Tn, Td = np.asarray(Tn, float)[:, None], np.asarray(Td, float)[:, None]
        pos = Td > 0
        self.pos = t(pos.astype(float))
        self.neg = t((~pos).astype(float))
        self.kind = "lag" if np.all(pos) else "static" if not np.any(pos) else "mixed"
        self.inv = t(np.where(pos, 1.0 / np.where(pos, Td, 1.0), 0.0))
        self.ratio = t(np.where(pos, Tn / np.where(pos, Td, 1.0), 0.0))

    def __call__(self, x, u, K=None):
        d = u - x
        if self.kind == "lag":
            y = x + self.ratio * d
        elif self.kind == "static":
            y = u
        else:
            y = self.pos * (x + self.ratio * d) + self.neg * u
        return (y if K is None else K * y), d * self.inv


def _aw(dx, x, lo, hi):
    """Anti-windup: no derivative pushing a state past its limit."""
    dx = torch.where(x >= hi, dx.clamp(max=0.0), dx)
    return torch.where(x <= lo, dx.clamp(min=0.0), dx)


class BatchModel:
    """The batched right-hand side ``dx/dt = f(x, q, fault)`` of one (case, OC)."""

    def __init__(self, pd: PlantData, device: str = "cpu", dtype=torch.float64):
        self.pd = pd
        self.device = torch.device(device)
        self.dtype = dtype
        self.cdtype = torch.complex128 if dtype == torch.float64 else torch.complex64
        t = self.t
        self.p = {m: _P(d.v, t) for m, d in pd.dev.items()}
        self.link = {m: d.link for m, d in pd.dev.items()}
        self.models = [m for m in STATES if m in pd.dev]
        # --- state: one contiguous [n_dev, B] tensor per (model, state variable) ---
        self.keys = [(m, s) for m in self.models for s in STATES[m]]
        self.pos_of = {k: i for i, k in enumerate(self.keys)}
        self.x0 = [t(pd.dev[m].v[s][:, None]) for m, s in self.keys]
        self.n_state = sum(pd.dev[m].n for m, _ in self.keys)
        self.ibr_iters = 2  # fixed-point passes for the converter currents (see network)
        self._blocks()
        self._network()
        self._limits()

    # -- helpers --------------------------------------------------------------------------------
    def t(self, a) -> torch.Tensor:
        return torch.as_tensor(np.asarray(a, float), dtype=self.dtype, device=self.device)

    def ti(self, a) -> torch.Tensor:
        return torch.as_tensor(np.asarray(a, int), dtype=torch.long, device=self.device)

    def tc(self, a) -> torch.Tensor:
        return torch.as_tensor(np.asarray(a, complex), dtype=self.cdtype, device=self.device)

    def get(self, x, m, s):
        return x[self.pos_of[(m, s)]]

    def _blocks(self) -> None:
        t, p, P = self.t, self.p, self.pd.dev
        self.blk = {}
        g = P["GENROU"].v
        self.ng = P["GENROU"].n
        self.H = g["M"] / 2.0
        if "TGOV1" in p:
            v = P["TGOV1"].v
            self.blk["TGOV1"] = (Lag(v["T1"], t), LeadLag(v["T2"], v["T3"], t))
        if "IEEEG1" in p:
            v = P["IEEEG1"].v
            self.blk["IEEEG1"] = (
                LeadLag(v["T2"], v["T1"], t),
                *(Lag(v[k], t) for k in ("T4", "T5", "T6", "T7")),
            )
        for m in EXCITERS:
            if m in p:
                v = P[m].v
                lags = {k: Lag(v[k], t) for k in ("TR", "TA", "TE", "TM") if k in v}
                self.blk[m] = (lags, LeadLag(v["TC"], v["TB"], t))
        if "ST2CUT" in p:
            v = P["ST2CUT"].v
            mode = v["MODE"].astype(int)
            self.pss_mode = [t((mode == k).astype(float)[:, None]) for k in range(6)]
            self.blk["ST2CUT"] = (
                Lag(v["T1"], t), Lag(v["T2"], t),
                LeadLag(v["T5"], v["T6"], t), LeadLag(v["T7"], v["T8"], t),
                LeadLag(v["T9"], v["T10"], t),
            )
            if np.any(v["T4"] <= 0):
                raise ValueError("ST2CUT: washout T4 must be > 0")
            # PSS -> exciter input (vi) per exciter model
            self.pss_to = {}
            lk = self.link["ST2CUT"]
            for m in EXCITERS:
                sel = np.flatnonzero(lk["avr_model"] == m)
                if len(sel):
                    self.pss_to[m] = (self.ti(sel), self.ti(lk["avr"][sel]))
        if "IBRDC" in p:
            v = P["IBRDC"].v
            self.blk["IBRDC"] = (LeadLag(v["T1"], v["T2"], t), LeadLag(v["T3"], v["T4"], t))
            if np.any(v["Tw"] <= 0):
                raise ValueError("IBRDC: washout Tw must be > 0")
        self.vf0 = t(g["vf0"][:, None])
        self.tm0 = t(g["tm0"][:, None])
        self.idx = {m: {k: self.ti(a) for k, a in lk.items() if k not in ("_idx", "_on")
                        and not k.endswith("_model")} for m, lk in self.link.items()}

    def _network(self) -> None:
        pd = self.pd
        g = pd.dev["GENROU"].v
        if np.any(np.abs(g["xd2"] - g["xq2"]) > 1e-9):
            raise ValueError("GENROU: x''d != x''q (ANDES requires them equal)")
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
        if extra:
            self.pss_vpos = self.ti([pos_o[b] for b in extra])
        Zs = g["ra"] + 1j * g["xd2"]
        self.yg = self.tc((1.0 / Zs)[:, None])
        Yb = pd.Y.copy()
        np.add.at(Yb, (gb, gb), 1.0 / Zs)
        Z = np.linalg.inv(Yb)
        self.Z = Z
        self.Zoi = self.tc(Z[np.ix_(obs, inj)])  # V_obs = Zoi @ I_inj
        self.Zii = self.tc(Z[np.ix_(inj, inj)])
        ni = len(inj)
        Cg = np.zeros((ni, self.ng))  # injection slot <- generator
        Cg[[pos_i[b] for b in gb], np.arange(self.ng)] = 1.0
        self.Cg = self.tc(Cg)
        if len(ib):
            Ci = np.zeros((ni, len(ib)))
            Ci[[pos_i[b] for b in ib], np.arange(len(ib))] = 1.0
            self.Ci = self.tc(Ci)
        # fault table: the columns / rows of Z at each fault bus
        fb = sorted(pd.fault_y)
        self.fault_buses = fb
        ku = [pd.bus_uid(b) for b in fb]
        self.Zk_row_inj = self.tc(Z[np.ix_(ku, inj)].T) if fb else None  # [ni, nf]
        self.Zk_col_obs = self.tc(Z[np.ix_(obs, ku)]) if fb else None  # [no, nf]
        self.Zkk = self.tc(Z[ku, ku]) if fb else None
        self.fault_yk = self.tc([pd.fault_y[b] for b in fb]) if fb else None
        # all buses (measurements of the single-sample engine)
        self.Zfi = self.tc(Z[:, inj])
        self.Zk_col_full = self.tc(Z[:, ku]) if fb else None  # [nb, nf]
        self.V0_obs = self.tc(pd.V0[obs][:, None])
        self.a0_obs = self.t(np.angle(pd.V0[obs])[:, None])

    def _limits(self) -> None:
        """(slice, lower, upper) of states clamped after each step (anti-windup limits)."""
        P, lim = self.pd.dev, []

        def add(m, s, lo, hi):
            lim.append((self.pos_of[(m, s)], self.t(np.asarray(lo)[:, None]),
                        self.t(np.asarray(hi)[:, None])))

        if "TGOV1" in P:
            add("TGOV1", "LAG_y", P["TGOV1"].v["VMIN"], P["TGOV1"].v["VMAX"])
        if "IEEEG1" in P:
            add("IEEEG1", "IAW_y", P["IEEEG1"].v["PMIN"], P["IEEEG1"].v["PMAX"])
        if "EXDC2" in P:
            add("EXDC2", "LA_y", P["EXDC2"].v["VRMIN"], P["EXDC2"].v["VRMAX"])
        if "ESST3A" in P:
            v = P["ESST3A"].v
            add("ESST3A", "LAW1_y", v["VRMIN"], v["VRMAX"])
            add("ESST3A", "LAW2_y", v["VMMIN"], v["VMMAX"])
        if "REECA1" in P:
            add("REECA1", "s5_y", P["REECA1"].v["PMIN"], P["REECA1"].v["PMAX"])
        self.clamps = lim

    def clamp(self, x: list) -> None:
        for i, lo, hi in self.clamps:
            x[i] = _clip(x[i], lo, hi)

    # -- the right-hand side ----------------------------------------------------------------------
    def network(self, x, fault: dict | None, v_guess=None, iters: int | None = None,
                full: bool = False):
        """Bus voltages at the observed buses ``[B, n_obs]`` (complex) and the IBR currents."""
        p = self.p["GENROU"]
        G = lambda s: self.get(x, "GENROU", s)  # noqa: E731
        delta, e1q, e1d, e2d, e2q = G("delta"), G("e1q"), G("e1d"), G("e2d"), G("e2q")
        psi2q = p.gq1 * e1d + (1 - p.gq1) * e2q
        psi2d = p.gd1 * e1q + p.gd2 * (p.xd1 - p.xl) * e2d
        cd, sd = torch.cos(delta), torch.sin(delta)
        E = torch.complex(psi2d, -psi2q) * torch.complex(cd, sd)  # E'' e^{j delta}
        I_inj = self.Cg @ (E * self.yg)  # [n_inj, B]
        if fault is not None:
            rk, ck, coef = fault["row"], fault["col_obs"], fault["coef"]  # [ni, B], [no, B], [B]
            ck_inj = ck[: len(self.inj_bus)]
        if "REGCA1" in self.p:
            r = self.p["REGCA1"]
            S0, S1 = self.get(x, "REGCA1", "S0_y"), self.get(x, "REGCA1", "S1_y")
            B = S0.shape[1]
            Vi = v_guess if v_guess is not None else self.V0_obs[self.i_pos].expand(-1, B)
            for _ in range(self.ibr_iters if iters is None else iters):
                It = I_inj + self.Ci @ self._ibr_current(r, S0, S1, Vi)
                Vinj = self.Zii @ It
                if fault is not None:
                    Vinj = Vinj - (coef * (It * rk).sum(0)) * ck_inj
                Vi = Vinj[self.i_pos]
            I_inj = I_inj + self.Ci @ self._ibr_current(r, S0, S1, Vi)
        if full:  # every bus, for measurements
            V = self.Zfi @ I_inj
            if fault is not None:
                V = V - (coef * (I_inj * rk).sum(0)) * fault["col_full"]
            return V
        V = self.Zoi @ I_inj
        if fault is not None:
            V = V - (coef * (I_inj * rk).sum(0)) * ck
        return V, E, psi2d, psi2q, torch.complex(sd, cd)  # the last: j e^{-j delta}

    @staticmethod
    def _ibr_current(r, S0, S1, Vi):
        """REGCA1: I = (Ip - j Iq) V/|V| with the low-voltage Ip gain and the high-voltage Iq gain."""
        v = Vi.abs().clamp_min(1e-6)
        lvg = torch.clamp((v - r.Lvpnt0) * r.kLVG, 0.0, 1.0)
        hvg = torch.clamp(r.Khv * (v - r.Volim), 0.0, 999.0)
        iq = torch.maximum(S1 - hvg, r.Iolim)
        return torch.complex(S0 * lvg, -iq) * (Vi / v)

    def rhs(self, x, q, fault, a_ref, ref_conj, v_guess=None):
        """dx/dt (a list like ``x``); ``q`` ``[n_dc, B]``; ``a_ref`` ``[n_bf, B]``: unwrapped
        angles of the BusFreq buses at the start of the step and ``ref_conj = exp(-j a_ref)``
        (BusFreq differentiates the angle)."""
        B = x[0].shape[1]
        V, E, psi2d, psi2q, rot = self.network(x, fault, v_guess)
        dx = [None] * len(self.keys)
        # --- GENROU stator (ANDES GENROU, Flux0) ---
        p = self.p["GENROU"]
        G = lambda s: self.get(x, "GENROU", s)  # noqa: E731
        omega = G("omega")
        e1q, e1d, e2d, e2q = G("e1q"), G("e1d"), G("e2d"), G("e2q")
        Vg = V[self.g_pos]
        Idq = (E - Vg) * self.yg * rot
        Vdq = Vg * rot
        Id, Iq, vd, vq = Idq.real, Idq.imag, Vdq.real, Vdq.imag
        te = vq * Iq + vd * Id
        psi2 = torch.sqrt(psi2d**2 + psi2q**2)
        Se = torch.where(psi2 >= p.SAT_A, (psi2 - p.SAT_A) ** 2 * p.SAT_B / psi2,
                         torch.zeros_like(psi2))
        XadIfd = e1q + (p.xd - p.xd1) * (p.gd1 * Id - p.gd2 * e2d + p.gd2 * e1q) + Se * psi2d
        XaqI1q = e1d + (p.xq - p.xq1) * (p.gq2 * e1d - p.gq2 * e2q - p.gq1 * Iq) + Se * psi2q * p.gqd
        vgen = Vg.abs()
        # --- BusFreq: f = 1 + iwn * d/dt(lagged angle) ---
        b = self.p["BusFreq"]
        Ly, Wx = self.get(x, "BusFreq", "L_y"), self.get(x, "BusFreq", "WO_x")
        abf = a_ref + torch.angle(V[self.bf_pos] * ref_conj)
        dx[self.pos_of[("BusFreq", "L_y")]] = ((abf - b.a0) - Ly) / b.Tf
        dx[self.pos_of[("BusFreq", "WO_x")]] = (Ly - Wx) / b.Tw
        f_bf = 1 + b.iwn * (Ly - Wx) / b.Tw
        # --- governors -> tm ---
        tm = self.tm0.expand(-1, B).clone()
        if "TGOV1" in self.p:
            g, (lag, ll) = self.p["TGOV1"], self.blk["TGOV1"]
            syn = self.idx["TGOV1"]["syn"]
            wd = omega[syn] - g.wref
            pd_ = (g.pref + g.paux - wd) * g.gain
            LAG, LLx = self.get(x, "TGOV1", "LAG_y"), self.get(x, "TGOV1", "LL_x")
            _, d1 = lag(LAG, pd_)
            dx[self.pos_of[("TGOV1", "LAG_y")]] = _aw(d1, LAG, g.VMIN, g.VMAX)
            y, d2 = ll(LLx, LAG)
            dx[self.pos_of[("TGOV1", "LL_x")]] = d2
            tm[syn] = y - g.Dt * wd
        if "IEEEG1" in self.p:
            g, (ll, l4, l5, l6, l7) = self.p["IEEEG1"], self.blk["IEEEG1"]
            syn = self.idx["IEEEG1"]["syn"]
            S = lambda s: self.get(x, "IEEEG1", s)  # noqa: E731
            wd = g.wref - omega[syn]
            lly, dll = ll(S("LL_x"), wd, g.K)
            vs = (lly + g.tm012 + g.paux - S("IAW_y")) / g.T3
            vsl = _clip(vs, g.UC, g.UO)
            IAW = S("IAW_y")
            y4, d4 = l4(S("L4_y"), IAW)
            y5, d5 = l5(S("L5_y"), y4)
            y6, d6 = l6(S("L6_y"), y5)
            y7, d7 = l7(S("L7_y"), y6)
            for s, d in (("LL_x", dll), ("IAW_y", _aw(vsl, IAW, g.PMIN, g.PMAX)), ("L4_y", d4),
                         ("L5_y", d5), ("L6_y", d6), ("L7_y", d7)):
                dx[self.pos_of[("IEEEG1", s)]] = d
            tm[syn] = g.K1n * y4 + g.K3n * y5 + g.K5n * y6 + g.K7n * y7
        # --- PSS (ST2CUT) -> exciter input ---
        vs_in = {}
        if "ST2CUT" in self.p:
            s_, (l1, l2, ll1, ll2, ll3) = self.p["ST2CUT"], self.blk["ST2CUT"]
            syn = self.idx["ST2CUT"]["syn"]
            S = lambda s: self.get(x, "ST2CUT", s)  # noqa: E731
            m = self.pss_mode
            f_pss = f_bf[self.idx["ST2CUT"]["busfreq"]]
            v_pss = V[self.pss_vpos].abs()
            sig = (m[1] * (omega[syn] - 1) + m[2] * (f_pss - 1) + m[3] * te[syn] / s_.SnSb
                   + m[4] * (tm[syn] - s_.tm0) + m[5] * v_pss)
            y1, d1 = l1(S("L1_y"), s_.K1 * sig)
            y2, d2 = l2(S("L2_y"), torch.zeros_like(sig))
            IN = y1 + y2
            WOx = S("WO_x")
            wo = s_.T3 * (IN - WOx) / s_.T4
            y_1, dl1 = ll1(S("LL1_x"), wo)
            y_2, dl2 = ll2(S("LL2_x"), y_1)
            y_3, dl3 = ll3(S("LL3_x"), y_2)
            vss = _clip(y_3, s_.LSMIN, s_.LSMAX)
            vsout = torch.where((v_pss >= s_.VOL) & (v_pss <= s_.VOU), vss, torch.zeros_like(vss))
            for s, d in (("L1_y", d1), ("L2_y", d2), ("WO_x", (IN - WOx) / s_.T4),
                         ("LL1_x", dl1), ("LL2_x", dl2), ("LL3_x", dl3)):
                dx[self.pos_of[("ST2CUT", s)]] = d
            for mname, (src, dst) in self.pss_to.items():
                acc = torch.zeros(self.pd.dev[mname].n, B, dtype=self.dtype, device=self.device)
                vs_in[mname] = acc.index_add(0, dst, vsout[src])
        # --- exciters -> vf ---
        vf = self.vf0.expand(-1, B).clone()
        for mname in EXCITERS:
            if mname not in self.p:
                continue
            e, (lags, ll) = self.p[mname], self.blk[mname]
            syn = self.idx[mname]["syn"]
            S = lambda s, mname=mname: self.get(x, mname, s)  # noqa: E731
            sl = lambda s, mname=mname: self.pos_of[(mname, s)]  # noqa: E731
            v = vgen[syn]
            w = omega[syn]
            vsout = vs_in.get(mname, 0.0)
            if mname == "EXDC2":
                LS, dLS = lags["TR"](S("LS_y"), v)
                vp, Wx = S("vp"), S("W_x")
                Wy = e.KF1 * (vp - Wx) / e.TF1
                vi = e.vref - LS - Wy + vsout
                lly, dll = ll(S("LL_x"), vi)
                LA = S("LA_y")
                _, dla = lags["TA"](LA, e.KA * lly)
                vout = w * vp
                sevp = torch.where(vout >= e.SAT_A, (vp - e.SAT_A) ** 2 * e.SAT_B,
                                   torch.zeros_like(vp))
                dvp = (LA - e.KE * vp - sevp) / e.TE
                for s, d in (("vp", dvp), ("LS_y", dLS), ("LL_x", dll),
                             ("LA_y", _aw(dla, LA, e.VRMIN, e.VRMAX)), ("W_x", (vp - Wx) / e.TF1)):
                    dx[sl(s)] = d
            elif mname == "ESDC2A":
                _, dLG = lags["TR"](S("LG_y"), v)
                INT, WFx = S("INT_y"), S("WF_x")
                WFy = e.KF * (INT - WFx) / e.TF1
                vi = e.vref - v - WFy + vsout
                lly, dll = ll(S("LL_x"), vi)
                LA = S("LA_y")
                _, dla = lags["TA"](LA, e.KA * lly)
                vout = INT
                se = torch.where(vout >= e.SAT_A, (INT - e.SAT_A) ** 2 * e.SAT_B,
                                 torch.zeros_like(INT))
                vfe = INT * e.KE + se
                for s, d in (("LG_y", dLG), ("LL_x", dll),
                             ("LA_y", _aw(dla, LA, e.VRMIN * v, e.VRMAXc * v)),
                             ("INT_y", (LA - vfe) / e.TE), ("WF_x", (INT - WFx) / e.TF1)):
                    dx[sl(s)] = d
            elif mname == "EXST1":
                LG, dLG = lags["TR"](S("LG_y"), v)
                LR, WFx = S("LR_y"), S("WF_x")
                WFy = e.KF * (LR - WFx) / e.TF
                vi = e.vref - LG - WFy + vsout
                vl = _clip(vi, e.VIMIN, e.VIMAX)
                lly, dll = ll(S("LL_x"), vl)
                LRy, dlr = lags["TA"](LR, e.KA * lly)
                xad = XadIfd[syn]
                vfmax, vfmin = e.VRMAX - e.KC * xad, e.VRMIN - e.KC * xad
                vout = torch.where(WFy > vfmax, vfmax, torch.where(WFy < vfmin, vfmin, LRy))
                for s, d in (("LG_y", dLG), ("LL_x", dll), ("LR_y", dlr), ("WF_x", (LR - WFx) / e.TF)):
                    dx[sl(s)] = d
            else:  # ESST3A
                LG, dLG = lags["TR"](S("LG_y"), v)
                vi = e.vref - LG + vsout
                vil = _clip(vi, e.VIMIN, e.VIMAX)
                hg = torch.maximum(vil, e.UEL)
                lly, dll = ll(S("LL_x"), hg)
                L1 = S("LAW1_y")
                L1y, dl1 = lags["TA"](L1, e.KA * lly)
                L1y = _clip(L1y, e.VRMIN, e.VRMAX)
                kpc = torch.complex(e.KP * torch.cos(e.THETAP * math.pi / 180),
                                    e.KP * torch.sin(e.THETAP * math.pi / 180))
                vdq = torch.complex(vd[syn], vq[syn])
                idq = torch.complex(Id[syn], Iq[syn])
                VE = (kpc * vdq + 1j * (e.KI + kpc * e.XL) * idq).abs()
                IN = e.KC * XadIfd[syn] / VE
                fex = torch.where(
                    IN <= 0, torch.ones_like(IN),
                    torch.where(IN <= 0.433, 1 - 0.577 * IN,
                                torch.where(IN <= 0.75, torch.sqrt(torch.clamp(0.75 - IN**2, min=0)),
                                            torch.where(IN <= 1, 1.732 * (1 - IN),
                                                        torch.zeros_like(IN)))))
                vb = torch.minimum(VE * fex, e.VBMAX)
                L2 = S("LAW2_y")
                vout = vb * L2
                vg = torch.minimum(e.KG * vout, e.VGMAX)
                vrs = L1y - vg
                _, dl2 = lags["TM"](L2, e.KM * vrs)
                for s, d in (("LG_y", dLG), ("LL_x", dll), ("LAW1_y", _aw(dl1, L1, e.VRMIN, e.VRMAX)),
                             ("LAW2_y", _aw(dl2, L2, e.VMMIN, e.VMMAX))):
                    dx[sl(s)] = d
            vf[syn] = vout
        # --- GENROU dynamics ---
        for s, d in (
            ("delta", 2 * math.pi * p.fn * (omega - 1)),
            ("omega", (tm - te - p.D * (omega - 1)) / p.M),
            ("e1q", (vf - XadIfd) / p.Td10),
            ("e1d", -XaqI1q / p.Tq10),
            ("e2d", (-e2d + e1q - (p.xd1 - p.xl) * Id) / p.Td20),
            ("e2q", (-e2q + e1d + (p.xq1 - p.xl) * Iq) / p.Tq20),
        ):
            dx[self.pos_of[("GENROU", s)]] = d
        # --- IBRDC -> REECA1 -> REGCA1 ---
        if "REECA1" in self.p:
            r = self.p["REECA1"]
            vibr = V[self.i_pos].abs()
            Pref = r.Pref0.expand(-1, B)
            if "IBRDC" in self.p:
                c, (ll1, ll2) = self.p["IBRDC"], self.blk["IBRDC"]
                S = lambda s: self.get(x, "IBRDC", s)  # noqa: E731
                sig = f_bf[self.idx["IBRDC"]["busf1"]] - c.kr * f_bf[self.idx["IBRDC"]["busf2"]]
                WOx = S("WO_x")
                wo = -c.K * (sig - WOx)
                y1, d1 = ll1(S("LL1_x"), wo)
                y2, d2 = ll2(S("LL2_x"), y1)
                posc = _clip(y2, c.Vmin, c.Vmax)
                for s, d in (("WO_x", (sig - WOx) / c.Tw), ("LL1_x", d1), ("LL2_x", d2)):
                    dx[self.pos_of[("IBRDC", s)]] = d
                Pref = Pref.index_add(0, self.idx["IBRDC"]["ree"], c.u * q * posc)
            S = lambda s: self.get(x, "REECA1", s)  # noqa: E731
            v = vibr[self.idx["REECA1"]["reg"]]
            vp = torch.clamp(v, min=0.01)
            dip = ((v < r.Vdip) | (v > r.Vup)).to(self.dtype)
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
            vdl1c = (vdl1 < r.Imaxr).to(self.dtype)
            iqmax = r.zVDL1 * (vdl1c * vdl1 + (1 - vdl1c) * r.Imaxr) + 1e8 * (1 - r.zVDL1)
            iqhl = _clip(s4 + iqinj, -iqmax, iqmax)
            ipmax = torch.sqrt(torch.clamp(r.Imax**2 - iqhl**2, min=0.0))
            iphl = torch.minimum(torch.clamp(s5 / vp, min=0.0), ipmax)
            # ANDES rate limiters bound the equation value T*dy/dt, not dy/dt
            dpf = torch.clamp(Pref - pf, r.dPmin, r.dPmax) / r.tpfilt
            for s, d in (
                ("s0_y", (v - s0) / r.Trv),
                ("s4_y", (1 - dip) * (-r.qref0 / vp - s4) / r.Tiq),
                ("pfilt_y", dpf),
                ("s5_y", _aw((1 - dip) * (pf - s5) / r.Tpord, s5, r.PMIN, r.PMAX)),
            ):
                dx[self.pos_of[("REECA1", s)]] = d
            g = self.p["REGCA1"]
            reg = self.idx["REECA1"]["reg"]  # REECA1 k drives REGCA1 reg[k]
            S0, S1 = self.get(x, "REGCA1", "S0_y")[reg], self.get(x, "REGCA1", "S1_y")[reg]
            d0 = torch.minimum(iphl - S0, g.Rrpwr[reg]) / g.Tg[reg]
            e1 = iqhl - S1
            e1 = torch.where(g.q0[reg] > 0, torch.minimum(e1, g.Iqrmax[reg]), e1)
            e1 = torch.where(g.q0[reg] < 0, torch.maximum(e1, g.Iqrmin[reg]), e1)
            d1 = e1 / g.Tg[reg]
            dS0, dS1 = torch.empty_like(d0), torch.empty_like(d1)
            dS0[reg], dS1[reg] = d0, d1
            dx[self.pos_of[("REGCA1", "S0_y")]] = dS0
            dx[self.pos_of[("REGCA1", "S1_y")]] = dS1
        return dx, V
