"""Stage 2: for each failing event, ANDES variants and batch-engine refinements.

ANDES (combination all DCs off; the failures are before switching so the combination does not
matter): tstep 1/30 (default), 1/60; max_iter 50 + honest Newton; fault reactance x3.
On failure: time, the variable with the largest Newton correction.
Batch (all off / all on): h = 1/60, 1/120, 1/240; h = 1/60 with 20 converter fixed-point passes
(default 2); xf x3. Speeds kept: max |w-1|, max rotor-angle spread from COI (integrated).
Writes study.jsonl.   usage: study.py SEED:BUS[,BUS] ...   [--quick]
"""
import json, sys, time
import numpy as np
from tac.grid.case import load_case
from tac.grid.factory import sample_oc
from tac.grid.oc import resolve_oc
from andes_ta import andes_ta
from tac.grid.andes_engine import AndesEngine
from tac.grid.batch.run import BatchPlant, run_events, DEFAULT_H
from tac.grid.fault import Fault
from tac.errors import SimulationError

case = load_case("wecc179")
out = open("study.jsonl", "a")
W_S = 2 * np.pi * 60

def emit(rec):
    out.write(json.dumps(rec) + "\n"); out.flush(); print(json.dumps(rec), flush=True)

def andes_run(eng, f, tag, **cfg):
    ss = eng.ss
    old = {k: getattr(ss.TDS.config, k) for k in cfg}
    for k, v in cfg.items():
        setattr(ss.TDS.config, k, v)
    t0 = time.time()
    rec = dict(engine="andes", variant=tag, fault=f.bus, xf=f.xf, dt=eng.dt, **cfg)
    try:
        ok, S, why = andes_ta(case, eng, f, [0] * 7)
        rec.update(ok=ok, S=S, reason=why)
        if ok:
            t, w = eng.speed_trace()
            rec.update(max_dw=float(np.abs(w - 1).max()), spread=spread(t, w.T, eng.machine_H))
    except SimulationError as exc:
        rec.update(ok=False, S=float("nan"), reason="pre-switch: " + str(exc))
    if not rec["ok"]:
        inc = np.asarray(getattr(ss.TDS, "inc", np.zeros(1))).ravel()
        names = list(ss.dae.x_name) + list(ss.dae.y_name)
        top = np.argsort(-np.abs(inc))[:4] if len(inc) == len(names) else []
        rec["t_fail"] = float(ss.dae.t)
        rec["worst_inc"] = [(names[i], float(inc[i])) for i in top]
        rec["niter_last"] = int(getattr(ss.TDS, "niter", -1))
    rec["wall"] = time.time() - t0
    for k, v in old.items():
        setattr(ss.TDS.config, k, v)
    emit(rec)
    return rec

def spread(t, w, H):
    """max over time of the rotor-angle spread (deg) about the COI, angles integrated from w [ng, T]."""
    coi = (w * H[:, None]).sum(0) / H.sum()
    d = np.concatenate([np.zeros((w.shape[0], 1)),
                        np.cumsum(0.5 * (w[:, 1:] + w[:, :-1] - coi[1:] - coi[:-1]) * np.diff(t), 1)], 1)
    d = np.degrees(d * W_S)
    return float((d.max(0) - d.min(0)).max())

def batch_run(plant, faults, tag, h=DEFAULT_H):
    t0 = time.time()
    rs = run_events(plant, faults, np.array([[0] * 7, [1] * 7]), h=h, keep_speeds=True, raise_pre=False)
    for f, r in zip(faults, rs):
        rec = dict(engine="batch", variant=tag, fault=f.bus, xf=f.xf, h=h, iters=plant.model.ibr_iters,
                   ok=r.ok.tolist(), S=r.S.tolist(), reason=r.reasons, y02_max=float(np.abs(r.y02).max()),
                   wall=time.time() - t0)
        if "speed" in r.info:
            t, w = r.info["t_speed"], r.info["speed"]  # [K, T, ng]
            rec["max_dw"] = [float(np.abs(w[k] - 1).max()) for k in range(2)]
            rec["spread"] = [spread(t, w[k].T, plant.model.H) for k in range(2)]
            fn = tag.replace('/', '_').replace('*', 'x'); np.savez_compressed(f'speeds_{plant.oc.name}_{f.bus}_{fn}.npz', t=t, w=w)
        emit(rec)

quick = "--quick" in sys.argv
for arg in [a for a in sys.argv[1:] if not a.startswith("--")]:
    s, bl = arg.split(":")
    buses = [int(b) for b in bl.split(",")]
    oc = sample_oc(case, int(s)) if s.isdigit() else resolve_oc(case, s)
    emit(dict(engine="oc", oc=oc.to_dict(), buses=buses))
    # ---- batch first (cheap, diagnostic) ----
    plant = BatchPlant.build(case, oc) if "--andes-only" not in sys.argv else None
    F = [Fault.for_case(case, b) for b in buses]
    if plant is None:
        eng = AndesEngine(case, oc)
        for f in F:
            andes_run(eng, f, "default")
            andes_run(eng, f, "maxiter50_honest", max_iter=50, honest=1)
            andes_run(eng, Fault(f.bus, f.t_fault, f.t_clear, f.xf * 3), "xf*3")
        del eng
        e2 = AndesEngine(case, oc, dt=1 / 60)
        for f in F:
            andes_run(e2, f, "dt=1/60")
        del e2
        continue
    batch_run(plant, F, "h")
    batch_run(plant, F, "h/4", DEFAULT_H / 4)
    plant.model.ibr_iters = 20
    batch_run(plant, F, "iters20")
    plant.model.ibr_iters = 2
    batch_run(plant, [Fault(f.bus, f.t_fault, f.t_clear, f.xf * 3) for f in F], "xf*3")
    # ---- ANDES ----
    eng = plant.andes  # dt = 1/30
    for f in F:
        andes_run(eng, f, "default")
        andes_run(eng, f, "maxiter50_honest", max_iter=50, honest=1)
        andes_run(eng, Fault(f.bus, f.t_fault, f.t_clear, f.xf * 3), "xf*3")
    for dt in [1 / 60]:
        e2 = AndesEngine(case, oc, dt=dt)
        for f in F:
            andes_run(e2, f, f"dt=1/{round(1/dt)}")
        del e2
