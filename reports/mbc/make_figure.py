"""reports/mbc/mbc_vs_sim.png: nonlinear E(t) (ANDES) against the linear E(t) behind eq. 3.

    source env.sh && python reports/mbc/make_figure.py    # from the repository root
"""

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from tac.energy import oscillation_energy  # noqa: E402
from tac.grid import Fault  # noqa: E402
from tac.mbc import ModelBasedCoordinator  # noqa: E402
from tac.mbc.action import energy_trace  # noqa: E402


def nonlinear_E(mbc, fault, q, t_switch):
    eng = mbc.engine
    eng.reset()
    eng.schedule_fault(fault)
    eng.advance_to(t_switch)
    for dc, v in zip(mbc.case.dc_ids, q, strict=True):
        eng.set_q(dc, int(v))
    eng.advance_to(mbc.case.spec.t_end)
    t, w = eng.speed_trace()
    return t, oscillation_energy(w, eng.machine_H, mbc.w_s)


def panel(ax, oc, bus, xf, t0, combos, title):
    mbc = ModelBasedCoordinator("kundur", oc, t0=t0)
    fault = Fault(bus=bus, t_fault=2.0, t_clear=2.05, xf=xf)
    ic = mbc.initial(fault)
    for q, col in combos:
        t, E = nonlinear_E(mbc, fault, q, ic.t0)
        lm = mbc.lin.model(q)
        tl = np.linspace(ic.t0, mbc.case.spec.t_end, 800)
        El = energy_trace(lm, lm.project(ic.x0), mbc.engine.machine_H, tl - ic.t0, mbc.w_s)
        lab = "".join(map(str, q))
        S_lin = mbc.action(ic, q)
        from tac.energy import total_action

        S_sim = float(total_action(t, E, t0=2.05))
        ax.plot(t, E, color=col, lw=1.2, label=f"q={lab} ANDES, S={S_sim:.4f}")
        ax.plot(tl, El, color=col, lw=1.0, ls="--", label=f"q={lab} linear (eq. 3), S={S_lin:.4f}")
    ax.set_xlim(1.9, 12)
    ax.set_title(title, fontsize=9)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("E(t) (pu)")
    ax.legend(fontsize=7)


fig, axs = plt.subplots(1, 2, figsize=(12, 4.2))
panel(axs[0], "OC2", 8, 1e-3, "clear", [((0, 0, 0), "C0"), ((1, 1, 0), "C3")],
      "(a) OC2, bolted fault bus 8, x0 at clearing:\nlinear E(t) overshoots (large post-fault swing)")
panel(axs[1], "OC6", 5, None, "switch", [((0, 0, 0), "C0"), ((1, 1, 0), "C3")],
      "(b) OC6 (no wind), fault bus 5, x0 at t_a = 2.55 s: IBRs sit on P >= 0,\nlinearised DCs do nothing, nonlinear ones damp upward swings")
fig.tight_layout()
out = Path(__file__).with_name("mbc_vs_sim.png")
fig.savefig(out, dpi=110)
print(f"wrote {out}")
