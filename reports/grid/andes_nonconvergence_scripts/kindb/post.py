import numpy as np, math, torch
from tac.grid.case import load_case
from tac.grid.factory import sample_oc
from tac.grid.batch.run import BatchPlant
from tac.grid.fault import Fault
case = load_case("wecc179"); oc = sample_oc(case, 9138)
plant = BatchPlant.build(case, oc); m = plant.model; pd = m.pd; ss = plant.andes.ss; eng = plant.andes
bidx = pd.bus_idx
eng.reset(); ss.TDS.config.ddelta_limit = 1e9
eng.schedule_fault(Fault.for_case(case, 13))
eng.advance_to(2.6)
ts = ss.dae.ts; tA = np.asarray(ts.t); yA = np.asarray(ts.y)
va = ss.Bus.v.a; aa = ss.Bus.a.a
g14 = list(ss.GENROU.bus.v).index(14)
for t in (2.0, 2.0318, 2.05, 2.0501, 2.0818, 2.15, 2.3, 2.6):
    i = int(np.argmin(np.abs(tA - t)))
    V = yA[i, va] * np.exp(1j * yA[i, aa])
    Y = pd.Y.copy()
    on = 2.0 < tA[i] < 2.05 or (abs(tA[i]-2.05)<1e-9 and i>0 and tA[i-1] < 2.05 and False)
    I = Y @ V
    Y2 = Y.copy(); Y2[bidx.index(13), bidx.index(13)] += 1/(0.003j); I2 = Y2 @ V
    # buses with no devices (pure junctions): KCL residual should be 0
    devbus = set()
    for name, mdl in ss.models.items():
        if name in ("Bus", "Line", "Fault", "BusFreq", "Shunt", "PQ") or not mdl.n or not hasattr(mdl, "bus"): continue
        devbus |= {int(b) for b in mdl.bus.v}
    junc = [b for b in bidx if b not in devbus]
    r = np.array([abs(I[bidx.index(b)]) for b in junc]); r2 = np.array([abs(I2[bidx.index(b)]) for b in junc])
    low = [(b, round(float(yA[i, va[bidx.index(b)]]), 4)) for b in bidx if yA[i, va[bidx.index(b)]] < 0.05]
    print(f"t={tA[i]:.4f}: junction-bus KCL max residual (no fault) {r.max():.3g} at {junc[int(r.argmax())]}, (with fault) {r2.max():.3g} at {junc[int(r2.argmax())]}; buses |v|<0.05: {low}; gen14 te {yA[i, ss.GENROU.te.a[g14]]:.3f} Pe {yA[i, ss.GENROU.Pe.a[g14]]:.3f} v14 {yA[i, va[bidx.index(14)]]:.4f}")
