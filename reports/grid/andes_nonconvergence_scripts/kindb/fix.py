"""(1) ANDES with Fault restoring ALL algebraic variables (angles too) at clearing;
(2) batch with buses 13, 23, 25 grounded after 'clearing' (what ANDES's post-clearing root amounts to)."""
import math, copy, time
import numpy as np, torch
import andes.models.timer as timer
from tac.grid.case import load_case
from tac.grid.factory import sample_oc
from tac.grid.batch.run import BatchPlant
from tac.grid.batch.model import BatchModel
from tac.grid.batch.integrate import Stepper
from tac.grid.fault import Fault
T_END = 3.2
case = load_case("wecc179"); oc = sample_oc(case, 9138)
plant = BatchPlant.build(case, oc); m = plant.model; pd = m.pd; ss = plant.andes.ss; eng = plant.andes
fault = Fault.for_case(case, 13)
assert int(ss.Bus.a.a[0]) == 0 and int(ss.Bus.v.a[0]) == ss.Bus.n, "y layout"
gen_buses = [int(b) for b in ss.GENROU.bus.v]; g14 = gen_buses.index(14)
def andes_run(patch):
    orig_apply, orig_clear = timer.Fault.apply_fault, timer.Fault.clear_fault
    if patch:
        def apply_fault(self, is_time):
            self._yfull = np.array(self.system.dae.y)
            return orig_apply(self, is_time)
        def clear_fault(self, is_time):
            r = orig_clear(self, is_time)
            if r:
                self.system.dae.y[:] = self._yfull  # angles too
            return r
        timer.Fault.apply_fault, timer.Fault.clear_fault = apply_fault, clear_fault
    try:
        eng.reset(); ss.TDS.config.ddelta_limit = 1e9
        eng.schedule_fault(fault)
        try:
            eng.advance_to(T_END)
        except Exception as e:
            print("andes:", e)
    finally:
        timer.Fault.apply_fault, timer.Fault.clear_fault = orig_apply, orig_clear
    ts = ss.dae.ts
    return np.asarray(ts.t), np.asarray(ts.x), np.asarray(ts.y)
# the switch callbacks are bound at setup: patch the bound method via the instance instead
def andes_run2(patch):
    F = ss.Fault
    cb_a, cb_c = F.tf.callback, F.tc.callback
    if patch:
        def apply_fault(is_time):
            F._yfull = np.array(ss.dae.y); return cb_a(is_time)
        def clear_fault(is_time):
            r = cb_c(is_time)
            if r: ss.dae.y[:] = F._yfull
            return r
        F.tf.callback, F.tc.callback = apply_fault, clear_fault
    try:
        eng.reset(); ss.TDS.config.ddelta_limit = 1e9
        eng.schedule_fault(fault)
        try:
            eng.advance_to(T_END)
        except Exception as e:
            print("andes:", e)
    finally:
        F.tf.callback, F.tc.callback = cb_a, cb_c
    ts = ss.dae.ts
    return np.asarray(ts.t), np.asarray(ts.x), np.asarray(ts.y)
print("switch_dict entries use:", {k: [type(v).__name__ for v in vv] if hasattr(vv, '__iter__') else vv for k, vv in list(ss.switch_dict.items())[:1]})
t0 = time.time()
A0 = andes_run2(False); A1 = andes_run2(True)
print("andes", time.time() - t0, flush=True)
# batch variants
def with_shunts(buses):
    p = copy.copy(pd); p.Y = pd.Y.copy()
    for b in buses:
        u = pd.bus_uid(b); p.Y[u, u] += -1e5j
    mm = BatchModel(p); assert mm.keys == m.keys; return mm
m_on, m_post = with_shunts((20, 25)), with_shunts((13, 23, 25))
def brun(mode, h=1/60):
    st = Stepper(m, 1, h); rec = []
    def adv(t1):
        n = max(1, math.ceil((t1 - st.t) / h - 1e-9)); st.h = (t1 - st.t) / n
        for _ in range(n):
            st.step(); rec.append((st.t, st.x[m.pos_of[("GENROU","omega")]][:, 0].numpy().copy(), st.x[m.pos_of[("GENROU","delta")]][:, 0].numpy().copy()))
        st.t = t1
    adv(2.0)
    mm = m_on if mode == "ANDES-like" else m
    st.m = mm; k = mm.fault_buses.index(13); mm.fault_yk[k] = 1 / complex(0, fault.xf)
    st.set_fault(torch.tensor([k])); adv(2.05); st.set_fault(None)
    st.m = m_post if mode == "ANDES-like" else m
    adv(T_END); return rec
B0, B1 = brun("plain"), brun("ANDES-like")
def at(tt, arr, t): return arr[int(np.argmin(np.abs(np.asarray(tt) - t)))]
print("\n  t   | gen14 w-1: ANDES  ANDES+fullrestore  batch  batch(13,23,25 grounded after clearing) | angle spread deg (same order)")
for t in (2.05, 2.1, 2.2, 2.4, 2.6, 2.8, 2.9, 3.0, 3.2):
    w, s = [], []
    for (tA, xA, yA) in (A0, A1):
        w.append(at(tA, xA[:, ss.GENROU.omega.a[g14]], t) - 1); s.append(np.degrees(np.ptp(at(tA, xA[:, ss.GENROU.delta.a], t))))
    for R in (B0, B1):
        tt = [r[0] for r in R]
        w.append(at(tt, [r[1][g14] for r in R], t) - 1); s.append(np.degrees(np.ptp(at(tt, [r[2] for r in R], t))))
    print(f"{t:5.2f} | " + " ".join(f"{v:+.5f}" for v in w) + " | " + " ".join(f"{v:6.1f}" for v in s))
tA, xA, yA = A1
for t in (2.0501, 2.0818, 2.3):
    i = int(np.argmin(np.abs(tA - t)))
    print(f"ANDES+fullrestore t={tA[i]:.4f}: v13 {yA[i, ss.Bus.v.a[ss.Bus.idx2uid(13)]]:.4f} v20 {yA[i, ss.Bus.v.a[ss.Bus.idx2uid(20)]]:.4f} v23 {yA[i, ss.Bus.v.a[ss.Bus.idx2uid(23)]]:.4f} v25 {yA[i, ss.Bus.v.a[ss.Bus.idx2uid(25)]]:.4f}")
np.savez("fix.npz", tA0=A0[0], wA0=A0[1][:, ss.GENROU.omega.a], tA1=A1[0], wA1=A1[1][:, ss.GENROU.omega.a])
