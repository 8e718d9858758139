"""`tac validate linearisation`: MBC's batch-engine linearisation against ANDES EIG.

Per OC and status (every DC off, every DC on): the inter-area modes of ANDES's ``A(q)`` (the
electromechanical modes, speed and angle participation >= ``EM_SHARE``, 0.1-2 Hz, whose leading
and leading antiphase machines lie in different areas: :func:`tac.design.dcs.classify`), each
matched to the nearest eigenvalue of the batch model's ``A(q)``: relative eigenvalue error and
damping-ratio difference; the same with the batch model's anti-windup states that sit on a limit
at the equilibrium frozen, as ANDES EIG has them (``frozen``). Per event of a data set: MBC's pick
with each linearisation (ANDES's where its run works). Writes ``README.md``, ``linearisation.png`` and ``linearisation.json``.
"""

from __future__ import annotations

import json
import shlex
import sys
import time
from pathlib import Path

import numpy as np

from tac.errors import ArtifactError, ConfigError

EM_SHARE = 0.3  # speed + angle share of a mode's participation: electromechanical
F_BAND = (0.1, 2.0)  # Hz
MU_TOL = 0.01  # relative eigenvalue error
ZETA_TOL = 0.005  # damping ratio (0.5 points)


def _areas(ss) -> dict[int, int]:
    return {int(b): int(a) for b, a in zip(ss.Bus.idx.v, ss.Bus.area.v, strict=True)}


def inter_area_modes(lm, machine_buses: list[int], areas: dict[int, int]) -> list[int]:
    """Indices (into ``lm.mu``) of the inter-area electromechanical modes, Im > 0."""
    import scipy.linalg as sl

    from tac.design.dcs import classify
    from tac.design.openloop import Mode

    mu, W, V = sl.eig(lm.A, left=True, right=True)
    P = np.abs(V * W.conj())
    P = P / P.sum(axis=0, keepdims=True)
    em_rows = [i for i, n in enumerate(lm.x_names) if n.split()[0] in ("omega", "delta")
               and n.split()[1] == "GENROU"]
    share = P[em_rows].sum(axis=0)
    out = []
    f = np.abs(mu.imag) / (2 * np.pi)
    for i in np.flatnonzero((mu.imag > 0) & (f > F_BAND[0]) & (f < F_BAND[1])
                            & (share >= EM_SHARE)):
        v = V[lm.omega_idx, i]
        big = v[np.argmax(np.abs(v))]
        mode = Mode(int(i), complex(mu[i]), {int(b): complex(x / big)
                                             for b, x in zip(machine_buses, v, strict=True)})
        if classify(mode, areas)[0] == "inter-area":
            out.append(complex(mu[i]))
    return out


def zeta(mu: complex) -> float:
    return float(-mu.real / abs(mu))


def compare_modes(case, oc, statuses: dict[str, np.ndarray]) -> list[dict]:
    """One row per (status, ANDES inter-area mode): the matched batch eigenvalue and errors."""
    from tac.mbc.linear import BatchLinearizer, Linearizer

    andes = Linearizer(case, oc)
    batch = BatchLinearizer(case, oc, plant=None)
    frozen = BatchLinearizer(case, oc, plant=batch.plant, frozen=True)
    from tac.grid.batch.linearise import at_limit_rows, state_names

    names = state_names(batch.plant.model)
    at_limit = [names[i] for i in at_limit_rows(batch.plant.model)]
    ss = andes.engine.ss
    buses = [int(b) for b in andes.engine.machine_buses]
    areas = _areas(ss)
    rows = []
    for name, q in statuses.items():
        la = andes.model(q)
        row = []
        for mu in inter_area_modes(la, buses, areas):
            row.append({"oc": oc.name, "status": name, "andes": [mu.real, mu.imag],
                        "freq_hz": abs(mu.imag) / (2 * np.pi), "zeta_andes": zeta(mu),
                        "at_limit": at_limit})
        for tag, lin in (("", batch), ("_frozen", frozen)):
            lb = lin.model(q)
            mb = lb.mu[lb.mu.imag > 0]
            for r in row:
                mu = complex(*r["andes"])
                j = int(np.argmin(np.abs(mb - mu)))
                r.update({f"batch{tag}": [float(mb[j].real), float(mb[j].imag)],
                          f"zeta_batch{tag}": zeta(complex(mb[j])),
                          f"rel_err{tag}": float(abs(mb[j] - mu) / abs(mu)),
                          f"dzeta{tag}": zeta(complex(mb[j])) - zeta(mu)})
        rows += row
    return rows


def _andes_rows(path: str, case, linearisation: str = "andes") -> dict[str, dict]:
    """Rows of MBC with one linearisation, keyed ``OC__fBUS``: a ``tac experiment paper`` cache
    (results/mbc_cache.json; ``--mbc-linearisation``) or the JSON list of ``tac mbc compare
    --out``."""
    flag = f"--{linearisation}-rows"
    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"{flag} {path}: file not found")
    try:
        raw = json.loads(p.read_text())
    except json.JSONDecodeError as exc:
        raise ArtifactError(f"{flag} {path}: not JSON ({exc})") from exc
    if isinstance(raw, dict):
        if raw.get("case_hash") != case.hash:
            raise ArtifactError(f"{flag} {path}: made for another case (hash "
                                f"{raw.get('case_hash')}, not {case.hash})")
        if raw.get("linearisation", "andes") != linearisation:
            raise ArtifactError(f"{flag} {path}: made with the "
                                f"{raw.get('linearisation', 'andes')} linearisation, not "
                                f"{linearisation}")
        return dict(raw["rows"])
    return {f"{r['oc']}__f{r['fault_bus']}": r for r in raw}


def compare_picks(data: str, ocs, andes_rows: dict | None, progress: bool,
                  batch_rows: dict | None = None) -> list[dict]:
    """Per event: MBC's pick with the batch linearisation and with ANDES's (each computed here on
    ``ocs`` unless ``batch_rows`` / ``andes_rows`` hold them)."""
    from tac.mbc.evaluate import compare_with_dataset

    if batch_rows is None:
        batch = compare_with_dataset(data, ocs=ocs, statuses=False, progress=progress,
                                     linearisation="batch")
    else:
        batch = []
        for key, r in sorted(batch_rows.items()):
            oc, bus = key.split("__f")
            if oc in ocs:
                batch.append({"oc": oc, "fault_bus": int(bus), **r})
    if andes_rows is None:
        andes_rows = {f"{r['oc']}__f{r['fault_bus']}": r for r in compare_with_dataset(
            data, ocs=ocs, statuses=False, progress=progress, linearisation="andes")}
    out = []
    for r in batch:
        key = f"{r['oc']}__f{r['fault_bus']}"
        a = andes_rows.get(key)
        row = {"event": key, "batch": r.get("mbc"), "batch_failed": r.get("failed"),
               "oc": r["oc"],
               "regret_batch_pct": r.get("regret_pct")}
        if a is None:
            row["andes_failed"] = "not computed"
        elif "mbc" not in a:
            row["andes_failed"] = a.get("failed", "no pick")
        else:
            row.update({"andes": a["mbc"], "regret_andes_pct": a.get("regret_pct"),
                        "tas_andes": a.get("tas"), "tas_batch": r.get("tas")})
        out.append(row)
    return out


def _within(modes: list[dict], tag: str = "") -> dict:
    rel = np.array([m[f"rel_err{tag}"] for m in modes if f"rel_err{tag}" in m])
    dz = np.abs([m[f"dzeta{tag}"] for m in modes if f"dzeta{tag}" in m])
    return {f"modes_within{tag}": int(np.sum((rel <= MU_TOL) & (dz <= ZETA_TOL))),
            f"max_rel_err_pct{tag}": float(100 * rel.max()) if len(rel) else float("nan"),
            f"max_dzeta_points{tag}": float(100 * dz.max()) if len(dz) else float("nan")}


def summarise(modes: list[dict], picks: list[dict]) -> dict:
    both = [p for p in picks if "andes" in p and p["batch"] is not None]
    return {
        "n_modes": len(modes), **_within(modes), **_within(modes, "_frozen"),
        "n_events": len(picks), "batch_picks": sum(p["batch"] is not None for p in picks),
        "andes_picks": len(both), "same_pick": sum(p["andes"] == p["batch"] for p in both),
        "ocs": sorted({m["oc"] for m in modes}),
    }


def last_line(s: dict) -> str:
    fz = (f" ({s['modes_within_frozen']}/{s['n_modes']} with the limits frozen as ANDES has "
          f"them)" if "modes_within_frozen" in s and s["n_modes"] else "")
    return (f"linearisation {s['modes_within']}/{s['n_modes']} inter-area modes within "
            f"{100 * MU_TOL:g} % and {100 * ZETA_TOL:g} points (max {s['max_rel_err_pct']:.3f} %, "
            f"{s['max_dzeta_points']:.3f} points){fz}; same MBC pick {s['same_pick']}/"
            f"{s['andes_picks']} events where ANDES works; batch MBC picks on {s['batch_picks']}/"
            f"{s['n_events']} events")


def _src(path: str | None) -> str:
    return f"read from `{path}`" if path else "computed by this command"


def write_report(out: Path, modes: list[dict], picks: list[dict], summ: dict, command: str,
                 meta: dict) -> Path:
    from tac.experiments.paper.plots import plt as _plt

    out.mkdir(parents=True, exist_ok=True)
    (out / "linearisation.json").write_text(json.dumps(
        {"summary": summ, "modes": modes, "picks": picks, **meta}, indent=1))
    plt = _plt()
    fig, ax = plt.subplots(1, 2, figsize=(11, 4.2))
    for st, mk in (("all off", "o"), ("all on", "^")):
        ms = [m for m in modes if m["status"] == st]
        ax[0].scatter([100 * m["zeta_andes"] for m in ms], [m["freq_hz"] for m in ms],
                      marker=mk, facecolors="none", edgecolors="tab:blue", label=f"ANDES, {st}")
        ax[0].scatter([100 * m["zeta_batch"] for m in ms],
                      [m["batch"][1] / (2 * np.pi) for m in ms], marker=".", color="tab:red",
                      label=f"batch, {st}" if st == "all on" else "batch")
    ax[0].set_xlabel("damping ratio (%)")
    ax[0].set_ylabel("frequency (Hz)")
    ax[0].set_title(f"inter-area modes, {len(summ['ocs'])} OCs")
    ax[0].legend(fontsize=8)
    ax[0].grid(alpha=0.3)
    ax[1].scatter([100 * m["rel_err"] for m in modes], [100 * abs(m["dzeta"]) for m in modes],
                  s=12, label="MBC's batch A(q)")
    fz = [m for m in modes if "rel_err_frozen" in m]
    ax[1].scatter([100 * m["rel_err_frozen"] for m in fz],
                  [100 * abs(m["dzeta_frozen"]) for m in fz], s=8, marker="x",
                  color="tab:orange", label="limits frozen as in EIG")
    ax[1].legend(fontsize=8, loc="lower right")
    ax[1].axvline(100 * MU_TOL, color="k", ls="--", lw=0.8)
    ax[1].axhline(100 * ZETA_TOL, color="k", ls="--", lw=0.8)
    ax[1].set_xscale("log")
    ax[1].set_yscale("log")
    ax[1].set_xlabel("|mu_batch - mu_ANDES| / |mu_ANDES| (%)")
    ax[1].set_ylabel("|zeta_batch - zeta_ANDES| (points)")
    ax[1].set_title("batch vs ANDES (dashed: the tolerances)")
    ax[1].grid(alpha=0.3, which="both")
    fig.tight_layout()
    fig.savefig(out / "linearisation.png", dpi=110)
    plt.close(fig)
    diff = [p for p in picks if "andes" in p and p["andes"] != p["batch"]]
    no_andes = [p for p in picks if "andes" not in p]
    L = [f"# MBC's linearisation: batch engine vs ANDES EIG, {meta['case']}", "",
         f"Command: `{command}`", "",
         f"Batch: `A(q)` the torch autograd Jacobian of the batch model's right-hand side at the "
         f"equilibrium, fault off (the post-clearing network), the algebraic variables eliminated "
         f"inside the model, each DC's loop term added with its q "
         f"(`tac.grid.batch.linearise`); x0 from the batch engine's own fault run. ANDES: EIG's "
         f"`A = fx - fy gy^-1 gx`, x0 from its TDS. Modes: the inter-area electromechanical "
         f"modes of ANDES's A(q) (speed + angle participation >= {EM_SHARE:g}, "
         f"{F_BAND[0]:g}-{F_BAND[1]:g} Hz, leading and antiphase machines in different areas), "
         f"every DC off and every DC on, each matched to the nearest batch eigenvalue. Picks: "
         f"`{meta['data']}`, MBC with the data protocol (x0 at t_switch, horizon to t_end); "
         f"ANDES's picks {_src(meta.get('andes_rows'))}, the batch ones "
         f"{_src(meta.get('batch_rows'))}. "
         f"Wall time {meta['wall_s']:.0f} s.", "",
         "| OCs | status | modes | within 1 % and 0.5 points | max rel. error % | max dzeta "
         "points | limits frozen: within | max rel. error % | max dzeta points |",
         "|---|---|---:|---:|---:|---:|---:|---:|---:|"]
    for oc_set in (summ["ocs"], *[[o] for o in meta.get("limited_ocs", [])]):
        for st in ("all off", "all on"):
            ms = [m for m in modes if m["status"] == st and m["oc"] in oc_set]
            if not ms:
                continue
            w, wf = _within(ms), _within(ms, "_frozen")
            label = f"all {len(oc_set)}" if oc_set is summ["ocs"] else oc_set[0]
            L.append(f"| {label} | {st} | {len(ms)} | {w['modes_within']} | "
                     f"{w['max_rel_err_pct']:.3f} | {w['max_dzeta_points']:.3f} | "
                     f"{wf['modes_within_frozen']} | {wf['max_rel_err_pct_frozen']:.3f} | "
                     f"{wf['max_dzeta_points_frozen']:.3f} |")
    if meta.get("limited_ocs"):
        lim = {m["oc"]: m["at_limit"] for m in modes if m["oc"] in meta["limited_ocs"]}
        ws = meta.get("wind_scale", {})
        L += ["", "At " + "; ".join(f"{o} (wind scale {ws.get(o, float('nan')):g}; {len(v)} "
                                    f"anti-windup states on a limit at the equilibrium: "
                                    f"{', '.join(v[:3])}{' ...' if len(v) > 3 else ''})"
                                    for o, v in sorted(lim.items()))
              + " the converters sit on a power limit. ANDES EIG freezes such a state, so a DC there has no loop in "
              "its A(q); MBC's batch linearisation differentiates from inside the limit, as the "
              "nonlinear model moves off it (such a converter still answers a positive "
              "modulation), and its damping with the DCs on differs from ANDES's there. With "
              "those states frozen (`frozen`, the columns on the right) the batch modes match "
              "ANDES's there too: the difference is that convention alone."]
    L += ["", f"MBC picks: {summ['batch_picks']} of {summ['n_events']} events with the batch "
          f"linearisation; ANDES's on {summ['andes_picks']}; the same pick on "
          f"{summ['same_pick']} of those {summ['andes_picks']}"]
    if diff:
        by_oc: dict[str, int] = {}
        for p in diff:
            by_oc[p["oc"]] = by_oc.get(p["oc"], 0) + 1
        reg_b = np.mean([p["regret_batch_pct"] for p in diff])
        reg_a = np.mean([p["regret_andes_pct"] for p in diff])
        L[-1] += (f"; the {len(diff)} others are at " + ", ".join(
            f"{o} ({n})" for o, n in sorted(by_oc.items())) + f", where the simulated regret "
            f"of the batch pick is {reg_b:.2f} % on average against {reg_a:.2f} % for ANDES's")
    L[-1] += "."
    L.append("")
    if diff:
        L += ["Events where the picks differ (code; simulated regret of each pick):", "",
              "| event | batch | ANDES | regret batch % | regret ANDES % |", "|---|---:|---:|---:|---:|"]
        L += [f"| {p['event']} | {p['batch']} | {p['andes']} | {p['regret_batch_pct']:.2f} | "
              f"{p['regret_andes_pct']:.2f} |" for p in diff]
        L.append("")
    if no_andes:
        L.append(f"No ANDES pick on {len(no_andes)} events: " + "; ".join(
            f"{p['event']} ({p['andes_failed']})" for p in no_andes[:8])
            + (" ..." if len(no_andes) > 8 else "") + ".")
        L.append("")
    L += ["![modes and errors](linearisation.png)", "", last_line(summ), ""]
    path = out / "README.md"
    path.write_text("\n".join(L))
    return path


def cmd_validate_linearisation(a) -> int:
    from tac.data.dataset import Dataset
    from tac.errors import TacError
    from tac.grid.case import load_case
    from tac.grid.oc import OperatingCondition

    t0 = time.time()
    try:
        ds = Dataset.open(a.data)
    except TacError as exc:
        raise ConfigError(f"--data {a.data}: {exc}") from exc
    case = load_case(ds.meta.case_name)
    if a.case and load_case(a.case).hash != case.hash:
        raise ConfigError(f"--case {a.case}: the data set {a.data} was made for "
                          f"{ds.meta.case_name}")
    ev_ocs = {e.oc["name"]: e.oc for e in ds.events()}
    names = list(ev_ocs) if a.ocs == "all" else [o for o in a.ocs.split(",") if o]
    bad = [o for o in names if o not in ev_ocs]
    if bad:
        raise ConfigError(f"--ocs {a.ocs!r}: {bad} not in the data set ({sorted(ev_ocs)})")
    andes_rows = _andes_rows(a.andes_rows, case) if a.andes_rows else None
    batch_rows = _andes_rows(a.batch_rows, case, "batch") if a.batch_rows else None
    n_c = len(case.dc_ids)
    statuses = {"all off": np.zeros(n_c), "all on": np.ones(n_c)}
    modes = []
    for name in names:
        modes += compare_modes(case, OperatingCondition.from_dict(ev_ocs[name]), statuses)
    picks = compare_picks(a.data, names, andes_rows, progress=not a.quiet, batch_rows=batch_rows)
    summ = summarise(modes, picks)
    limited = sorted({m["oc"] for m in modes if m["rel_err"] > MU_TOL or abs(m["dzeta"]) > ZETA_TOL
                      if m["rel_err_frozen"] <= MU_TOL and abs(m["dzeta_frozen"]) <= ZETA_TOL})
    argv = sys.argv[3:] if sys.argv[1:3] == ["validate", "linearisation"] else sys.argv[1:]
    command = "tac validate linearisation " + shlex.join(argv)
    meta = {"case": case.case_id, "case_hash": case.hash, "data": str(a.data),
            "andes_rows": a.andes_rows, "batch_rows": a.batch_rows, "limited_ocs": limited,
            "wind_scale": {o: float(ev_ocs[o].get("wind_scale", 1.0)) for o in names},
            "wall_s": time.time() - t0}
    out = Path(a.out or f"reports/mbc/linearisation_{case.case_id}")
    path = write_report(out, modes, picks, summ, command, meta)
    print(f"report: {path}")
    print(last_line(summ))
    return 0


def register(cli) -> None:
    v = cli.command("validate", "linearisation", func=cmd_validate_linearisation,
                    help="MBC's batch-engine linearisation vs ANDES EIG: inter-area modes per OC "
                         "and the MBC pick per event")
    v.add_argument("--case", default=None, help="the data set's case (checked)")
    v.add_argument("--data", required=True, help="data set folder (tac data generate)")
    v.add_argument("--ocs", default="all", help="OC names, comma list, or all (default)")
    v.add_argument("--andes-rows", default=None,
                   help="ANDES-linearisation MBC rows to compare the picks with (a paper "
                        "report's results/mbc_cache.json made with --mbc-linearisation andes, "
                        "or `tac mbc compare --out` JSON); default: computed here")
    v.add_argument("--batch-rows", default=None,
                   help="batch-linearisation MBC rows (a paper report's results/mbc_cache.json "
                        "made with --mbc-linearisation batch); default: computed here")
    v.add_argument("--out", default=None,
                   help="report folder (default reports/mbc/linearisation_<case>)")
    v.add_argument("--quiet", action="store_true")
