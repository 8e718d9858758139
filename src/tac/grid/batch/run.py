"""Algorithm 1 on the batch engine: every (fault, combination) of one OC in one integration.

The samples of one fault share their trajectory until the switching instant, so the pre-switch
part is integrated once per fault and then fanned out to the 2^n_c combinations.
"""

from __future__ import annotations

import contextlib
import math
import os
import time
from collections.abc import Sequence
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np
import torch

from tac.combos import all_combos
from tac.energy import W_S_60HZ
from tac.errors import ConfigError, SimulationError
from tac.grid.batch.blocks import Cx
from tac.grid.batch.integrate import Stepper
from tac.grid.batch.model import BatchModel
from tac.grid.batch.plantdata import extract, prune_bus_freq
from tac.grid.engine import BatchResult
from tac.grid.fault import Fault
from tac.grid.features import (
    FEATURES,
    pre_fault_features,
    record_until,
    y02_from_angles,
)
from tac.grid.oc import OperatingCondition, resolve_oc

DEFAULT_H = 1.0 / 60.0  # see tac.grid.batch.integrate for the choice


def pick_device(device: str | None = None) -> str:
    if device in (None, "auto"):
        return "cuda" if torch.cuda.is_available() else "cpu"
    if device.startswith("cuda") and not torch.cuda.is_available():
        raise ConfigError(f"batch engine: device {device!r} requested but CUDA is not available")
    return device


_CACHE: dict | None = None  # see plant_cache


@contextmanager
def plant_cache():
    """Within: :meth:`BatchPlant.build` hands out the plant it already built for the same case,
    OC, device and measurements, instead of loading ANDES again (~7 s for WECC-179). For
    campaigns that build many plant engines in one process, one after the other (the engines
    share the model; a fault sets its impedance in the model when it starts)."""
    global _CACHE
    outer = _CACHE
    _CACHE = {} if outer is None else outer
    try:
        yield
    finally:
        _CACHE = outer


@dataclass
class BatchPlant:
    """One (case, OC) ready for batched integration."""

    case: object
    oc: OperatingCondition
    model: BatchModel
    y01: np.ndarray
    andes: object  # the initialised ANDES engine the data came from
    build_s: float

    @classmethod
    def build(cls, case, oc=None, device: str | None = None, andes_engine=None,
              all_measurements: bool = False) -> BatchPlant:
        """``all_measurements``: keep every frequency measurement of the ANDES plant (the
        steppable engine's PMUs); by default only what Total Action runs read (the generator
        and reference buses for y02, and the DC / PSS inputs)."""
        from tac.grid.andes_engine import AndesEngine
        from tac.grid.case import Case, load_case

        t0 = time.time()
        if not isinstance(case, Case):
            case = load_case(case)
        oc = resolve_oc(case, oc)
        key = (case.hash, repr(oc), str(device), all_measurements)
        if _CACHE is not None and andes_engine is None and key in _CACHE:
            return _CACHE[key]
        eng = andes_engine or AndesEngine(case, oc)
        eng.reset()
        y01 = pre_fault_features(case, eng)
        pd = extract(eng.ss, case.spec.f_nominal)
        if not all_measurements:
            pd = prune_bus_freq(pd, list(case.gen_buses) + [case.reference_bus])
        model = BatchModel(pd, device=pick_device(device))
        plant = cls(case, oc, model, y01, eng, time.time() - t0)
        if _CACHE is not None and andes_engine is None:
            _CACHE[key] = plant
        return plant

    def bf_index(self, bus: int) -> int:
        buses = self.model.pd.dev["BusFreq"].link["bus"]
        uid = self.model.pd.bus_uid(bus)
        hit = np.flatnonzero(buses == uid)
        if not len(hit):
            raise ConfigError(f"batch engine: no frequency measurement at bus {bus}")
        return int(hit[0])


def default_jit(B: int, device: str = "cpu") -> str:
    """``TAC_BATCH_JIT`` (eager | compile) if set, else compile for large batches on CPU (on a
    GPU, large batches already amortise the launches, and Inductor would need Triton)."""
    env = os.environ.get("TAC_BATCH_JIT")
    if env:
        if env not in ("eager", "compile"):
            raise ConfigError(f"TAC_BATCH_JIT={env!r}: use eager or compile")
        return env
    return "compile" if B >= COMPILE_MIN_BATCH and str(device) == "cpu" else "eager"


COMPILE_MIN_BATCH = 256


def _segments(t0: float, t1: float, h: float) -> tuple[int, float]:
    n = max(1, math.ceil((t1 - t0) / h - 1e-9))
    return n, (t1 - t0) / n


def run_events(
    plant: BatchPlant,
    faults: Sequence[Fault | int],
    combos: np.ndarray | None = None,
    t_switch: float | None = None,
    t_end: float | None = None,
    h: float = DEFAULT_H,
    keep_traces: bool = False,
    trace_dt: float = 0.05,
    keep_speeds: bool = False,
    progress=None,
    raise_pre: bool = True,
    jit: str | None = None,
    pre_combo: np.ndarray | None = None,
) -> list[BatchResult]:
    """Total Action of every combination for each fault of ``faults`` at the plant's OC.

    Returns one :class:`BatchResult` per fault (the same record the ANDES path returns). A fault
    whose trajectory diverges before switching has no valid features: SimulationError, or with
    ``raise_pre=False`` a result with ``info["error"]`` and every combination failed.
    ``jit``: how the fanned-out batch steps (:class:`Stepper`; default :func:`default_jit`).
    ``pre_combo``: the on/off vector in service from t = 0 until ``t_switch`` (default: every DC
    off), e.g. a fixed set deployed before the fault; y02 is then read with those DCs acting."""
    case, m = plant.case, plant.model
    sp = case.spec
    t_switch = sp.t_switch if t_switch is None else t_switch
    t_end = sp.t_end if t_end is None else t_end
    n_c = len(case.dc_ids)
    combos = all_combos(n_c) if combos is None else np.asarray(combos, np.uint8).reshape(-1, n_c)
    dc_pos = _dc_positions(plant)
    K = len(combos)
    wall = time.time()
    dev, dt = m.device, m.dtype
    keep = keep_traces or keep_speeds
    pre = pre_switch(plant, faults, t_switch, h, pre_combo=pre_combo, keep=keep, t_end=t_end)
    faults, st, S, E_prev, y02 = pre.faults, pre.st, pre.S, pre.E_prev, pre.y02
    ang_t, ang, (tr_t, tr_E, tr_w) = pre.ang_t, pre.ang, pre.trace
    nf, t_clear = len(faults), faults[0].t_clear
    H, w_s = _energy_weights(plant)
    pre_bad = st.bad.clone()
    # --- stage 2: fan out to the combinations ---
    B = nf * K
    st2 = Stepper(m, B, h, jit=jit or default_jit(B, str(dev)))
    rep = lambda a: a.repeat_interleave(K, dim=-1)  # noqa: E731  (sample = fault * K + combo)
    st2.x, st2.a_ref, st2.t = [rep(a) for a in st.x], rep(st.a_ref), st.t
    if st.v_guess is not None:
        st2.v_guess = Cx(rep(st.v_guess.re), rep(st.v_guess.im))
    st2.bad, st2.bad_t = rep(st.bad), rep(st.bad_t)
    qc = torch.as_tensor(combos[:, dc_pos].T, dtype=dt, device=dev)  # [n_dc, K]
    st2.q = qc.repeat(1, nf)
    S2 = rep(S)
    E2 = rep(E_prev)
    tr2 = ([st2.t], [E2], [_omega(m, st2.x)])
    S2, _ = _advance(st2, t_end, h, S=S2, E_prev=E2, H=H, w_s=w_s, rec=tr2 if keep else None,
                     progress=progress)
    wall = time.time() - wall
    S2 = S2.cpu().numpy().reshape(nf, K)
    bad = st2.bad.cpu().numpy().reshape(nf, K)
    bad_t = st2.bad_t.cpu().numpy().reshape(nf, K)
    out = []
    t_pre = np.array(tr_t)
    t_post = np.array(tr2[0])
    for i, f in enumerate(faults):
        if pre_bad[i]:
            why = (f"batch engine: case {case.case_id}, OC {plant.oc.name}, fault bus {f.bus}: "
                   f"diverged before switching (t={float(st.bad_t[i]):.3f})")
            if raise_pre:
                raise SimulationError(why)
            out.append(BatchResult(combos=combos, S=np.full(K, np.nan), ok=np.zeros(K, bool),
                                   reasons=[why] * K, y01=plant.y01.copy(), y02=y02[i],
                                   info={"error": why}))
            continue
        ok = ~bad[i]
        reasons = ["" if o else f"diverged (|w-1| > 0.1 or non-finite) at t={bt:.3f}"
                   for o, bt in zip(ok, bad_t[i], strict=True)]
        res = BatchResult(
            combos=combos, S=np.where(ok, S2[i], np.nan), ok=ok, reasons=reasons,
            y01=plant.y01.copy(), y02=y02[i], wall_s=wall / nf,
            angles=(ang_t, ang[:, :-1, i], ang[:, -1, i]),
            info={"oc": plant.oc.to_dict(), "fault": f.to_dict(), "engine": "batch",
                  "h": h, "device": str(dev), "jit": st2.jit, **plant.andes.oc_report()},
        )
        if keep_traces or keep_speeds:
            t_all = np.concatenate([t_pre, t_post[1:]])
            E_pre = torch.stack(tr_E, 1)[i].cpu().numpy()  # [T1]
            E_post = torch.stack(tr2[1], 1).reshape(nf, K, -1)[i].cpu().numpy()  # [K, T2]
            E_all = np.concatenate([np.repeat(E_pre[None], K, 0), E_post[:, 1:]], axis=1)
            if keep_traces:
                res.t_grid = np.arange(t_clear, t_end + 1e-9, trace_dt)
                res.E = np.stack([np.interp(res.t_grid, t_all, e) for e in E_all])
            if keep_speeds:
                w_pre = torch.stack(tr_w, 0)[:, :, i].cpu().numpy()  # [T1, ng]
                w_post = torch.stack(tr2[2], 0)  # [T2, ng, B]
                w_post = w_post.reshape(len(t_post), -1, nf, K)[:, :, i].permute(2, 0, 1).cpu().numpy()
                res.info["t_speed"] = t_all
                res.info["speed"] = np.concatenate(
                    [np.repeat(w_pre[None], K, 0), w_post[:, 1:]], axis=1)
        out.append(res)
    return out


@dataclass
class PreSwitch:
    """The trajectories of a batch of faults (one sample each) up to the switching instant."""

    faults: list[Fault]
    st: Stepper  # at t_switch
    S: torch.Tensor  # [nf] Total Action from clearing to t_switch
    E_prev: torch.Tensor  # [nf] oscillation energy at t_switch
    y02: np.ndarray  # [nf, n_g] (NaN where t_switch comes before the feature's span ends)
    ang_t: np.ndarray  # [n_t] the y02 recording's instants
    ang: np.ndarray  # [n_t, n_g + 1, nf] generator and reference bus angles
    trace: tuple  # (t, E, omega) lists, recorded when ``keep``


def pre_switch(plant: BatchPlant, faults: Sequence[Fault | int], t_switch: float | None = None,
               h: float = DEFAULT_H, pre_combo: np.ndarray | None = None, keep: bool = False,
               t_end: float | None = None) -> PreSwitch:
    """Stage 1 of :func:`run_events`: every fault of ``faults`` (one sample each, sharing
    t_fault / t_clear) from the equilibrium to ``t_switch``, with ``pre_combo`` in service (default
    every DC off); the Total Action from clearing on and y02 are read on the way."""
    case, m = plant.case, plant.model
    sp = case.spec
    t_switch = sp.t_switch if t_switch is None else t_switch
    faults = [Fault.for_case(case, f) if isinstance(f, int) else f.resolved(case) for f in faults]
    if not faults:
        raise ConfigError("run_events: no faults")
    tf = {(f.t_fault, f.t_clear) for f in faults}
    if len(tf) != 1:
        raise ConfigError(f"run_events: faults of one batch share t_fault/t_clear (got {tf})")
    t_fault, t_clear = tf.pop()
    t_last = t_switch if t_end is None else t_end
    if not (0 < t_fault < t_clear <= t_switch and (t_end is None or t_switch < t_end)):
        raise ConfigError(f"run_events: need 0 < t_fault < t_clear <= t_switch < t_end "
                          f"({t_fault}, {t_clear}, {t_switch}, {t_last})")
    rows = []
    for f in faults:
        if f.bus not in m.fault_buses:
            raise ConfigError(f"run_events: bus {f.bus} has no fault device (fault buses: "
                              f"{m.fault_buses})")
        rows.append(m.fault_buses.index(f.bus))
    y_of = {}
    for f in faults:  # the fault reactance of this schedule (may differ from the case default)
        y_of[f.bus] = 1.0 / complex(f.rf, f.xf)
    nf = len(faults)
    dev, dt = m.device, m.dtype
    H, w_s = _energy_weights(plant)
    gen_bf = [plant.bf_index(b) for b in case.gen_buses]
    ref_bf = plant.bf_index(case.reference_bus)
    st = Stepper(m, nf, h)
    if pre_combo is not None:
        n_c = len(case.dc_ids)
        pre = np.asarray(pre_combo, np.uint8).reshape(n_c)
        st.q = torch.as_tensor(pre[_dc_positions(plant)], dtype=dt, device=dev)[:, None].repeat(
            1, nf)
    k = torch.as_tensor(rows, device=dev)
    yf = torch.as_tensor([y_of[f.bus] for f in faults], dtype=m.cdtype, device=dev)
    saved_y = m.fault_yk.clone()
    m.fault_yk[k] = yf
    try:
        _advance(st, t_fault, h)
        st.set_fault(k)
        _advance(st, t_clear, h)
        st.set_fault(None)
    finally:
        m.fault_yk.copy_(saved_y)
    # y02: the generator and reference bus angles from the breaker's opening on
    # (tac.grid.features), read after each step until the feature's span is covered
    t_rec = record_until(FEATURES, t_clear, sp.f_nominal, extra_reports=1)
    ang_t, ang = [st.t], [st.bus_angles()[[*gen_bf, ref_bf]]]

    def read_angles(s: Stepper) -> None:
        if s.t <= t_rec + 1e-9:
            ang_t.append(s.t)
            ang.append(s.bus_angles()[[*gen_bf, ref_bf]])

    E_prev = _energy(st.x, m, H, w_s)
    S = torch.zeros(nf, dtype=dt, device=dev)
    tr_t, tr_E, tr_w = [st.t], [E_prev], [_omega(m, st.x)]
    S, E_prev = _advance(st, t_switch, h, S=S, E_prev=E_prev, H=H, w_s=w_s,
                         rec=(tr_t, tr_E, tr_w) if keep else None, on_step=read_angles)
    ang_t = np.array(ang_t)
    ang = torch.stack(ang).cpu().numpy()  # [n_t, n_g + 1, nf]
    y02 = np.full((nf, len(gen_bf)), np.nan)
    for i in range(nf):  # NaN when switching comes before the span's end (no y02)
        with contextlib.suppress(ValueError):
            y02[i] = y02_from_angles(FEATURES, t_clear, sp.f_nominal, ang_t,
                                     ang[:, :-1, i], ang[:, -1, i])
    return PreSwitch(faults, st, S, E_prev, y02, ang_t, ang, (tr_t, tr_E, tr_w))


def _energy_weights(plant: BatchPlant):
    m = plant.model
    H = torch.as_tensor(m.H, dtype=m.dtype, device=m.device)[:, None]
    f_n = plant.case.spec.f_nominal
    return H, (2 * math.pi * f_n if f_n else W_S_60HZ)


def _dc_positions(plant: BatchPlant) -> list[int]:
    """Column of each IBRDC device (model order) in the case's combination vectors."""
    idx = list(plant.model.pd.dev["IBRDC"].link["_idx"])
    ids = list(plant.case.dc_ids)
    try:
        return [ids.index(i) for i in idx]
    except ValueError as exc:
        raise ConfigError(f"batch engine: IBRDC devices {idx} do not match the case DCs {ids}") from exc


def _omega(m: BatchModel, x):
    return x[m.pos_of[("GENROU", "omega")]]  # [ng, B]


def _energy(x, m, H, w_s):
    w = _omega(m, x)
    coi = (w * H).sum(0, keepdim=True) / H.sum()
    return (H * w_s * (w - coi) ** 2).sum(0)  # [B]


def _advance(st: Stepper, t1: float, h: float, S=None, E_prev=None, H=None, w_s=None, rec=None,
             progress=None, on_step=None):
    n, hh = _segments(st.t, t1, h)
    st.h = hh
    for i in range(n):
        st.step()
        if on_step is not None:
            on_step(st)
        if S is not None:
            E = _energy(st.x, st.m, H, w_s)
            S = S + 0.5 * hh * (E + E_prev)
            E_prev = E
            if rec is not None and (i % max(1, round(1 / 30 / hh)) == 0 or i == n - 1):
                rec[0].append(st.t)
                rec[1].append(E)
                rec[2].append(_omega(st.m, st.x))
        if progress is not None:
            progress(st.t)
    st.t = t1
    return S, E_prev
