import pickle, numpy as np, sys
BUS = int(sys.argv[1]) if len(sys.argv) > 1 else 13
o = pickle.load(open(f"cmp_{BUS}.pkl", "rb"))
addr = o["addr"]; bidx = o["bus_idx"]; gb = o["gen_bus"]; ib = o["ibr_bus"]
def av(run, name, t):
    r = o[run]; i = int(np.argmin(np.abs(r["t"] - t)))
    kind, a = addr[name]
    return r[kind][i, a], r["t"][i]
def bsnap(run, t, tag=None):
    rec = o[run]
    c = [d for d in rec if (tag is None or d["tag"] == tag)]
    return min(c, key=lambda d: abs(d["t"] - t))
A30 = ("andes", 1/30); A240 = ("andes", 1/240); B60 = ("batch", 1/60); B240 = ("batch", 1/240)
print("ANDES 1/30 times near fault:", [round(x, 4) for x in o[A30]["t"] if 1.95 < x < 2.2])
# 1) fault-on bus voltages: instant after inception is hard in ANDES; compare at t=2.0333 and 2.05
for t in (1.99, 2.0333, 2.05):
    print(f"\n=== t = {t}")
    d = bsnap(B240, t, "on" if 2.0 < t <= 2.05 else None)
    print("batch t", d["t"], d["tag"])
    worst = []
    for b in bidx:
        va, ta = av(A240, f"V{b}", t)
        vb = abs(d["V"][bidx.index(b)])
        worst.append((abs(va - vb), b, va, vb))
    worst.sort(reverse=True)
    print("andes240 t", ta, "worst |V| diffs:", [(b, round(va, 4), round(vb, 4)) for _, b, va, vb in worst[:12]])
    print("bus13:", av(A240, "V13", t)[0], abs(d["V"][bidx.index(13)]), " bus14:", av(A240, "V14", t)[0], abs(d["V"][bidx.index(14)]))
    # generators Pe(te)
    rows = []
    for g, b in enumerate(gb):
        rows.append((b, av(A240, f"G{b}.te", t)[0], d["te"][g], av(A240, f"G{b}.vf", t)[0], d["vf"][g], av(A240, f"G{b}.tm", t)[0], d["tm"][g]))
    rows.sort(key=lambda r: -abs(r[1] - r[2]))
    print("gen (bus, te A, te B, vf A, vf B, tm A, tm B), worst te:")
    for r in rows[:8]: print("  ", [round(float(v), 4) for v in r])
    print("IBR (bus, S0 A,B, S1 A,B, Ipcmd A, iphl B, Iqcmd A, iqhl B, Pe A, Re(VI*) B)")
    for j, b in enumerate(ib):
        Vb = d["V"][bidx.index(b)]
        S = Vb * np.conj(d["Iibr"][j])
        print("  ", b, [round(float(v), 4) for v in (av(A240, f"R{b}.S0_y", t)[0], d["x"][("REGCA1", "S0_y")][j],
              av(A240, f"R{b}.S1_y", t)[0], d["x"][("REGCA1", "S1_y")][j],
              av(A240, f"R{b}.Ipcmd", t)[0], d["iphl"][o["ree_reg"].index(j)], av(A240, f"R{b}.Iqcmd", t)[0], d["iqhl"][o["ree_reg"].index(j)],
              av(A240, f"R{b}.Pe", t)[0], S.real, av(A240, f"R{b}.Qe", t)[0], S.imag,
              av(A240, f"V{b}", t)[0], abs(Vb))])
