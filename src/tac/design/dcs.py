"""``tac design dcs``: every DC of a case designed by the residue method, as WADC engineers do.

1. Modes: the ``n_modes`` least-damped electromechanical modes of the base OC with every DC open.
2. Target: each DC gets its own mode (an assignment maximising the product of the DCs'
   controllability ``|w_i^H b| / |lambda_i|`` of their modes).
3. Input: a local mode (its two leading, antiphase machines in one area) is seen on the DC's
   local frequency; an inter-area mode on ``f(own bus) - f(remote bus)``, the remote bus being
   the probe across the swing that observes the mode most.
4. Compensation and gain (:mod:`tac.design.leadlag`): lead-lag stages rotating the residue into
   the left half-plane; the gain that brings the mode ``+points`` of damping on its own, capped so
   that the DC stays linear (``|P_mod| <= p_max``) for a swing of ``swing_mhz`` on the mode's
   leading machine; the gain is then corrected on the closed-loop eigenvalues (ANDES EIG).
5. Interaction table: each DC alone, the fixed set and all DCs against every mode.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml
from scipy.optimize import linear_sum_assignment

from tac.design.closedloop import ClosedLoop
from tac.design.leadlag import Compensation, compensate, gain_for_damping, leadlag, washout
from tac.design.openloop import Mode, OpenLoop, damping
from tac.errors import ConfigError
from tac.grid.case import Case, design_path, load_case

MODULATION_LIMIT_NOTE = (
    "p_max_mw of each site is kept: 7-17 % of the IBR's rating, of the order of the +-125 MW of the "
    "WECC Pacific DC Intertie damping controller; the gain cap keeps the DC linear up to the stated "
    "swing of the mode's leading machine")


@dataclass
class DcDesign:
    dc_id: str
    bus: int
    mode: Mode
    kind: str  # "inter-area" | "local"
    leaders: tuple[int, int | None]  # leading machine bus, leading antiphase machine bus
    bus2: int | None
    residue: complex
    comp: Compensation
    K: float
    K_cap: float
    Tw: float
    p_max_mw: float
    zeta_target: float
    margin: float = 1.0  # the gain leaves room for margin x K (cap and stability alone)
    zeta_pred: float = math.nan
    zeta_closed: float = math.nan
    history: list[tuple[float, float]] = field(default_factory=list)  # (K, closed-loop zeta)
    stability_cuts: int = 0  # gain halvings for closed-loop stability

    @property
    def limited_by(self) -> str:
        at = "" if self.margin == 1 else f" at {self.margin:g}x"
        if self.stability_cuts:
            return f"stability{at} (gain halved {self.stability_cuts}x)"
        return f"linear range{at} (cap)" if self.capped else "target"

    @property
    def capped(self) -> bool:
        return abs(self.K) * self.margin >= self.K_cap * (1 - 1e-6)

    def params(self) -> dict:
        p = {"input": "diff" if self.bus2 is not None else "local"}
        if self.bus2 is not None:
            p["bus2"] = int(self.bus2)
        p.update({"K": _sig(self.K), "Tw": self.Tw})
        p.update({k: _sig(v) for k, v in self.comp.T().items()})
        p["p_max_mw"] = self.p_max_mw
        p["why"] = self.why()
        return p

    def why(self) -> str:
        inp = f"f({self.bus})" + (f" - f({self.bus2})" if self.bus2 is not None else "")
        cap = "" if self.limited_by == "target" else f" (gain limited by {self.limited_by})"
        return (f"targets the {self.mode.freq:.3f} Hz {self.kind} mode ({100 * self.mode.zeta:.2f} %, "
                f"gen {self.leaders[0]} vs {self.leaders[1]}); input {inp}; residue angle "
                f"{math.degrees(np.angle(self.residue)):+.0f} deg, compensation "
                f"{self.comp.phi_deg:+.0f} deg in {len(self.comp.stages)} stage(s); damping alone "
                f"{100 * self.zeta_closed:.2f} %{cap}")


def _sig(x: float, n: int = 5) -> float:
    return float(f"{x:.{n}g}")


@dataclass
class DesignResult:
    case: Case
    oc_name: str
    design: str
    modes: list[Mode]
    kinds: list[str]
    dcs: list[DcDesign]
    interaction: dict[str, list[complex]]  # row label -> closed-loop eigenvalue of each mode
    swing_mhz: float
    points: float
    seconds: float
    n_eig: int

    def params(self) -> dict[str, dict]:
        return {d.dc_id: d.params() for d in self.dcs}


def _areas(ol: OpenLoop) -> dict[int, int]:
    ss = ol.engine.ss
    return {int(b): int(a) for b, a in zip(ss.Bus.idx.v, ss.Bus.area.v, strict=True)}


def classify(mode: Mode, areas: dict[int, int]) -> tuple[str, tuple[int, int | None]]:
    """Inter-area when the leading machine and the leading antiphase machine (|shape| >= 0.3)
    lie in different areas; local otherwise."""
    lead = max(mode.shape, key=lambda b: abs(mode.shape[b]))
    anti = [b for b, v in mode.shape.items() if v.real < 0 and abs(v) >= 0.3]
    other = max(anti, key=lambda b: abs(mode.shape[b])) if anti else None
    inter = other is not None and areas.get(lead) != areas.get(other)
    return ("inter-area" if inter else "local"), (lead, other)


def assign(ol: OpenLoop, dc_ids: list[str], modes: list[Mode]) -> list[int]:
    """Mode index (into ``modes``) for each DC, one mode per DC."""
    chi = np.array([[abs(ol.W[:, m.index].conj() @ ol.b[d]) / abs(m.mu) for m in modes]
                    for d in dc_ids])
    r, c = linear_sum_assignment(-np.log(chi + 1e-300))
    out = [0] * len(dc_ids)
    for i, j in zip(r, c, strict=True):
        out[i] = int(j)
    return out


def _tuned_case(case: Case, params: dict[str, dict]) -> Case:
    dcs = [d.model_copy(update={k: v for k, v in params[d.id].items() if k != "why"})
           for d in case.spec.dcs]
    return Case(case.spec.model_copy(update=dict(dcs=dcs)), case.path, network=case.network)


def design_dcs(case: Case | str, oc: str | None = None, design: str = "residue", n_modes: int = 8,
               points: float = 0.05, swing_mhz: float = 20.0, Tw: float = 10.0,
               iterations: int = 3, margin: float = 1.0, log=print) -> DesignResult:
    """Design every DC of ``case`` (see the module docstring). ``margin`` > 1 leaves each DC
    room for its gain times ``margin``: capped at ``K_cap / margin`` and halved until the DC alone
    is stable at ``margin`` times its gain (what :func:`scale_design` then checks at each k)."""
    t0 = time.perf_counter()
    if not margin >= 1:
        raise ConfigError(f"DC design: margin {margin!r} must be >= 1")
    case = case if isinstance(case, Case) else load_case(case)
    if len(case.dc_ids) > n_modes:
        raise ConfigError(f"case {case.case_id}: {len(case.dc_ids)} DCs need at least as many "
                          f"modes (n_modes={n_modes})")
    ocx = case.oc(oc) if oc else case.base_oc
    ibr_bus = {i.id: i.bus for i in case.ibrs}
    site = {d.id: (d.bus1 or ibr_bus[d.ibr]) for d in case.dcs}
    probes = list(dict.fromkeys(list(case.gen_buses) + list(ibr_bus.values())
                                + list(site.values())))
    log(f"open loop: {case.case_id} at {ocx.name}, {len(probes)} frequency probes (ANDES EIG x2)")
    ol = OpenLoop(case, ocx, probes)
    modes = ol.modes(n_modes)
    areas = _areas(ol)
    kinds = [classify(m, areas) for m in modes]
    targets = assign(ol, case.dc_ids, modes)
    f0 = case.spec.f_nominal
    designs: list[DcDesign] = []
    for d, ti in zip(case.dcs, targets, strict=True):
        m = modes[ti]
        kind, leaders = kinds[ti]
        b1 = site[d.id]
        bus2 = None
        if kind == "inter-area":
            cands = [b for b in probes if b != b1 and areas.get(b) != areas.get(b1)]
            bus2 = max(cands, key=lambda b: ol.observability(m, b1, b))
        R = ol.residue(d.id, m, b1, bus2)
        comp = compensate(R, m.mu, Tw)
        jw = 1j * abs(m.mu.imag)
        obs = ol.observability(m, b1, bus2)
        swing = swing_mhz / 1000.0 / f0
        k_cap = (d.p_max_mw / 100.0) / (abs(washout(jw, Tw) * leadlag(jw, comp.stages))
                                       * obs * swing)
        zt = m.zeta + points
        k = gain_for_damping(R, m.mu, comp, Tw, zt, k_max=k_cap / margin)
        dd = DcDesign(d.id, b1, m, kind, leaders, bus2, R, comp, comp.sign * k, k_cap, Tw,
                      d.p_max_mw, zt, margin)
        lam = m.mu + R * (-dd.K * washout(m.mu, Tw) * leadlag(m.mu, comp.stages))
        dd.zeta_pred = damping(lam)
        designs.append(dd)
        log(f"  {d.id}: {m.freq:.3f} Hz {kind}, input f({b1})" + (f"-f({bus2})" if bus2 else "")
            + f", residue {abs(R):.2e} at {math.degrees(np.angle(R)):+.0f} deg, comp "
            f"{comp.phi_deg:+.0f} deg, K {dd.K:.4g} (cap {k_cap:.4g}), first-order damping "
            f"{100 * dd.zeta_pred:.2f} %")
    n_eig = 2
    for it in range(iterations):  # closed-loop correction of each gain, on its own target mode
        cl = ClosedLoop(_tuned_case(case, {x.dc_id: x.params() for x in designs}), ocx)
        todo = False
        for dd, ti in zip(designs, targets, strict=True):  # all modes: close ones stay apart
            dd.zeta_closed = damping(cl.track(modes, [dd.dc_id])[ti])
            dd.history.append((dd.K, dd.zeta_closed))
        n_eig += cl.n_eig
        for dd in designs:
            gained = dd.zeta_closed - dd.mode.zeta
            want = dd.zeta_target - dd.mode.zeta
            if abs(dd.zeta_closed - dd.zeta_target) < 0.002 or gained <= 0:
                continue
            k_new = min(abs(dd.K) * want / gained, dd.K_cap / margin)
            if abs(k_new - abs(dd.K)) / abs(dd.K) > 0.01:
                dd.K, todo = math.copysign(k_new, dd.K), True
        log(f"closed loop, pass {it + 1}: " + ", ".join(
            f"{x.dc_id} {100 * x.zeta_closed:.2f} %" for x in designs))
        if not todo:
            break
    for dd in designs:  # the gain that came closest to the target on the closed loop
        if dd.history:
            dd.K = min(dd.history, key=lambda kz: abs(kz[1] - dd.zeta_target))[0]
    n_eig += _stabilise(case, ocx, designs, log, scale=margin)
    cl = ClosedLoop(_tuned_case(case, {x.dc_id: x.params() for x in designs}), ocx)
    rows = {"no DC": [m.mu for m in modes]}
    for dd, ti in zip(designs, targets, strict=True):
        rows[f"{dd.dc_id} alone"] = cl.track(modes, [dd.dc_id])
        dd.zeta_closed = damping(rows[f"{dd.dc_id} alone"][ti])
    if case.spec.fixed_set:
        rows["fixed set"] = cl.track(modes, list(case.spec.fixed_set))
    rows["all DCs"] = cl.track(modes, case.dc_ids)
    n_eig += cl.n_eig
    return DesignResult(case, ocx.name, design, modes, [k for k, _ in kinds], designs, rows,
                        swing_mhz, points, time.perf_counter() - t0, n_eig)


def _scaled(designs: list[DcDesign], scale: float) -> dict[str, dict]:
    """The DCs' tuning with every gain times ``scale``."""
    return {x.dc_id: {**x.params(), "K": _sig(x.K * scale)} for x in designs}


def _stabilise(case: Case, ocx, designs: list[DcDesign], log, tries: int = 8,
               scale: float = 1.0) -> int:
    """Halve each DC's gain until the DC alone, at ``scale`` times its gain, adds no unstable
    eigenvalue anywhere in the plant (the converter controls included, not only the tracked
    modes); returns the EIG runs made."""
    n = 0
    cl = ClosedLoop(_tuned_case(case, _scaled(designs, scale)), ocx)
    cl.eig([])
    base = cl.last_unstable
    todo = list(designs)
    for _ in range(tries):
        bad = []
        for dd in todo:
            cl.eig([dd.dc_id])
            if cl.last_unstable > base:
                bad.append(dd)
        n += cl.n_eig
        if not bad:
            return n
        for dd in bad:
            dd.K /= 2.0
            dd.stability_cuts += 1
        log("unstable alone, gain halved: " + ", ".join(f"{d.dc_id} K={d.K:.4g}" for d in bad))
        todo = bad
        cl = ClosedLoop(_tuned_case(case, _scaled(designs, scale)), ocx)
    raise ConfigError("DC design: " + ", ".join(d.dc_id for d in todo) + " still destabilise the "
                      f"plant after {tries} gain halvings")


def scale_design(res: DesignResult, ks: list[float], log=print) -> list[DesignResult]:
    """The independently tuned DCs of ``res`` with every gain times each k of ``ks``: one design
    ``<design>-k<k>`` per k, with each DC's damping alone and the interaction rows there.

    At every k each DC must stay inside its linear range (``|k K| <= K_cap``) and stable alone
    (no unstable eigenvalue added to the plant with only that DC on); otherwise ConfigError naming
    each DC, k and bound, before any design is returned (so nothing is written)."""
    if not ks or any(not (k > 0 and math.isfinite(k)) for k in ks):
        raise ConfigError(f"--k {ks!r}: gain factors must be positive numbers")
    bad = [f"{d.dc_id} at k={k:g}: |K| = {abs(k * d.K):.4g} exceeds its linear-range cap "
           f"{d.K_cap:.4g} (a {res.swing_mhz:g} mHz swing of gen {d.leaders[0]} would drive it "
           f"past p_max = {d.p_max_mw:g} MW)"
           for k in ks for d in res.dcs if abs(k * d.K) > d.K_cap * (1 + 1e-6)]
    if bad:
        raise ConfigError("DC design: gain refused: " + "; ".join(bad))
    case = res.case
    ocx = case.oc(res.oc_name)
    idx = {m.index: i for i, m in enumerate(res.modes)}
    out, n_eig = [], 0
    for k in ks:
        t0 = time.perf_counter()
        dcs = [DcDesign(**{**d.__dict__, "K": _sig(d.K * k), "history": [],
                           "margin": d.margin / k}) for d in res.dcs]
        cl = ClosedLoop(_tuned_case(case, {x.dc_id: x.params() for x in dcs}), ocx)
        cl.eig([])
        base = cl.last_unstable
        rows = {"no DC": [m.mu for m in res.modes]}
        for d in dcs:
            rows[f"{d.dc_id} alone"] = cl.track(res.modes, [d.dc_id])
            if cl.last_unstable > base:
                bad.append(f"{d.dc_id} at k={k:g}: K = {d.K:.4g} alone adds "
                           f"{cl.last_unstable - base} unstable eigenvalue(s) to the plant "
                           "(stability bound)")
            d.zeta_closed = damping(rows[f"{d.dc_id} alone"][idx[d.mode.index]])
        if case.spec.fixed_set:
            rows["fixed set"] = cl.track(res.modes, list(case.spec.fixed_set))
        rows["all DCs"] = cl.track(res.modes, case.dc_ids)
        n_eig += cl.n_eig
        log(f"k={k:g}: " + ", ".join(f"{d.dc_id} K={d.K:.4g} {100 * d.zeta_closed:.2f} %"
                                     for d in dcs))
        out.append(DesignResult(case, res.oc_name, f"{res.design}-k{k:g}", res.modes, res.kinds,
                                dcs, rows, res.swing_mhz, res.points,
                                time.perf_counter() - t0, cl.n_eig))
    if bad:
        raise ConfigError("DC design: gain refused: " + "; ".join(bad))
    return out


def write_overlay(res: DesignResult, command: str, report: str | None = None) -> Path:
    """The design's tuning as the case's DC design overlay (what ``--case id@design`` loads)."""
    case = res.case
    if case.path is None:
        raise ConfigError(f"case {case.case_id}: no case file to write a design beside")
    path = design_path(case.path, case.case_id, res.design)
    path.parent.mkdir(parents=True, exist_ok=True)
    head = [f"# DC design `{res.design}` of {case.case_id}: written by `{command}`",
            f"# (residue method at {res.oc_name}; report: {report or f'reports/design/{case.case_id}/README.md'}).",
            "# Do not edit by hand: rerun the command.",
            f"design: {res.design}", "dcs:"]
    body = [f"  {dc}: " + yaml.safe_dump(p, default_flow_style=True, width=10_000,
                                          sort_keys=False).strip()
            for dc, p in res.params().items()]
    path.write_text("\n".join(head + body) + "\n")
    return path
