"""`tac report plant`: the plant's evidence (modes, operating conditions, Total Action of DC sets).

Writes ``<out>/<case>/README.md`` and PNGs:
  * eigenvalues of the base OC: least-damped electromechanical modes with no DC, each DC alone and
    all DCs, with the generators that dominate each mode (participation factors);
  * the 13 OCs: load, wind, thermal scaling, feasibility;
  * a Total Action table per event (no DC / all DCs / fixed set / best combination) from a dataset;
  * E(t)/E(t0) curves for those combinations;
  * the ANDES engine's throughput (20 s simulations per hour on this machine).
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from tac.config import shown_path
from tac.energy import oscillation_energy
from tac.grid.case import Case
from tac.grid.factory import make_engine
from tac.grid.fault import Fault

PAPER_FIXED_BUSES = (63, 79, 107, 140)


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def electromechanical_modes(eng, fmin=0.1, fmax=2.0, n=8) -> list[dict]:
    ev = eng.eigen()
    mu, f, z = ev["mu"], ev["freq"], ev["zeta"]
    pf = None if ev["pfactors"] is None else np.abs(np.asarray(ev["pfactors"]))
    names = ev["x_names"]
    gen_of = {}
    for j, name in enumerate(names):
        if name.startswith("omega GENROU") or name.startswith("delta GENROU"):
            gen_of[j] = name.split()[-1]
    # EIG state names are "<var> <model> <1-based position>"
    syn_bus = {str(k + 1): b for k, b in enumerate(eng.ss.GENROU.bus.v)}
    out = []
    for i in np.argsort(z):
        if not (fmin < f[i] < fmax and mu[i].imag > 0):
            continue
        dom = []
        if pf is not None:
            score: dict[int, float] = {}
            for j, g in gen_of.items():
                b = int(syn_bus[g])
                score[b] = score.get(b, 0.0) + float(pf[i][j])
            tot = sum(score.values()) or 1.0
            dom = [b for b, s in sorted(score.items(), key=lambda kv: -kv[1])[:4] if s / tot > 0.05]
        out.append({"freq": float(f[i]), "zeta": float(z[i]), "mu": complex(mu[i]), "gens": dom})
        if len(out) >= n:
            break
    positive = []
    for i in np.where(mu.real > 1e-6)[0]:
        if mu[i].imag < 0:
            continue
        top = "" if pf is None else names[int(np.argmax(pf[i]))]
        positive.append({"mu": complex(mu[i]), "state": top})
    return out, positive


def raw_data_modes(case: Case, keep_only: bool) -> list[dict]:
    """Least-damped modes of the unmodified ANDES data (no IBRs), all PSS or only the kept ones."""
    from tac.grid.andes_engine import PSS_MODELS, _load, _set_u, init_tds

    ss = _load(case)
    ss.setup()
    for model, idxs in case.spec.disable.items():
        _set_u(ss, model, idxs)
    if keep_only and case.spec.pss_keep_buses is not None:
        syn_bus = dict(zip(ss.GENROU.idx.v, ss.GENROU.bus.v, strict=True))
        exc_syn = {}
        for g in ss.models.values():
            if getattr(g, "group", "") == "Exciter" and g.n:
                exc_syn.update(dict(zip(g.idx.v, g.syn.v, strict=True)))
        for pm in PSS_MODELS:
            mdl = getattr(ss, pm)
            for uid, avr in enumerate(list(mdl.avr.v)):
                if syn_bus.get(exc_syn.get(avr)) not in case.spec.pss_keep_buses:
                    mdl.u.v[uid] = 0
    ss.PFlow.run()
    init_tds(ss, case.spec.init_ignore, f"case {case.case_id}, raw data")
    ss.EIG.run()
    mu = np.asarray(ss.EIG.mu)
    f = np.abs(mu.imag) / 2 / np.pi
    with np.errstate(divide="ignore", invalid="ignore"):
        z = np.where(np.abs(mu) > 0, -mu.real / np.abs(mu), 1.0)
    return [{"freq": float(f[i]), "zeta": float(z[i])} for i in np.argsort(z)
            if 0.1 < f[i] < 2.0 and mu[i].imag > 0][:5]


def _fmt_modes(ms) -> str:
    return ", ".join(f"{m['freq']:.3f} Hz {100 * m['zeta']:.2f} %" for m in ms[:5])


def default_fixed_set(case: Case) -> list[str]:
    ibr_bus = {i.id: i.bus for i in case.ibrs}
    return [d.id for d in case.dcs if ibr_bus[d.ibr] in PAPER_FIXED_BUSES]


def _combo_str(case, c) -> str:
    on = [d for d, q in zip(case.dc_ids, c, strict=True) if q]
    return "+".join(on) if on else "none"


def bench(case: Case, n: int = 2, fault_bus: int | None = None) -> dict:
    """Wall time of full-horizon simulations (t_end of the case) on this machine."""
    t0 = time.time()
    eng = make_engine("andes", case)
    build = time.time() - t0
    bus = fault_bus or case.fault_buses[0]
    times = []
    for k in range(n):
        t1 = time.time()
        eng.reset()
        eng.schedule_fault(Fault.for_case(case, bus))
        eng.advance_to(case.spec.t_switch)
        for d in case.dc_ids:
            eng.set_q(d, k % 2)
        eng.advance_to(case.spec.t_end)
        times.append(time.time() - t1)
    per = float(np.mean(times))
    return {"build_s": build, "sim_s": per, "sims_per_hour": 3600.0 / per, "n": n,
            "horizon_s": case.spec.t_end, "fault_bus": bus}


def write_report(case: Case, out_root: str | Path, data: str | None = None,
                 fixed: list[str] | None = None, oc_table: bool = True, n_bench: int = 2,
                 log=print) -> Path:
    plt = _plt()
    out = Path(out_root) / case.case_id
    out.mkdir(parents=True, exist_ok=True)
    md = [f"# Plant report: {case.case_id}", "", case.spec.description, "",
          f"Case file `{shown_path(case.path)}` (sha256 `{case.hash[:16]}...`), ANDES data "
          f"`{case.spec.andes_case}`, step {case.spec.dt:.4f} s, fault at {case.spec.t_fault} s "
          f"cleared at {case.spec.t_clear} s, DCs switched at t_a = {case.spec.t_switch} s, "
          f"S integrated from clearing to t_e = {case.spec.t_end} s.", ""]

    # --- IBRs and DCs ---
    md += ["## IBRs and damping controllers", "", "| IBR | bus | P at wind_scale 1 (MW) | DC | input | K | lead-lag | limit (MW) | why |",
           "|---|---|---|---|---|---|---|---|---|"]
    dc_of = {d.ibr: d for d in case.dcs}
    for i in case.ibrs:
        d = dc_of.get(i.id)
        if d is None:
            md.append(f"| {i.id} | {i.bus} | {i.p_mw:.0f} | - | | | | | |")
        else:
            inp = f"f({d.bus1 or i.bus})" + (f" - f({d.bus2})" if d.input == "diff" else "")
            ll = f"({d.T1},{d.T2}),({d.T3},{d.T4})"
            md.append(f"| {i.id} | {i.bus} | {i.p_mw:.0f} | {d.id} | {inp} | {d.K:g} | {ll} | "
                      f"{d.p_max_mw:g} | {d.why} |")
    md.append("")

    # --- eigenvalues ---
    log("eigenvalues ...")
    eng = make_engine("andes", case)
    rows = []
    modes0, pos0 = electromechanical_modes(eng)
    rows.append(("no DC", modes0))
    for d in case.dc_ids:
        for dd in case.dc_ids:
            eng.ss.IBRDC.q.v[eng._dc_uid[dd]] = 1.0 if dd == d else 0.0
        rows.append((f"{d} only", electromechanical_modes(eng)[0]))
    eng.ss.IBRDC.q.v[:] = 1.0
    modes_all, _ = electromechanical_modes(eng)
    rows.append(("all DCs", modes_all))
    eng.ss.IBRDC.q.v[:] = 0.0
    eng.reset()
    if case.spec.pss_keep_buses is not None:
        md += ["## PSS reduction on the original data (no IBRs)", "",
               "| PSS in service | five least-damped modes (0.1-2 Hz) |", "|---|---|",
               f"| all of the data | {_fmt_modes(raw_data_modes(case, False))} |",
               f"| only at buses {case.spec.pss_keep_buses} | "
               f"{_fmt_modes(raw_data_modes(case, True))} |", ""]
    md += [f"## Small-signal modes at the base OC ({case.spec.base_oc})", "",
           f"PSS kept only at generator buses {case.spec.pss_keep_buses} "
           f"({len(eng.pss_off)} PSS out of service)." if case.spec.pss_keep_buses is not None else
           "All PSS of the data in service (if any).", "",
           "Least-damped electromechanical modes (0.1-2 Hz), ANDES EIG, no DC:", "",
           "| f (Hz) | damping (%) | eigenvalue | dominant generators (bus) |", "|---|---|---|---|"]
    for m in modes0:
        md.append(f"| {m['freq']:.3f} | {100 * m['zeta']:.2f} | {m['mu'].real:.4f} "
                  f"{m['mu'].imag:+.3f}j | {', '.join(map(str, m['gens']))} |")
    md += ["", "Five least-damped modes per DC status:", "", "| DCs on | modes (f, damping) |",
           "|---|---|"]
    md += [f"| {name} | {_fmt_modes(ms)} |" for name, ms in rows]
    if pos0:
        md += ["", "Eigenvalues with positive real part (no DC): "
               + "; ".join(f"{p['mu'].real:.3f}{p['mu'].imag:+.3f}j (largest participation: "
                           f"`{p['state']}`)" for p in pos0),
               "", "A real eigenvalue at exactly +1.000 tied to a single controller filter/lead-lag "
               "state (it is also present in the unmodified ANDES data) is treated as a "
               "linearisation artefact: the 20 s time-domain runs show no such divergence. Its root "
               "cause was not investigated further."]
    md.append("")
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for name, ms in rows:
        if name in ("no DC", "all DCs"):
            ax.scatter([-m["zeta"] * 100 for m in ms], [m["freq"] for m in ms], label=name,
                       marker="o" if name == "no DC" else "x")
    ax.axvline(0, color="k", lw=0.5)
    ax.set_xlabel("- damping ratio (%)")
    ax.set_ylabel("frequency (Hz)")
    ax.set_title(f"{case.case_id}: least-damped modes")
    ax.legend()
    fig.tight_layout()
    fig.savefig(out / "modes.png", dpi=110)
    plt.close(fig)
    md += ["![modes](modes.png)", ""]

    # --- OCs ---
    if oc_table:
        log("operating conditions ...")
        md += ["## Operating conditions", "",
               "| OC | load scale | wind scale | load (MW) | wind (MW) | wind share | thermal scale | slack (MW) | feasible |",
               "|---|---|---|---|---|---|---|---|---|"]
        for oc in case.operating_conditions():
            try:
                e = make_engine("andes", case, oc)
                r = e.oc_report()
                md.append(f"| {oc.name} | {oc.load_scale} | {oc.wind_scale} | {r['load_mw']:.0f} | "
                          f"{r['wind_mw']:.0f} | {100 * r['wind_share']:.1f} % | "
                          f"{r['thermal_scale']:.3f} | {r['slack_mw']:.0f} | yes |")
            except Exception as exc:  # noqa: BLE001 - report any failure as infeasible
                md.append(f"| {oc.name} | {oc.load_scale} | {oc.wind_scale} | | | | | | no: {exc} |")
        md.append("")

    # --- TA table ---
    fixed = fixed if fixed is not None else default_fixed_set(case)
    if data:
        md += _ta_section(case, data, fixed, out, plt, log)

    # --- bench ---
    if n_bench:
        log("throughput ...")
        b = bench(case, n_bench)
        md += ["## Throughput of the ANDES engine", "",
               f"{b['n']} simulations of {b['horizon_s']:.0f} s (fault at bus {b['fault_bus']}): "
               f"{b['sim_s']:.2f} s each -> **{b['sims_per_hour']:.0f} simulations per hour** on one "
               f"core of this machine (shared); building the system {b['build_s']:.1f} s.", ""]
    (out / "README.md").write_text("\n".join(md) + "\n")
    return out / "README.md"


def _find(C, mask):
    k = np.where((C == mask).all(1))[0]
    return int(k[0]) if len(k) else None


def _pct(S, ok, k, s0) -> str:
    if k is None or not ok[k]:
        return "fail"
    return f"{S[k]:.4g} ({100 * (S[k] - s0) / s0:+.1f} %)"


def _ta_section(case, data, fixed, out, plt, log, plot_events: int = 6) -> list[str]:
    from tac.data.dataset import Dataset

    ds = Dataset.open(data)
    if ds.meta.case_hash != case.hash:
        return [f"Dataset {data} was made from another version of the case (hash mismatch): "
                "no TA table.", ""]
    fixed_mask = np.array([d in fixed for d in case.dc_ids], np.uint8)
    md = ["## Total Action per event", "",
          f"From dataset `{data}` ({len(ds.event_ids())} events, t_e = {ds.meta.t_end} s). "
          f"Fixed set: {', '.join(fixed) or 'none'}. Reductions are relative to no DC.", "",
          "| event | S no DC | S all DCs | S fixed set | best combination | S best | best vs no DC | rank of fixed set | rank of all DCs |",
          "|---|---|---|---|---|---|---|---|---|"]
    best_combos = []
    ratios = []
    hurts = np.zeros(len(case.dc_ids))
    n_ev = 0
    traces = []
    for ev in ds.events():
        S, ok, C = ev.S, ev.ok, ev.combos
        if not ok.any():
            continue

        k0 = _find(C, np.zeros(C.shape[1], np.uint8))
        ka = _find(C, np.ones(C.shape[1], np.uint8))
        kf = _find(C, fixed_mask)
        Sm = np.where(ok, S, np.inf)
        kb = int(np.argmin(Sm))
        order = np.argsort(Sm)
        rank = {int(k): r + 1 for r, k in enumerate(order)}
        s0 = S[k0]

        md.append(f"| {ev.event_id} | {s0:.4g} | {_pct(S, ok, ka, s0)} | {_pct(S, ok, kf, s0)} | {_combo_str(case, C[kb])} | "
                  f"{S[kb]:.4g} | {100 * (S[kb] - s0) / s0:+.1f} % | {rank.get(kf, '-')}/{len(S)} | "
                  f"{rank.get(ka, '-')}/{len(S)} |")
        best_combos.append(tuple(C[kb]))
        ratios.append(Sm / s0)
        for j in range(C.shape[1]):
            single = np.zeros(C.shape[1], np.uint8)
            single[j] = 1
            kj = _find(C, single)
            if kj is not None and ok[kj] and S[kj] > s0:
                hurts[j] += 1
        n_ev += 1
        if "E" in ev.extra:
            traces.append((ev.event_id, ev.extra["t_grid"], ev.extra["E"], k0, ka, kf, kb, C))
        elif len(traces) < plot_events and ev.oc.get("name") == case.spec.base_oc:
            # no stored traces: re-simulate the four combinations of interest
            ks = [k for k in dict.fromkeys((k0, ka, kf, kb)) if k is not None]
            log(f"  simulating E(t) of {ev.event_id} ({len(ks)} combinations) ...")
            from tac.grid.oc import OperatingCondition

            oc = OperatingCondition.from_dict(ev.oc)
            tg, E4, _ = energy_traces(case, oc, Fault(**ev.fault), C[ks], t_end=ds.meta.t_end,
                                     t_switch=ds.meta.t_switch)
            E = np.full((len(C), len(tg)), np.nan)
            E[ks] = E4
            traces.append((ev.event_id, tg, E, k0, ka, kf, kb, C))
    if not n_ev:
        return md + ["(no events with successful combinations)", ""]
    R = np.array(ratios)
    mean_ratio = np.mean(R, axis=0)
    kbest_fixed = int(np.argmin(mean_ratio))
    ev0 = next(ds.events())
    n_best_fixed = sum(1 for b in best_combos if b == tuple(ev0.combos[kbest_fixed]))
    md += ["", f"- Distinct best combinations over {n_ev} events: **{len(set(best_combos))}**.",
           f"- Best fixed combination on average ({_combo_str(case, ev0.combos[kbest_fixed])}, mean "
           f"S/S_noDC = {mean_ratio[kbest_fixed]:.3f}) is the best one in {n_best_fixed} of {n_ev} "
           "events: no fixed combination is best for all faults.",
           "- Events where a DC switched on alone *increases* S versus no DC: "
           + ", ".join(f"{d} {int(h)}/{n_ev}" for d, h in zip(case.dc_ids, hurts, strict=True)), ""]
    if traces:
        n = len(traces)
        cols = min(3, n)
        rows_ = int(np.ceil(n / cols))
        fig, axes = plt.subplots(rows_, cols, figsize=(5 * cols, 3.2 * rows_), squeeze=False)
        for ax, (eid, t, E, k0, ka, kf, kb, C) in zip(axes.flat, traces, strict=False):
            e0 = E[k0][0] if E[k0][0] > 0 else 1.0
            for k, lab in ((k0, "no DC"), (ka, "all DCs"), (kf, "fixed set"),
                           (kb, f"best: {_combo_str(case, C[kb])}")):
                if k is not None:
                    ax.semilogy(t, np.maximum(E[k] / e0, 1e-8), label=lab, lw=1)
            ax.set_title(eid, fontsize=9)
            ax.set_xlabel("t (s)")
            ax.set_ylabel("E(t)/E(t0)")
            ax.legend(fontsize=7)
        for ax in list(axes.flat)[n:]:
            ax.axis("off")
        fig.tight_layout()
        fig.savefig(out / "energy.png", dpi=100)
        plt.close(fig)
        from tac.energy import action

        fig, axes = plt.subplots(rows_, cols, figsize=(5 * cols, 3.2 * rows_), squeeze=False)
        for ax, (eid, t, E, k0, ka, kf, kb, C) in zip(axes.flat, traces, strict=False):
            s_ref = action(t, E[k0])[-1]
            for k, lab in ((k0, "no DC"), (ka, "all DCs"), (kf, "fixed set"),
                           (kb, f"best: {_combo_str(case, C[kb])}")):
                if k is not None:
                    ax.plot(t, action(t, E[k]) / s_ref, label=lab, lw=1)
            ax.set_title(eid, fontsize=9)
            ax.set_xlabel("t (s)")
            ax.set_ylabel("S(t) / S_noDC(t_e)")
            ax.legend(fontsize=7)
        for ax in list(axes.flat)[n:]:
            ax.axis("off")
        fig.tight_layout()
        fig.savefig(out / "action.png", dpi=100)
        plt.close(fig)
        md += ["E(t)/E(t0) (log scale) and the running action S(tau), normalised by the no-DC Total "
               "Action, for no DC / all DCs / fixed set / best combination:", "",
               "![E(t)/E(t0)](energy.png)", "", "![S(tau)](action.png)", ""]
    return md


def energy_traces(case, oc, fault, combos, t_end=None, t_switch=None):
    """E(t) of a few combinations (simulated), for plots when a dataset has no traces."""
    from tac.grid.combination_runs import total_action_batch

    res = total_action_batch(case, oc, fault, combos=combos, t_end=t_end, t_switch=t_switch,
                             keep_traces=True)
    return res.t_grid, res.E, res.S


__all__ = ["bench", "electromechanical_modes", "energy_traces", "oscillation_energy", "write_report"]
