"""ANDES, DCs off, to t=2.2: buses at |v| < 0.02 during the fault (t=2.04) and after clearing
(t=2.1, no fault on). Kind-B events of share2.jsonl plus 'ok' controls on the same faults."""
import json, time
import numpy as np
from tac.grid.case import load_case
from tac.grid.oc import resolve_oc
from tac.grid.andes_engine import AndesEngine
from tac.grid.fault import Fault
case = load_case("wecc179")
rows = [json.loads(l) for l in open("reports/grid/andes_nonconvergence_scripts/share2.jsonl")]
def kind(r):
    if r["ok"]: return "ok"
    return "B" if "stability" in (r["reason"] + " ".join(map(str, r.get("andes", [])))).lower() or (r["t_stop"] > 2.06) else "A"
ev = [(r["oc"], r["fault"], kind(r)) for r in rows if r["fault"] in (13, 85, 138, 160)]
sel = [e for e in ev if e[2] == "B"] + [e for e in ev if e[2] == "ok"][:10]
by_oc = {}
for e in sel: by_oc.setdefault(e[0], []).append(e)
out = open("screen.jsonl", "w")
for ocn, es in by_oc.items():
    eng = AndesEngine(case, resolve_oc(case, ocn)); ss = eng.ss
    va = np.asarray(ss.Bus.v.a); bus = [int(b) for b in ss.Bus.idx.v]
    for _, fb, k in es:
        eng.reset(); ss.TDS.config.ddelta_limit = 1e9
        eng.schedule_fault(Fault.for_case(case, fb))
        err = ""
        try: eng.advance_to(2.2)
        except Exception as exc: err = str(exc)
        tA = np.asarray(ss.dae.ts.t); yA = np.asarray(ss.dae.ts.y)
        rec = dict(oc=ocn, fault=fb, kind=k, err=err)
        for tt in (2.04, 2.1):
            i = int(np.argmin(np.abs(tA - tt)))
            if abs(tA[i] - tt) < 0.02:
                v = yA[i, va]
                rec[f"low@{tt}"] = [(bus[j], round(float(v[j]), 3)) for j in np.flatnonzero(np.abs(v) < 0.02)]
        print(json.dumps(rec), flush=True); out.write(json.dumps(rec) + "\n"); out.flush()
