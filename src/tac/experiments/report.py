"""Plots (PNG) and short Markdown reports of closed-loop runs."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from tac.config import shown_path


def _normalised(t, E, t0):
    E0 = float(np.interp(t0, t, E))
    m = t >= t0
    return t[m], E[m] / E0 if E0 > 0 else E[m]


def plot_energy(path: Path, t_run, E_run, schemes, t0: float, title: str) -> Path:
    """E(t)/E(t0) of the closed-loop run and of each offline scheme."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 4.5), dpi=110)
    for s in schemes:
        if s.t is not None and s.E is not None:
            tt, ee = _normalised(np.asarray(s.t), np.asarray(s.E), t0)
            ax.plot(tt, ee, lw=1.2, ls="--" if "offline" in s.name else "-",
                    label=f"{s.name}  S={s.S:.4g}")
    tt, ee = _normalised(np.asarray(t_run), np.asarray(E_run), t0)
    ax.plot(tt, ee, lw=2.0, color="k", alpha=0.7, label="DIC closed loop (graph run)")
    ax.set_yscale("log")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("E(t) / E(t0)")
    ax.set_title(title)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return Path(path)


def write_report(path: Path, case, fault, decision, rows, png: Path, bag: Path, wall_s: float):
    S_none = next(S for name, _, S in rows if name == "no DC")
    lines = [
        f"# TAC demo — {case.case_id}, fault at bus {fault.bus}",
        "",
        f"Three-phase fault at bus {fault.bus}, t = {fault.t_fault} s, cleared at "
        f"{fault.t_clear} s. Graph run on sim time in {wall_s:.1f} s wall.",
        "",
        f"Decision {decision.decision_id} (model `{decision.model_id}`): "
        f"DCs {list(decision.dc_ids)} -> q = {[int(v) for v in decision.q]}, "
        f"excluded {list(decision.excluded_dc_ids) or 'none'}, inference "
        f"{decision.inference_time_s * 1e3:.2f} ms.",
        "",
        "| scheme | q | Total Action | reduction vs no DC |",
        "|---|---|---:|---:|",
    ]
    for name, q, S in rows:
        lines.append(f"| {name} | {''.join(str(int(v)) for v in q)} | {S:.5g} | "
                     f"{100 * (1 - S / S_none):.1f} % |")
    lines += ["", f"![E(t)/E(t0)]({png.name})", "",
              f"Bag (MCAP, rosbag2): `{shown_path(bag)}`; replay with `tac bag play "
              f"{shown_path(bag)}`.", ""]
    Path(path).write_text("\n".join(lines))
