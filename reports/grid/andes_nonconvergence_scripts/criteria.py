"""Stage 3: ANDES's 'Violated stability criteria' stops (rotor-angle spread max-min > 180 deg,
absolute, [TDS].ddelta_limit). For each (OC, fault): the pre-fault spread of GENROU delta, then
ANDES with criteria = 0 to 20 s (all DCs off / all on): converged? S, speeds, spread vs time;
batch engine (h = 1/60) on the same event for comparison.  usage: criteria.py SEED|OCn:BUS[,BUS] ...
"""
import json, sys, time
import numpy as np
from tac.grid.case import load_case
from tac.grid.factory import sample_oc
from tac.grid.oc import resolve_oc
from andes_ta import andes_ta
from tac.grid.batch.run import BatchPlant, run_events
from tac.grid.fault import Fault
from tac.errors import SimulationError

case = load_case("wecc179")
out = open("criteria.jsonl", "a")
def emit(rec):
    out.write(json.dumps(rec) + "\n"); out.flush(); print(json.dumps(rec), flush=True)
for arg in sys.argv[1:]:
    s, bl = arg.split(":")
    oc = sample_oc(case, int(s)) if s.isdigit() else resolve_oc(case, s)
    plant = BatchPlant.build(case, oc)
    eng = plant.andes
    ss = eng.ss
    eng.reset()
    dA = ss.dae.x[ss.GENROU.delta.a]
    d0 = float(np.degrees(dA.max() - dA.min()))
    emit(dict(oc=oc.name, delta0_spread_deg=d0, gen_max=int(ss.GENROU.bus.v[int(np.argmax(dA))]),
              gen_min=int(ss.GENROU.bus.v[int(np.argmin(dA))])))
    buses = [int(b) for b in bl.split(",")]
    rb = run_events(plant, [Fault.for_case(case, b) for b in buses], np.array([[0] * 7, [1] * 7]),
                    raise_pre=False, keep_speeds=True)
    batch_dw = {}
    for b, r in zip(buses, rb):
        for k in range(2):
            wk = r.info["speed"][k]  # [T, ng]
            g = int(np.argmax(np.abs(wk - 1).max(0)))
            batch_dw[(b, k)] = (float(np.abs(wk - 1).max()), int(plant.andes.machine_buses[g]))
    for b, r in zip(buses, rb):
        for k in range(2):
            for crit in (1, 0):
                ss.TDS.config.ddelta_limit = 180 if crit else 1e9  # ANDES 2.0.0 ignores config.criteria
                t0 = time.time()
                rec = dict(oc=oc.name, fault=b, combo=k, criteria=crit, S_batch=float(r.S[k]))
                try:
                    ok, S, why = andes_ta(case, eng, Fault.for_case(case, b), [k] * 7)
                    rec.update(ok=ok, S=S, reason=why)
                except SimulationError as exc:
                    rec.update(ok=False, S=None, reason="pre-switch: " + str(exc))
                ts = ss.dae.ts
                X = np.asarray(ts.x, float)[:, ss.GENROU.delta.a]
                sp = np.degrees(X.max(1) - X.min(1))
                w = np.asarray(ts.x, float)[:, ss.GENROU.omega.a]
                g = int(np.argmax(np.abs(w - 1).max(0)))
                rec.update(gen_max_dw=int(ss.GENROU.bus.v[g]), batch_max_dw=batch_dw[(b, k)],
                           t_stop=float(ss.dae.t), spread_max=float(sp.max()),
                           spread_swing=float(sp.max() - d0), max_dw=float(np.abs(w - 1).max()),
                           wall=time.time() - t0)
                if rec.get("S") is not None and rec["ok"]:
                    rec["S_rel_err"] = (rec["S_batch"] - rec["S"]) / rec["S"]
                emit(rec)
    ss.TDS.config.ddelta_limit = 180
