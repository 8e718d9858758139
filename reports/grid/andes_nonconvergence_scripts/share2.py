"""Share of (OC, fault) events on WECC-179 where ANDES fails: 13 named OCs x 11 paper faults.

Phase "andes": ANDES (tstep 1/30 s), combination all DCs off, integrated to T_END (argv, 6 s:
past fault, clearing, switching at 2.55 s and the first swing); failure time and ANDES's message.
Phase "batch": the batch engine (h = 1/60 s), all off + all on, full 20 s, with max |w-1| and the
max rotor-angle spread about the COI (angles integrated from the recorded speeds).
Resumable: one JSON line per (engine, OC, fault, combo) in share2.jsonl.
usage: share2.py andes|batch [T_END]
"""
import json, logging, sys, time
from pathlib import Path
import numpy as np
from tac.grid.case import load_case
from andes_ta import andes_ta
from tac.grid.andes_engine import AndesEngine
from tac.grid.batch.run import BatchPlant, run_events
from tac.grid.fault import Fault
from tac.errors import SimulationError

class Cap(logging.Handler):
    def __init__(self):
        super().__init__(logging.WARNING); self.lines = []
    def emit(self, rec): self.lines.append(rec.getMessage())

W_S = 2 * np.pi * 60
def spread(t, w, H):  # w [ng, T]
    coi = (w * H[:, None]).sum(0) / H.sum()
    d = np.concatenate([np.zeros((w.shape[0], 1)),
                        np.cumsum(0.5 * (w[:, 1:] + w[:, :-1] - coi[1:] - coi[:-1]) * np.diff(t), 1)], 1)
    d = np.degrees(d * W_S)
    sp = d.max(0) - d.min(0)
    return float(sp.max()), float(t[int(np.argmax(sp > 180))]) if (sp > 180).any() else None

phase = sys.argv[1]
t_end = float(sys.argv[2]) if len(sys.argv) > 2 else 6.0
out = Path("share2.jsonl")
case = load_case("wecc179")
faults = case.fault_buses
done = set()
if out.exists():
    for line in out.read_text().splitlines():
        r = json.loads(line)
        done.add((r["engine"], r["oc"], r["fault"]))
def emit(r):
    with out.open("a") as f:
        f.write(json.dumps(r) + "\n")
t00 = time.time()
for oc in case.operating_conditions():
    if phase == "andes":
        todo = [b for b in faults if ("andes", oc.name, b) not in done]
        if not todo:
            continue
        eng = AndesEngine(case, oc)
        eng.reset()
        dA = eng.ss.dae.x[eng.ss.GENROU.delta.a]
        d0 = float(np.degrees(dA.max() - dA.min()))
        for b in todo:
            t0 = time.time()
            cap = Cap(); lg = logging.getLogger("andes"); lg.addHandler(cap)
            try:
                ok, _, why = andes_ta(case, eng, Fault.for_case(case, b), [0] * 7, t_end=t_end)
            except SimulationError as exc:
                ok, why = False, "pre-switch: " + str(exc)
            lg.removeHandler(cap)
            emit(dict(engine="andes", oc=oc.name, fault=b, ok=ok, reason=why, t_end=t_end,
                      t_stop=float(eng.t), andes=[l for l in cap.lines if "terminated" not in l][-2:],
                      delta0_spread_deg=d0, wall=time.time() - t0))
            print(f"{time.time()-t00:7.0f}s andes {oc.name} f{b} ok={ok} t={eng.t:.4f} {why} {cap.lines[-2:]}", flush=True)
        del eng
    else:
        if all(("batch", oc.name, b) in done for b in faults):
            continue
        t0 = time.time()
        plant = BatchPlant.build(case, oc)
        rs = run_events(plant, [Fault.for_case(case, b) for b in faults], np.array([[0] * 7, [1] * 7]),
                        raise_pre=False, keep_speeds=True)
        for b, r in zip(faults, rs):
            rec = dict(engine="batch", oc=oc.name, fault=b, ok=r.ok.tolist(), S=r.S.tolist(), reason=r.reasons)
            if "speed" in r.info:
                t, w = r.info["t_speed"], r.info["speed"]
                rec["max_dw"] = [float(np.abs(w[k] - 1).max()) for k in range(2)]
                rec["spread"] = [spread(t, w[k].T, plant.model.H) for k in range(2)]
            emit(rec)
        print(f"{time.time()-t00:7.0f}s batch {oc.name} done ({time.time()-t0:.0f}s)", flush=True)
print("DONE", flush=True)
