import pickle, numpy as np
from tac.grid.case import load_case
from tac.grid.factory import sample_oc
from tac.grid.batch.run import BatchPlant
o = pickle.load(open("cmp_13.pkl", "rb"))
case = load_case("wecc179"); oc = sample_oc(case, 9138)
plant = BatchPlant.build(case, oc); m = plant.model; pd = m.pd; ss = plant.andes.ss
addr = o["addr"]; bidx = pd.bus_idx
np.set_printoptions(precision=5, suppress=True, linewidth=150)
for run in (("andes", 1/30), ("andes", 1/240)):
    r = o[run]
    for t in (1.99, 2.0318, 2.0333, 2.0499):
        i = int(np.argmin(np.abs(r["t"] - t)))
        if abs(r["t"][i]-t) > 2e-3: continue
        v = np.array([r["y"][i, addr[f"V{b}"][1]] for b in bidx]); a = np.array([r["y"][i, addr[f"a{b}"][1]] for b in bidx])
        V = v * np.exp(1j * a)
        Y = pd.Y.copy()
        if r["t"][i] > 2.0 and r["t"][i] < 2.05: Y[bidx.index(13), bidx.index(13)] += 1/(0.003j)
        I = Y @ V  # net injection needed
        print(run, "t", r["t"][i])
        for b in (13, 20, 23, 25, 28, 26, 19, 24, 27):
            u = bidx.index(b)
            print(f"  bus {b}: v={v[u]:+.6f} a={a[u]:+.4f}  KCL residual |I|={abs(I[u]):.4g}")
# which buses have injections besides gens/ibr? PQ loads are in Y.  list devices at 20/25
for b in (13, 20, 23, 25, 28):
    devs = [name for name, mdl in ss.models.items() if mdl.n and hasattr(mdl, "bus") and name not in ("Bus",) and b in list(getattr(mdl, "bus").v)]
    print(b, devs)
for k in range(ss.Line.n):
    if 25 in (ss.Line.bus1.v[k], ss.Line.bus2.v[k]) or 20 in (ss.Line.bus1.v[k], ss.Line.bus2.v[k]):
        print("line", ss.Line.bus1.v[k], ss.Line.bus2.v[k], "r", ss.Line.r.v[k], "x", ss.Line.x.v[k], "b", ss.Line.b.v[k], "u", ss.Line.u.v[k])
