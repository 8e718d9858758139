"""Stage 1: reproduce ANDES non-convergence on the reported events (sampled OCs 9137, 9138).

ANDES (default: tstep 1/30 s, trapezoid, shrinkt) combination all DCs off [and all on],
with the ANDES log captured; the batch engine (h = 1/60 s) on the same events, all off + all on.
Writes repro.jsonl.
"""
import json, logging, sys, time
import numpy as np
from tac.grid.case import load_case
from tac.grid.factory import sample_oc
from tac.grid.algorithm1 import total_action_batch
from tac.grid.andes_engine import AndesEngine
from tac.grid.batch.run import BatchPlant, run_events
from tac.grid.fault import Fault
from tac.errors import SimulationError

class Cap(logging.Handler):
    def __init__(self):
        super().__init__(logging.WARNING); self.lines = []
    def emit(self, rec): self.lines.append(f"{rec.levelname}: {rec.getMessage()}")

EVENTS = {9137: [138, 85], 9138: [13, 160, 85]}
case = load_case("wecc179")
out = open(sys.argv[1] if len(sys.argv) > 1 else "repro.jsonl", "a")
for seed, fl in EVENTS.items():
    oc = sample_oc(case, seed)
    print(seed, oc, flush=True)
    eng = AndesEngine(case, oc)
    for b in fl:
        f = Fault.for_case(case, b)
        for c in ([0] * 7, [1] * 7):
            cap = Cap(); lg = logging.getLogger("andes"); lg.addHandler(cap)
            t0 = time.time()
            try:
                r = total_action_batch(case, oc, f, combos=np.array([c]), engine=eng)
                ok, S, why = bool(r.ok[0]), float(r.S[0]), r.reasons[0]
            except SimulationError as exc:
                ok, S, why = False, float("nan"), "pre-switch: " + str(exc)
            lg.removeHandler(cap)
            rec = dict(engine="andes", seed=seed, oc=oc.to_dict(), fault=b, xf=f.xf, combo=c[0], ok=ok, S=S,
                       reason=why, t_end=float(eng.t), andes_log=cap.lines[-8:], wall=time.time() - t0)
            out.write(json.dumps(rec) + "\n"); out.flush()
            print(json.dumps(rec), flush=True)
            if why.startswith("pre-switch"):
                break  # combination-independent
    plant = BatchPlant.build(case, oc)
    t0 = time.time()
    rs = run_events(plant, [Fault.for_case(case, b) for b in fl], np.array([[0] * 7, [1] * 7]), raise_pre=False)
    for b, r in zip(fl, rs):
        for k in range(2):
            rec = dict(engine="batch", seed=seed, fault=b, combo=k, ok=bool(r.ok[k]), S=float(r.S[k]),
                       reason=r.reasons[k], wall=(time.time() - t0))
            out.write(json.dumps(rec) + "\n"); out.flush()
            print(json.dumps(rec), flush=True)
