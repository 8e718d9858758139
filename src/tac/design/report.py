"""The design report: modes, per-DC design, interaction table, nonlinear check (Markdown + PNG)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from tac.design.dcs import MODULATION_LIMIT_NOTE, DesignResult, classify
from tac.design.openloop import damping


def nonlinear_check(case, oc_name: str, faults: list[int] | None = None) -> dict:
    """Total Action (batch engine) per fault with no DC, each DC alone, the fixed set and all DCs
    switched on at clearing (``t_switch = t_clear``)."""
    from tac.grid.combination_runs import total_action_batch

    ids = case.dc_ids
    rows = {"no DC": [0] * len(ids)}
    rows.update({f"{d} alone": [int(x == d) for x in ids] for d in ids})
    if case.spec.fixed_set:
        rows["fixed set"] = [int(x in case.spec.fixed_set) for x in ids]
    rows["all DCs"] = [1] * len(ids)
    combos = np.array(list(rows.values()), np.uint8)
    out = {"rows": list(rows), "faults": [], "S": []}
    for b in faults or case.fault_buses:
        res = total_action_batch(case, oc_name, b, combos=combos, t_switch=case.spec.t_clear,
                                 engine="batch")
        out["faults"].append(int(b))
        out["S"].append([float(s) if ok else math.nan
                         for s, ok in zip(res.S, res.ok, strict=True)])
    return out


def _dz(mu, base) -> str:
    return f"{100 * (damping(mu) - damping(base)):+.2f}"


def write_report(res: DesignResult, out: Path, command: str, overlay: Path,
                 nonlinear: dict | None = None, other: dict[str, dict[str, list[complex]]] | None = None,
                 note: str | None = None) -> Path:
    """``out/README.md``, ``out/modes.png`` and ``out/design.json``."""
    out.mkdir(parents=True, exist_ok=True)
    case, modes = res.case, res.modes
    md = [f"# DC design `{res.design}` of {case.case_id}", "",
          f"Regenerate: `{command}` ({res.seconds:.0f} s, {res.n_eig} ANDES EIG runs). It writes "
          f"`{_rel(overlay)}` (select it with `--case {case.case_id}@{res.design}`).", "",
          f"Residue method at the base OC {res.oc_name}: the {len(modes)} least-damped "
          "electromechanical modes with every DC open; one mode per DC (assignment on "
          "controllability); input local for a local mode, a frequency difference across the "
          "swing for an inter-area one; lead-lag stages rotating the residue into the left "
          f"half-plane; gain for +{100 * res.points:.0f} points of damping of the target mode, "
          f"corrected on the closed-loop eigenvalues, capped so that the DC stays linear for a "
          f"{res.swing_mhz:g} mHz swing of the mode's leading machine, and halved until the DC "
          "alone adds no unstable eigenvalue to the whole plant (converter controls included). "
          f"{MODULATION_LIMIT_NOTE}.", *(["", note] if note else []),
          "", "## Open-loop modes (every DC off)", "",
          "| mode | f (Hz) | damping (%) | kind | leading machine vs antiphase (bus) |",
          "|---|---:|---:|---|---|"]
    kinds = {d.mode.index: (d.kind, d.leaders) for d in res.dcs}
    for i, m in enumerate(modes):
        kind, lead = kinds.get(m.index, (res.kinds[i], None))
        if lead is None:
            lead = classify(m, {})[1]
        md.append(f"| M{i + 1} | {m.freq:.3f} | {100 * m.zeta:.2f} | {res.kinds[i]} | "
                  f"{lead[0]} vs {lead[1]} |")
    md += ["", "## Each DC's design", "",
           "| DC | target | input | residue abs, angle | compensation | T1, T2, T3, T4 (s) | K | "
           "K cap | limit (MW) | damping alone: first order, closed loop (%) |",
           "|---|---|---|---|---|---|---:|---:|---:|---|"]
    idx = {m.index: i for i, m in enumerate(modes)}
    for d in res.dcs:
        p = d.params()
        inp = f"f({d.bus})" + (f" - f({d.bus2})" if d.bus2 is not None else "")
        T = ", ".join(f"{p[k]:.3g}" for k in ("T1", "T2", "T3", "T4"))
        cap = "" if d.limited_by == "target" else f" ({d.limited_by})"
        md.append(f"| {d.dc_id} | M{idx[d.mode.index] + 1} {d.mode.freq:.3f} Hz {d.kind} | {inp} | "
                  f"{abs(d.residue):.2e}, {math.degrees(np.angle(d.residue)):+.0f} deg | "
                  f"{d.comp.phi_deg:+.0f} deg, {len(d.comp.stages)} stage(s) | {T} | "
                  f"{d.K:.4g}{cap} | {d.K_cap:.4g} | {d.p_max_mw:g} | "
                  f"{100 * d.mode.zeta:.2f} -> {100 * d.zeta_pred:.2f}, {100 * d.zeta_closed:.2f} |")
    base = res.interaction["no DC"]
    md += ["", "## Interaction table", "",
           "Damping change (points) of each mode with the DCs switched on, closed-loop ANDES EIG, "
           "each mode followed by its speed mode shape. **Bold**: the DC's own target.", "",
           "| DCs on | " + " | ".join(f"M{i + 1} {m.freq:.3f} Hz" for i, m in enumerate(modes))
           + " | worst |", "|---|" + "---:|" * (len(modes) + 1)]
    target = {f"{d.dc_id} alone": idx[d.mode.index] for d in res.dcs}
    worst_rows = []
    tables = {res.design: res.interaction, **(other or {})}
    for name, rows in tables.items():
        for label, mus in rows.items():
            if label == "no DC":
                continue
            cells = []
            for i, mu in enumerate(mus):
                c = _dz(mu, base[i])
                cells.append(f"**{c}**" if name == res.design and target.get(label) == i else c)
            dz = [100 * (damping(mu) - damping(b)) for mu, b in zip(mus, base, strict=True)]
            w = int(np.argmin(dz))
            lab = label if name == res.design else f"{label} ({name})"
            md.append(f"| {lab} | " + " | ".join(cells) + f" | M{w + 1} {dz[w]:+.2f} |")
            worst_rows.append((dz[w], lab, w))
    worst_rows.sort()
    md += ["", "Worst entries (a DC set that takes damping from a mode): " + "; ".join(
        f"{lab} on M{w + 1} {v:+.2f} points" for v, lab, w in worst_rows[:5] if v < 0) + ".", ""]
    if nonlinear:
        md += _nonlinear_md(nonlinear, case)
    md += ["![modes](modes.png)", "", "`modes.png`: the modes of the table, open loop and with the "
           "fixed set / all DCs on (closed loop), with the 5 % and 10 % damping lines.", ""]
    _plot(res, out / "modes.png")
    (out / "README.md").write_text("\n".join(md))
    (out / "design.json").write_text(json.dumps({
        "case": case.case_id, "design": res.design, "oc": res.oc_name,
        "modes": [{"freq": m.freq, "zeta": m.zeta, "kind": k} for m, k in
                  zip(modes, res.kinds, strict=True)],
        "dcs": res.params(),
        "interaction_zeta": {lab: [damping(x) for x in mus] for lab, mus in res.interaction.items()},
        "nonlinear": nonlinear}, indent=1))
    return out / "README.md"


def _nonlinear_md(nl: dict, case) -> list[str]:
    S = np.array(nl["S"])
    rows = nl["rows"]
    md = ["## Nonlinear check (batch engine)", "",
          f"Total Action reduction vs no DC at the base OC, DCs switched on at clearing, each "
          f"fault of the case ({len(nl['faults'])}), t_e = {case.spec.t_end:g} s.", "",
          "| DCs on | " + " | ".join(f"f{b}" for b in nl["faults"]) + " | mean |",
          "|---|" + "---:|" * (len(nl["faults"]) + 1)]
    for j, lab in enumerate(rows[1:], start=1):
        red = 100 * (1 - S[:, j] / S[:, 0])
        md.append(f"| {lab} | " + " | ".join(f"{r:+.1f}" for r in red) + f" | {np.nanmean(red):+.1f} |")
    md.append("")
    return md


def _plot(res: DesignResult, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    for label, marker in (("no DC", "o"), ("fixed set", "s"), ("all DCs", "^")):
        mus = res.interaction.get(label)
        if mus:
            ax.scatter([m.real for m in mus], [m.imag / (2 * np.pi) for m in mus], marker=marker,
                       label=label, facecolors="none" if marker != "o" else None)
    for z in (0.05, 0.10):
        w = np.linspace(0, 1.5 * 2 * np.pi, 10)
        ax.plot(-z * w / np.sqrt(1 - z * z), w / (2 * np.pi), "k:", lw=0.8)
        ax.text(-z * 9.0 / np.sqrt(1 - z * z), 1.43, f"{100 * z:.0f} %", fontsize=8)
    ax.set_xlabel("real part (1/s)")
    ax.set_ylabel("frequency (Hz)")
    ax.set_title(f"{res.case.case_id}: modes with DC design `{res.design}`")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_sweep_report(base: DesignResult, scaled: list[DesignResult], out: Path,
                       command: str) -> Path:
    """``out/README.md`` and ``out/sweep.png``: the independently tuned DCs at each gain factor
    k (each DC's damping alone, the fixed set's and all DCs' worst mode), one report per k below."""
    out.mkdir(parents=True, exist_ok=True)
    case = base.case
    ks = [r.design.rsplit("-k", 1)[1] for r in scaled]
    nominal = {d.dc_id: abs(d.K) for d in base.dcs}

    def worst(res: DesignResult, label: str) -> tuple[float, int]:
        dz = [100 * (damping(mu) - damping(b))
              for mu, b in zip(res.interaction[label], res.interaction["no DC"], strict=True)]
        return min(dz), int(np.argmin(dz))

    md = [f"# Independently tuned DCs of {case.case_id}: gain sweep `{base.design}`", "",
          f"Regenerate: `{command}`. One overlay per k (`--case {case.case_id}@{base.design}-k<k>`)"
          f" and one report per k (`k<k>/README.md`).", "",
          f"Each DC is designed alone by the residue method at {base.oc_name} (the others off) for "
          f"its own target mode, for +{100 * base.points:.0f} points of damping, with no joint "
          "derating (nothing is changed because of the other DCs); its gain leaves room for "
          f"{base.dcs[0].margin:g} x itself (linear range and stability alone). Every gain is then "
          "multiplied by k; at each k every DC was checked stable alone (closed-loop ANDES EIG, "
          "the whole plant) and inside its linear range (|k K| <= K cap), as the command refuses "
          "a k where one is not.", "",
          "| DC | target | limited by | " + " | ".join(f"K at k={k}" for k in ks)
          + " | K cap | " + " | ".join(f"damping alone k={k} (%)" for k in ks) + " |",
          "|---|---|---|" + "---:|" * (2 * len(ks) + 1)]
    for i, d in enumerate(base.dcs):
        md.append(f"| {d.dc_id} | {d.mode.freq:.3f} Hz {d.kind} ({100 * d.mode.zeta:.2f} %) | "
                  f"{d.limited_by} | " + " | ".join(f"{r.dcs[i].K:.4g}" for r in scaled)
                  + f" | {d.K_cap:.4g} | "
                  + " | ".join(f"{100 * r.dcs[i].zeta_closed:.2f}" for r in scaled) + " |")
    md += ["", "Closed loop (ANDES EIG at the base OC): the least-damped mode and the mode that loses "
           "most damping with the fixed set and with all DCs on, per k.", "",
           "| k | fixed set: min damping (%) | fixed set: worst change (points) | all DCs: min "
           "damping (%) | all DCs: worst change (points) |", "|---:|---:|---|---:|---|"]
    for k, r in zip(ks, scaled, strict=True):
        cells = []
        for lab in ("fixed set", "all DCs"):
            if lab not in r.interaction:
                cells += ["-", "-"]
                continue
            v, w = worst(r, lab)
            cells += [f"{100 * min(damping(x) for x in r.interaction[lab]):.2f}",
                      f"M{w + 1} {r.modes[w].freq:.3f} Hz {v:+.2f}"]
        md.append(f"| {k} | " + " | ".join(cells) + " |")
    md += ["", "![sweep](sweep.png)", "", "`sweep.png`: left, each DC's damping of its own mode "
           "alone against k; right, the worst damping change of any mode with the fixed set and "
           "with all DCs on against k.", ""]
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 2, figsize=(11, 4))
    kv = [float(k) for k in ks]
    for i, d in enumerate(base.dcs):
        ax[0].plot(kv, [100 * r.dcs[i].zeta_closed for r in scaled], "o-", label=d.dc_id)
    ax[0].set_xlabel("gain factor k")
    ax[0].set_ylabel("damping of its own mode, DC alone (%)")
    ax[0].legend(fontsize=7)
    for lab in ("fixed set", "all DCs"):
        if all(lab in r.interaction for r in scaled):
            ax[1].plot(kv, [worst(r, lab)[0] for r in scaled], "s-", label=lab)
    ax[1].axhline(0, color="k", lw=0.6)
    ax[1].set_xlabel("gain factor k")
    ax[1].set_ylabel("worst damping change of any mode (points)")
    ax[1].legend(fontsize=8)
    for a in ax:
        a.grid(alpha=0.3)
    fig.suptitle(f"{case.case_id}: independently tuned DCs `{base.design}`", fontsize=10)
    fig.tight_layout()
    fig.savefig(out / "sweep.png", dpi=110)
    plt.close(fig)
    (out / "sweep.json").write_text(json.dumps({
        "case": case.case_id, "design": base.design, "oc": base.oc_name, "k": kv,
        "K": {d.dc_id: [r.dcs[i].K for r in scaled] for i, d in enumerate(base.dcs)},
        "K_nominal": nominal, "K_cap": {d.dc_id: d.K_cap for d in base.dcs},
        "zeta_alone": {d.dc_id: [r.dcs[i].zeta_closed for r in scaled]
                       for i, d in enumerate(base.dcs)}}, indent=1))
    (out / "README.md").write_text("\n".join(md))
    return out / "README.md"


def _rel(p: Path) -> str:
    try:
        return str(p.resolve().relative_to(Path.cwd().resolve()))
    except ValueError:
        return p.name
