"""The ANDES reference engine (andes 2.0.0).

The plant is built from the case's ANDES data: devices listed under ``disable`` and PSS outside
``pss_keep_buses`` put out of service, one PV + REGCA1 + REECA1 per IBR (at the bus voltage of the
unmodified case's power flow, so the voltage profile is kept), a BusFreq at every PMU and DC
input bus, one ``IBRDC`` per DC, and one (dormant) ``Fault`` per fault bus. Loads are scaled by the
OC, IBRs set to ``wind_scale * p_mw`` and thermal units scaled uniformly to balance.

Faults on demand use the switch-table trick (private ANDES fields, pinned to andes 2.0.0):
set Fault.tf/tc, rebuild ``system.switch_dict`` with ``store_switch_times`` and point
``TDS._switch_idx`` at the first event after now. Covered by tests/unit/test_grid_andes.py.
"""

from __future__ import annotations

import logging
import math

import numpy as np

from tac.errors import ConfigError, SimulationError
from tac.grid import andes_codegen
from tac.grid.andes_dc import MODEL_NAME
from tac.grid.case import Case, _parse_line, andes_case_path
from tac.grid.engine import Engine, Measurements
from tac.grid.fault import Fault
from tac.grid.oc import OperatingCondition

FAR = 1.0e4  # "never" for dormant fault devices
PSS_MODELS = ("IEEEST", "ST2CUT")
log = logging.getLogger(__name__)
_BASE_PF: dict[str, dict] = {}


def _load(case: Case):
    return andes_codegen.load(andes_case_path(case.spec.andes_case), setup=False)


ZERO_V = 1e-3  # pu: a bus this low that is not faulted is a spurious network solution

class _Capture(logging.Handler):
    def __init__(self) -> None:
        super().__init__(logging.DEBUG)
        self.lines: list[str] = []

    def emit(self, record: logging.LogRecord) -> None:
        self.lines.append(record.getMessage())


def init_tds(ss, ignore: list[str] | tuple[str, ...], where: str) -> None:
    """``TDS.init`` with ANDES's initialisation report held back: residuals at t=0 whose names
    start with one of ``ignore`` (the case's ``init_ignore``: offsets present in the original data)
    give one INFO line; any other residual raises :class:`SimulationError` with ANDES's report."""
    cap = _Capture()
    andes_log = logging.getLogger("andes")
    handlers, propagate, level = andes_log.handlers[:], andes_log.propagate, andes_log.level
    andes_log.handlers[:], andes_log.propagate = [cap], False
    andes_log.setLevel(logging.WARNING)
    try:
        ss.TDS.init()
    finally:
        andes_log.handlers[:], andes_log.propagate = handlers, propagate
        andes_log.setLevel(level)
    dae = ss.dae
    ignored: dict[str, list[float]] = {}
    bad = []
    for names, vals in ((dae.x_name, dae.f), (dae.y_name, dae.g)):
        for name, v in zip(names, vals, strict=True):
            if not abs(v) > 1e-3:  # NaN counts as a residual
                continue
            prefix = next((p for p in ignore if name.startswith(p)), None)
            if prefix is None:
                bad.append(f"{name}={v:.3g}")
            else:
                ignored.setdefault(prefix, []).append(abs(float(v)))
    if bad or (not ss.TDS.initialized and not ignored):
        report = "\n".join(cap.lines[-40:])
        raise SimulationError(
            f"{where}: infeasible OC: dynamic initialisation failed, residuals {bad[:6]} (an IBR "
            f"or governor beyond its limits?)" + (f"\nANDES said:\n{report}" if report else "")
        )
    if ignored:
        log.info(
            "%s: ANDES initialisation residuals ignored (case init_ignore): %s", where,
            ", ".join(f"{p} x{len(v)} (max |r| {max(v):.3g})" for p, v in ignored.items()),
        )


def _set_u(ss, model: str, idxs, value: float = 0.0) -> None:
    mdl = getattr(ss, model)
    for i in idxs:
        mdl.u.v[mdl.idx2uid(i)] = value


def base_power_flow(case: Case) -> dict:
    """Power flow of the unmodified case (after ``disable``): bus voltages and dispatch totals."""
    key = case.hash
    if key in _BASE_PF:
        return _BASE_PF[key]
    ss = _load(case)
    ss.setup()
    for model, idxs in case.spec.disable.items():
        _set_u(ss, model, idxs)
    ss.PFlow.run()
    if not ss.PFlow.converged:
        raise SimulationError(
            f"case {case.case_id}: base power flow of {case.spec.andes_case} does not converge"
        )
    sb = ss.config.mva
    vm = {int(b): float(v) for b, v in zip(ss.Bus.idx.v, ss.Bus.v.v, strict=True)}
    out = {
        "vm": vm,
        "load_mw": float(np.sum(ss.PQ.p0.v * ss.PQ.u.v)) * sb,
        "pv_mw": float(np.sum(ss.PV.p0.v * ss.PV.u.v)) * sb,
        "slack_mw": float(np.sum(ss.Slack.p.v * ss.Slack.u.v)) * sb,
        "sb": sb,
    }
    out["thermal_mw"] = out["pv_mw"] + out["slack_mw"]
    out["loss_mw"] = out["thermal_mw"] - out["load_mw"]
    _BASE_PF[key] = out
    return out


def line_flows_mw(ss, lines: dict[str, list[tuple[int, bool]]], vm, va) -> dict[str, float]:
    """P (MW) of each named line (all circuits, from its first bus) by ANDES's Line equations,
    from bus voltage magnitudes / angles indexed by bus number (``vm[b]``, ``va[b]``)."""
    L = ss.Line
    b1, b2 = L.bus1.v, L.bus2.v
    out = {}
    for name, rows in lines.items():
        tot = 0.0
        for uid, fwd in rows:
            u = L.ue.v[uid] if hasattr(L, "ue") else L.u.v[uid]
            v1, v2 = vm[int(b1[uid])], vm[int(b2[uid])]
            gh, ghk, bhk = L.gh.v[uid], L.ghk.v[uid], L.bhk.v[uid]
            itap, itap2 = L.itap.v[uid], L.itap2.v[uid]
            d = va[int(b1[uid])] - va[int(b2[uid])] - L.phi.v[uid]
            p1 = v1**2 * (gh + ghk) * itap2 - v1 * v2 * (ghk * math.cos(d) + bhk * math.sin(d)) * itap
            p2 = v2**2 * (gh + ghk) - v1 * v2 * (ghk * math.cos(d) - bhk * math.sin(d)) * itap
            tot += u * (p1 if fwd else p2)
        out[name] = tot * ss.config.mva
    return out


class AndesEngine(Engine):
    def __init__(
        self,
        case: Case,
        oc: OperatingCondition,
        dt: float | None = None,
        extra_fault_buses: list[int] | tuple[int, ...] = (),
    ) -> None:
        self.case = case
        self.oc = oc
        self.dt = dt or case.spec.dt
        base = base_power_flow(case)
        self._base = base
        sp = case.spec
        ss = _load(case)
        sb = base["sb"]
        # --- IBRs ---
        extra: dict[str, dict[str, float]] = {"REGCA1": {}, "REECA1": {}}
        for key, val in sp.ibr_params.items():
            model, _, name = key.partition(".")
            if model not in extra or not name:
                raise ConfigError(f"{case.path}: ibr_params: {key!r} is not 'REGCA1.<param>' or "
                                  "'REECA1.<param>'")
            extra[model][name] = val
        wind_mw = 0.0
        qlim = sp.ibr_q_limit if sp.ibr_q_limit is not None else 1.0
        for ibr in sp.ibrs:
            p = oc.wind_scale * ibr.p_mw
            wind_mw += p
            ss.add(
                "PV",
                dict(
                    idx=f"PV_{ibr.id}",
                    bus=ibr.bus,
                    name=f"PV_{ibr.id}",
                    p0=p / sb,
                    v0=base["vm"][ibr.bus],
                    Sn=ibr.rating,
                    qmax=qlim * ibr.rating / sb,
                    qmin=-qlim * ibr.rating / sb,
                    pmax=ibr.rating / sb,
                    pmin=0,
                ),
            )
            ss.add(
                "REGCA1",
                dict(
                    idx=f"REG_{ibr.id}",
                    bus=ibr.bus,
                    gen=f"PV_{ibr.id}",
                    Sn=ibr.rating,
                    Lvplsw=0,
                    **extra["REGCA1"],
                ),
            )
            ss.add(
                "REECA1",
                dict(
                    idx=f"REE_{ibr.id}",
                    reg=f"REG_{ibr.id}",
                    PFFLAG=0,
                    VFLAG=0,
                    QFLAG=0,
                    PFLAG=0,
                    PQFLAG=0,
                    Vref0=base["vm"][ibr.bus],
                    **extra["REECA1"],
                ),
            )
        # --- frequency measurements ---
        ibr_bus = {i.id: i.bus for i in sp.ibrs}
        fbuses = [p.bus for p in case.pmus] + list(case.gen_buses) + [case.reference_bus]
        for d in sp.dcs:
            fbuses += [d.bus1 or ibr_bus[d.ibr]] + ([d.bus2] if d.bus2 is not None else [])
        self.freq_buses = list(dict.fromkeys(fbuses))
        for b in self.freq_buses:
            ss.add("BusFreq", dict(idx=f"BF{b}", bus=b))
        # --- DCs ---
        for d in sp.dcs:
            b1 = d.bus1 or ibr_bus[d.ibr]
            b2 = d.bus2 if d.input == "diff" else b1
            ss.add(
                MODEL_NAME,
                dict(
                    idx=d.id,
                    ree=f"REE_{d.ibr}",
                    busf1=f"BF{b1}",
                    busf2=f"BF{b2}",
                    kr=1.0 if d.input == "diff" else 0.0,
                    K=d.K,
                    Tw=d.Tw,
                    T1=d.T1,
                    T2=d.T2,
                    T3=d.T3,
                    T4=d.T4,
                    Vmax=d.p_max_mw / sb,
                    Vmin=-d.p_max_mw / sb,
                    q=0.0,
                ),
            )
        # --- dormant faults ---
        self.fault_buses = list(dict.fromkeys(case.all_fault_buses + list(extra_fault_buses)))
        for b in self.fault_buses:
            ss.add("Fault", dict(idx=f"F{b}", bus=b, tf=FAR, tc=FAR + 1, xf=case.xf(b)))
        try:
            ss.setup()
        except Exception as exc:  # noqa: BLE001 - ANDES raises plain exceptions on bad data
            raise SimulationError(f"case {case.case_id}: ANDES setup failed: {exc}") from exc
        # --- disabled devices and PSS selection ---
        for model, idxs in sp.disable.items():
            _set_u(ss, model, idxs)
        self.pss_off = []
        if sp.pss_keep_buses is not None:
            syn_bus = {i: int(b) for i, b in zip(ss.GENROU.idx.v, ss.GENROU.bus.v, strict=True)}
            exc_syn = {}
            for g in ss.models.values():
                if getattr(g, "group", "") == "Exciter" and g.n:
                    exc_syn.update(dict(zip(g.idx.v, g.syn.v, strict=True)))
            for pm in PSS_MODELS:
                mdl = getattr(ss, pm)
                for i, avr in zip(list(mdl.idx.v), list(mdl.avr.v), strict=True):
                    if syn_bus.get(exc_syn.get(avr)) not in sp.pss_keep_buses:
                        _set_u(ss, pm, [i])
                        self.pss_off.append(f"{pm}:{i}")
        # --- operating condition ---
        ss.PQ.p0.v[:] *= oc.load_scale
        ss.PQ.q0.v[:] *= oc.load_scale
        thermal_target = oc.load_scale * base["load_mw"] + base["loss_mw"] - wind_mw
        alpha = thermal_target / base["thermal_mw"]
        ibr_pv = {ss.PV.idx2uid(f"PV_{i.id}") for i in sp.ibrs}
        for uid in range(ss.PV.n):
            if uid not in ibr_pv:
                ss.PV.p0.v[uid] *= alpha
        self.thermal_scale = float(alpha)
        self.wind_mw = wind_mw
        if sp.ibr_q_limit is not None:
            # IBR PVs become PQ at their reactive limit (ANDES pv2pq applies to every PV)
            ss.PV.config.pv2pq = 1
        self.ss = ss
        self._check_pf()
        # --- TDS ---
        cfg = ss.TDS.config
        cfg.tstep = self.dt
        cfg.no_tqdm = 1
        cfg.tf = 0.0
        init_tds(ss, self.case.spec.init_ignore, self._where())
        self.omega_addr = np.asarray(ss.GENROU.omega.a)
        self._H = np.asarray(ss.GENROU.M.v, float) / 2.0
        self.machine_buses = [int(b) for b in ss.GENROU.bus.v]
        self._dc_uid = {d: ss.IBRDC.idx2uid(d) for d in case.dc_ids}
        self._bf_addr = {b: ss.BusFreq.f.a[ss.BusFreq.idx2uid(f"BF{b}")] for b in self.freq_buses}
        self._bus_uid = {int(b): i for i, b in enumerate(ss.Bus.idx.v)}
        self._vm_addr = {b: int(ss.Bus.v.a[u]) for b, u in self._bus_uid.items()}
        self._va_addr = {b: int(ss.Bus.a.a[u]) for b, u in self._bus_uid.items()}
        self._lines = self._line_table(case.tie_lines + list(sp.metered_lines))
        self._active_fault: int | None = None
        self.reset()

    # -- construction helpers ---------------------------------------------------------------
    def _where(self) -> str:
        return f"case {self.case.case_id}, OC {self.oc.name}"

    def _check_pf(self) -> None:
        ss = self.ss
        ss.PFlow.run()
        if not ss.PFlow.converged:
            raise SimulationError(f"{self._where()}: infeasible OC: power flow does not converge")
        lo, hi = self.case.spec.v_limits
        vm = ss.Bus.v.v
        bad = [
            (int(b), round(float(v), 3))
            for b, v in zip(ss.Bus.idx.v, vm, strict=True)
            if not lo <= v <= hi
        ]
        if bad:
            raise SimulationError(
                f"{self._where()}: infeasible OC: bus voltages outside [{lo}, {hi}] pu: {bad[:8]}"
            )
        slack = float(np.sum(ss.Slack.p.v)) * ss.config.mva
        if slack < 0:
            raise SimulationError(
                f"{self._where()}: infeasible OC: slack generation {slack:.0f} MW < 0"
            )
        over = []
        sb = ss.config.mva
        for g, sn, bus in zip(ss.GENROU.gen.v, ss.GENROU.Sn.v, ss.GENROU.bus.v, strict=True):
            mdl = ss.PV if g in ss.PV.idx.v else ss.Slack
            uid = mdl.idx2uid(g)
            p_mw = float(mdl.p.v[uid] if mdl is ss.Slack else mdl.p0.v[uid]) * sb
            if p_mw > 1.0 * sn:
                over.append(f"bus {int(bus)}: {p_mw:.0f} MW > {sn:.0f} MVA")
        if over:
            raise SimulationError(f"{self._where()}: infeasible OC: generators dispatched above "
                                  f"their rating: {over[:6]}")
        if self.thermal_scale <= 0.05:
            raise SimulationError(
                f"{self._where()}: infeasible OC: thermal scale {self.thermal_scale:.2f}"
            )
        self.slack_mw = slack

    def _line_table(self, names: list[str]) -> dict[str, list[tuple[int, int, bool]]]:
        ss = self.ss
        out = {}
        b1, b2 = list(ss.Line.bus1.v), list(ss.Line.bus2.v)
        for name in names:
            a, b = _parse_line(name)
            rows = []
            for uid in range(ss.Line.n):
                if (int(b1[uid]), int(b2[uid])) == (a, b):
                    rows.append((uid, True))
                elif (int(b1[uid]), int(b2[uid])) == (b, a):
                    rows.append((uid, False))
            if not rows:
                raise SimulationError(f"case {self.case.case_id}: line {name} not in the network")
            out[name] = rows
        return out

    def oc_report(self) -> dict:
        return {
            "thermal_scale": self.thermal_scale,
            "wind_mw": self.wind_mw,
            "slack_mw": self.slack_mw,
            "load_mw": self.oc.load_scale * self._base["load_mw"],
            "wind_share": self.wind_mw
            / (self.oc.load_scale * self._base["load_mw"] + self._base["loss_mw"]),
        }

    # -- Engine API -------------------------------------------------------------------------
    @property
    def t(self) -> float:
        return float(self.ss.dae.t)

    @property
    def machine_H(self) -> np.ndarray:
        return self._H.copy()

    def reset(self) -> None:
        ss = self.ss
        ss.TDS.reinit()  # restores params (q = 0, dormant faults) and the initial state
        self._active_fault = None
        self._reschedule()

    def _reschedule(self) -> None:
        ss = self.ss
        ss.switch_dict.clear()
        ss.store_switch_times(ss.exist.tds)
        order = sorted(ss.switch_dict)
        items = {k: ss.switch_dict[k] for k in order}
        ss.switch_dict.clear()
        ss.switch_dict.update(items)
        ss.switch_times = np.array(order)
        ss.n_switches = len(order)
        now = self.t
        idx = int(np.searchsorted(ss.switch_times, now, side="right"))
        ss.TDS._switch_idx = idx

    def _fault_uid(self, bus: int) -> int:
        if bus not in self.fault_buses:
            raise SimulationError(
                f"{self._where()}: bus {bus} is not a fault bus of this engine "
                f"(case fault buses or extra_fault_buses: {self.fault_buses})"
            )
        return self.ss.Fault.idx2uid(f"F{bus}")

    def _set_xf(self, uid: int, xf: float, rf: float = 0.0) -> None:
        F = self.ss.Fault
        F.xf.v[uid] = xf
        F.rf.v[uid] = rf
        y = 1.0 / complex(rf, xf)
        F.gf.v[uid] = y.real
        F.bf.v[uid] = y.imag

    def schedule_fault(self, fault: Fault) -> None:
        fault = fault.resolved(self.case)
        if fault.t_fault <= self.t + 2e-4:
            raise SimulationError(
                f"{self._where()}: fault at t={fault.t_fault} is not after now (t={self.t})"
            )
        uid = self._fault_uid(fault.bus)
        F = self.ss.Fault
        self._set_xf(uid, fault.xf, fault.rf)
        F.tf.v[uid] = fault.t_fault
        F.tc.v[uid] = fault.t_clear
        self._active_fault = fault.bus
        self._reschedule()

    def apply_fault(self, bus: int, xf: float | None = None) -> None:
        """Fault at ``bus`` from now (tabled 0.2 ms ahead, the smallest safe ANDES event gap)."""
        if self._active_fault is not None:
            raise SimulationError(
                f"{self._where()}: a fault is already on (bus {self._active_fault})"
            )
        uid = self._fault_uid(bus)
        F = self.ss.Fault
        self._set_xf(uid, self.case.xf(bus) if xf is None else xf)
        F.tf.v[uid] = self.t + 2e-4
        F.tc.v[uid] = FAR
        self._active_fault = bus
        self._reschedule()

    def clear_fault(self) -> None:
        if self._active_fault is None:
            raise SimulationError(f"{self._where()}: no fault to clear")
        uid = self._fault_uid(self._active_fault)
        F = self.ss.Fault
        if F.tf.v[uid] > self.t:
            raise SimulationError(f"{self._where()}: fault not applied yet (t={self.t})")
        F.tc.v[uid] = self.t + 2e-4
        self._active_fault = None
        self._reschedule()

    def set_q(self, dc_id: str, q: int | float) -> None:
        if dc_id not in self._dc_uid:
            raise SimulationError(
                f"{self._where()}: unknown DC {dc_id!r} (DCs: {list(self._dc_uid)})"
            )
        self.ss.IBRDC.q.v[self._dc_uid[dc_id]] = float(q)
        self.ss.TDS._last_switch_t = self.t  # refresh the Jacobian over the next 0.1 s

    def q(self) -> dict[str, float]:
        return {d: float(self.ss.IBRDC.q.v[u]) for d, u in self._dc_uid.items()}

    def advance(self, dt: float) -> None:
        ss = self.ss
        if dt <= 0:
            return
        target = self.t + dt
        ss.TDS.config.tf = target
        ok = ss.TDS.run(no_summary=True)
        if ss.TDS.busted or not ok or self.t < target - 1e-6:
            # ANDES says which in its error message (its exit code is set either way)
            why = ("loss of synchronism (rotor angle separation > 180 deg)"
                   if "stability criteria" in str(getattr(ss.TDS, "err_msg", ""))
                   else "TDS did not converge")
            raise SimulationError(
                f"{self._where()}: {why} at t={self.t:.4f}"
                + (f" (fault bus {self._active_fault})" if self._active_fault else "")
            )
        self._check_network()

    def _check_network(self) -> None:
        """Refuse a spurious zero-voltage network solution: at the ends of series capacitors next
        to a fault ANDES's Newton solve can land on buses at 0 pu (power balance holds at zero
        voltage whatever the current; the current balance is off by pu there), during the fault
        and after clearing, leaving a bolted fault that is not there
        (reports/grid/andes_nonconvergence.md). A bus below ``ZERO_V`` other than a faulted one
        is such a solution."""
        ss = self.ss
        v = np.asarray(ss.dae.y[ss.Bus.v.a], float)
        low = set(np.flatnonzero(v < ZERO_V).tolist())
        if not low:
            return
        F = ss.Fault
        on = {ss.Bus.idx2uid(F.bus.v[u]) for u in range(F.n)
              if F.tf.v[u] <= self.t < F.tc.v[u]}
        bad = sorted(low - on)
        if bad:
            buses = [ss.Bus.idx.v[u] for u in bad]
            raise SimulationError(
                f"{self._where()}: spurious zero-voltage network solution at buses {buses[:8]} "
                f"at t={self.t:.4f} (ANDES numerical failure; series-capacitor ends)"
                + (f" (fault bus {self._active_fault})" if self._active_fault else ""))

    def _state(self) -> tuple[np.ndarray, np.ndarray]:
        """(x, y) at the current time: the last *converged* solution.

        When an event falls at the end of an advance (e.g. fault clearing), ANDES has already
        applied it and reset the algebraic variables to their pre-fault values as the next Newton
        guess; the stored time series still holds the solution at that instant, so it is used.
        """
        dae = self.ss.dae
        ts = dae.ts
        if ts._ys:
            t_last = next(reversed(ts._ys))
            if abs(t_last - float(dae.t)) < 1e-12:
                return ts._xs[t_last], ts._ys[t_last]
        return dae.x, dae.y

    def measure(self) -> Measurements:
        x, y = self._state()
        f_n = self.case.spec.f_nominal
        freq = {b: float(y[a]) * f_n for b, a in self._bf_addr.items()}
        vm = {b: float(y[a]) for b, a in self._vm_addr.items()}
        va = {b: float(y[a]) for b, a in self._va_addr.items()}
        return Measurements(
            t=self.t,
            bus_freq_hz=freq,
            bus_vm=vm,
            bus_va=va,
            line_p_mw=self._line_flows(y),
            machine_speed=np.array(x[self.omega_addr], float),
            machine_H=self._H.copy(),
        )

    def _line_flows(self, y: np.ndarray) -> dict[str, float]:
        vm = {b: y[a] for b, a in self._vm_addr.items()}
        va = {b: y[a] for b, a in self._va_addr.items()}
        return line_flows_mw(self.ss, self._lines, vm, va)

    def speed_trace(self) -> tuple[np.ndarray, np.ndarray]:
        ts = self.ss.dae.ts
        t = np.asarray(ts.t, float)
        w = np.asarray(ts.x, float)[:, self.omega_addr]
        return t, w

    # -- small-signal -----------------------------------------------------------------------
    def eigen(self) -> dict:
        """ANDES EIG at the initial state (q as currently set). Returns mu, freq (Hz), zeta."""
        ss = self.ss
        D = ss.IBRDC
        ss.dae.y[D.qv.a] = D.q.v  # the algebraic copy of q, as the next TDS step would solve it
        ss.vars_to_models()
        ss.TDS.fg_update(ss.exist.pflow_tds)
        ss.j_update(models=ss.exist.pflow_tds)  # EIG reads the stored Jacobians
        ss.EIG.run()
        mu = np.asarray(ss.EIG.mu)
        f = np.abs(mu.imag) / 2 / np.pi
        with np.errstate(divide="ignore", invalid="ignore"):
            zeta = np.where(np.abs(mu) > 0, -mu.real / np.abs(mu), 1.0)
        pf = getattr(ss.EIG, "pfactors", None)
        return {"mu": mu, "freq": f, "zeta": zeta, "pfactors": pf, "x_names": list(ss.dae.x_name)}
