"""Compare ANDES and batch around the fault at bus 13, rand9138."""
import sys, time, pickle, math
import numpy as np, torch
from tac.grid.case import load_case
from tac.grid.factory import sample_oc
from tac.grid.batch.run import BatchPlant, _advance
from tac.grid.batch.integrate import Stepper
from tac.grid.batch.devices.base import Ctx
from tac.grid.batch.blocks import Cx
from tac.grid.fault import Fault

BUS = int(sys.argv[1]) if len(sys.argv) > 1 else 13
T_END = float(sys.argv[2]) if len(sys.argv) > 2 else 2.3
case = load_case("wecc179")
oc = sample_oc(case, 9138)
plant = BatchPlant.build(case, oc)
eng = plant.andes; ss = eng.ss; m = plant.model
fault = Fault.for_case(case, BUS)
out = {}
# ---------------- ANDES --------------
def andes_run(tstep):
    eng.reset()
    ss.TDS.config.tstep = tstep
    ss.TDS.config.ddelta_limit = 1e9
    eng.schedule_fault(fault)
    try:
        eng.advance_to(T_END)
    except Exception as e:
        print("ANDES", tstep, "failed", e)
    ts = ss.dae.ts
    return dict(t=np.asarray(ts.t, float), x=np.asarray(ts.x, float), y=np.asarray(ts.y, float))
t0 = time.time()
for tstep in (1/30, 1/240):
    out[("andes", tstep)] = andes_run(tstep)
    print("andes", tstep, time.time() - t0, flush=True)
ss.TDS.config.tstep = 1/30
# addresses
addr = {}
def A(name, mdl, var, uid):
    v = getattr(getattr(ss, mdl), var)
    addr[name] = (("x" if v.v_code == "x" else "y"), int(v.a[uid]))
for b in ss.Bus.idx.v:
    u = ss.Bus.idx2uid(b); A(f"V{b}", "Bus", "v", u); A(f"a{b}", "Bus", "a", u)
for g, b in enumerate(ss.GENROU.bus.v):
    for var in ("omega", "delta", "te", "Pe", "Qe", "vf", "XadIfd", "Id", "Iq", "vd", "vq", "tm", "e1q", "e1d", "e2d", "e2q"):
        A(f"G{b}.{var}", "GENROU", var, g)
for mdl in ("ESST3A", "EXST1", "ESDC2A"):
    M = getattr(ss, mdl)
    for j, s in enumerate(M.syn.v):
        b = int(ss.GENROU.bus.v[ss.GENROU.idx2uid(s)])
        for var in ("vout", "LG_y", "LL_x", "LAW1_y", "LAW2_y", "IN", "FEX_y", "VB_y", "vi", "vil", "LR_y", "INT_y", "LA_y", "WF_x"):
            if hasattr(M, var):
                A(f"X{b}.{var}", mdl, var, j)
for j, b in enumerate(ss.REGCA1.bus.v):
    for var in ("S0_y", "S1_y", "Pe", "Qe", "Ipcmd", "Iqcmd", "Ipout", "LVG_y"):
        if hasattr(ss.REGCA1, var): A(f"R{b}.{var}", "REGCA1", var, j)
    for var in ("s0_y", "s4_y", "s5_y", "pfilt_y", "Ipcmd", "Iqcmd", "Ipmax", "Iqmax", "Iqinj"):
        if hasattr(ss.REECA1, var): A(f"E{b}.{var}", "REECA1", var, j)
out["addr"] = addr
# ---------------- batch --------------
def batch_run(h, passes=2):
    m.ibr_iters = passes
    st = Stepper(m, 1, h)
    k = m.fault_buses.index(BUS)
    m.fault_yk[k] = 1.0 / complex(fault.rf, fault.xf)
    rec = []
    def snap(tag):
        ref_conj = Cx(torch.cos(st.a_ref), -torch.sin(st.a_ref))
        c = Ctx(st.x, st.q, st.fault, st.a_ref, ref_conj, st.v_guess)
        Vfull = m.network(c, full=True)
        c = Ctx(st.x, st.q, st.fault, st.a_ref, ref_conj, st.v_guess)
        m.network(c); m.gen.stator(c)
        for f in m.families: f.equations(c)
        Iibr = m.ibr.current(c, c.V[m.i_pos])
        d = dict(t=st.t, tag=tag, V=Vfull.complex()[:, 0].numpy().copy(),
                 x={key: st.x[i][:, 0].numpy().copy() for key, i in m.pos_of.items()},
                 te=c.te[:, 0].numpy().copy(), vf=c.vf[:, 0].numpy().copy(), tm=c.tm[:, 0].numpy().copy(),
                 XadIfd=c.XadIfd[:, 0].numpy().copy(), Id=c.Id[:, 0].numpy().copy(), Iq=c.Iq[:, 0].numpy().copy(),
                 vd=c.vd[:, 0].numpy().copy(), vq=c.vq[:, 0].numpy().copy(),
                 iphl=c.iphl[:, 0].numpy().copy(), iqhl=c.iqhl[:, 0].numpy().copy(),
                 Iibr=Iibr.complex()[:, 0].numpy().copy())
        rec.append(d)
    def adv(t1, tag):
        n = max(1, math.ceil((t1 - st.t) / h - 1e-9)); st.h = (t1 - st.t) / n
        for _ in range(n):
            st.step(); snap(tag)
        st.t = t1
    snap("pre")
    adv(1.9, "pre")
    adv(2.0, "pre")
    st.set_fault(torch.tensor([k])); snap("on")
    adv(2.05, "on")
    st.set_fault(None); snap("off")
    adv(T_END, "off")
    m.ibr_iters = 2
    return rec
for h in (1/60, 1/240):
    out[("batch", h)] = batch_run(h)
    print("batch", h, time.time() - t0, flush=True)
# maps for batch
pd = m.pd
out["bus_idx"] = pd.bus_idx
out["gen_bus"] = [int(pd.bus_idx[u]) for u in pd.dev["GENROU"].link["bus"]]
out["ibr_bus"] = [int(pd.bus_idx[u]) for u in pd.dev["REGCA1"].link["bus"]]
out["ree_reg"] = pd.dev["REECA1"].link["reg"].tolist()
out["exc_syn"] = {ex: pd.dev[ex].link["syn"].tolist() for ex in ("ESST3A", "EXST1", "ESDC2A") if ex in pd.dev}
pickle.dump(out, open(f"cmp_{BUS}.pkl", "wb"))
print("done", time.time() - t0)
