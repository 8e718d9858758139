"""Batch engine with buses 20 and 25 grounded during the fault (what ANDES's fault-on solution
amounts to), vs the plain batch and ANDES, fault 13 at rand9138."""
import math, copy, pickle, time
import numpy as np, torch
from tac.grid.case import load_case
from tac.grid.factory import sample_oc
from tac.grid.batch.run import BatchPlant
from tac.grid.batch.model import BatchModel
from tac.grid.batch.integrate import Stepper
from tac.grid.batch.devices.base import Ctx
from tac.grid.batch.blocks import Cx
from tac.grid.fault import Fault
T_END = 3.2
case = load_case("wecc179"); oc = sample_oc(case, 9138)
plant = BatchPlant.build(case, oc); m = plant.model; pd = m.pd; ss = plant.andes.ss; eng = plant.andes
fault = Fault.for_case(case, 13)
pd2 = copy.copy(pd); pd2.Y = pd.Y.copy()
for b in (20, 25):
    u = pd.bus_uid(b); pd2.Y[u, u] += -1e5j
m2 = BatchModel(pd2)
assert m2.keys == m.keys
gen_buses = [int(pd.bus_idx[u]) for u in pd.dev["GENROU"].link["bus"]]
g14 = gen_buses.index(14)
bf_bus = [int(pd.bus_idx[u]) for u in pd.dev["BusFreq"].link["bus"]]
def run(ground, h=1/60):
    st = Stepper(m, 1, h)
    rec = []
    def snap():
        b = m.p["BusFreq"]
        f = (1 + b.iwn * (st.x[m.pos_of[("BusFreq","L_y")]] - st.x[m.pos_of[("BusFreq","WO_x")]]) / b.Tw)[:, 0].numpy()
        rec.append((st.t, st.x[m.pos_of[("GENROU","omega")]][:, 0].numpy().copy(), st.x[m.pos_of[("GENROU","delta")]][:, 0].numpy().copy(), f.copy()))
    def adv(t1):
        n = max(1, math.ceil((t1 - st.t) / h - 1e-9)); st.h = (t1 - st.t) / n
        for _ in range(n):
            st.step(); snap()
        st.t = t1
    snap(); adv(2.0)
    mm = m2 if ground else m
    st.m = mm
    k = mm.fault_buses.index(13); mm.fault_yk[k] = 1 / complex(0, fault.xf)
    st.set_fault(torch.tensor([k]))
    # voltages just after inception
    ref_conj = Cx(torch.cos(st.a_ref), -torch.sin(st.a_ref))
    c = Ctx(st.x, st.q, st.fault, st.a_ref, ref_conj, st.v_guess)
    V = mm.network(c, full=True).complex()[:, 0].numpy()
    c = Ctx(st.x, st.q, st.fault, st.a_ref, ref_conj, st.v_guess); mm.network(c); mm.gen.stator(c)
    v0 = {b: abs(V[pd.bus_uid(b)]) for b in (13, 20, 23, 25, 28, 14)}
    te0 = c.te[:, 0].numpy().copy()
    adv(2.05)
    st.set_fault(None); st.m = m
    adv(T_END)
    return dict(v0=v0, te0=te0, rec=rec)
t0 = time.time()
res = {"plain": run(False), "ground20_25": run(True)}
print("batch", time.time() - t0, flush=True)
# ANDES default step, criterion off, to T_END
eng.reset(); ss.TDS.config.ddelta_limit = 1e9
eng.schedule_fault(fault)
try:
    eng.advance_to(T_END)
except Exception as e:
    print("andes:", e)
ts = ss.dae.ts
tA = np.asarray(ts.t); xA = np.asarray(ts.x); yA = np.asarray(ts.y)
wA = xA[:, ss.GENROU.omega.a]; dA = xA[:, ss.GENROU.delta.a]
print("andes", time.time() - t0)
i05 = int(np.argmin(np.abs(tA - 2.0318)))
print("ANDES fault-on t=%.4f: V13 %.4f V20 %.4f V23 %.4f V25 %.4f V28 %.4f V14 %.4f" % ((tA[i05],) + tuple(yA[i05, ss.Bus.v.a[ss.Bus.idx2uid(b)]] for b in (13, 20, 23, 25, 28, 14))))
print("ANDES te(gen14) %.4f" % yA[i05, ss.GENROU.te.a[g14]])
for k, r in res.items():
    print(k, "fault-on V:", {b: round(float(v), 4) for b, v in r["v0"].items()}, "te gen14 %.4f" % r["te0"][g14])
def at(tt, arr, t):
    return arr[int(np.argmin(np.abs(np.asarray(tt) - t)))]
print("\n t    | gen14 dw: ANDES   batch   batch+gnd | spread(deg) ANDES batch batch+gnd")
for t in (2.05, 2.1, 2.2, 2.4, 2.6, 2.8, 2.9, 3.0, 3.2):
    row = [at(tA, wA[:, g14], t) - 1]
    sp = [np.degrees(np.ptp(at(tA, dA, t)))]
    for k in ("plain", "ground20_25"):
        tt = [r[0] for r in res[k]["rec"]]
        row.append(at(tt, [r[1][g14] for r in res[k]["rec"]], t) - 1)
        sp.append(np.degrees(np.ptp(at(tt, [r[2] for r in res[k]["rec"]], t))))
    print(f"{t:5.2f} | " + " ".join(f"{v:+.5f}" for v in row) + " | " + " ".join(f"{v:7.1f}" for v in sp))
# BusFreq at gen buses just after clearing (t=2.05 + 0.1)
bfA = {int(b): ss.BusFreq.f.a[ss.BusFreq.idx2uid(f"BF{b}")] for b in gen_buses}
for t in (2.0833, 2.1, 2.15):
    fa = np.array([at(tA, yA[:, bfA[b]], t) for b in gen_buses]) - 1
    out = [np.abs(fa).max() * 60]
    for k in ("plain", "ground20_25"):
        tt = [r[0] for r in res[k]["rec"]]
        fb = np.array([at(tt, [r[3][bf_bus.index(b)] for r in res[k]["rec"]], t) for b in gen_buses]) - 1
        out.append(np.abs(fb).max() * 60)
    print(f"t={t}: max |df| at gen buses (Hz): ANDES %.4f batch %.4f batch+gnd %.4f" % tuple(out))
pickle.dump(dict(res=res, tA=tA, wA=wA, dA=dA), open("demo.pkl", "wb"))
