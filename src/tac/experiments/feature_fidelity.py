"""`tac validate features`: does the shipped model decide the same whatever measures y0?

For each (OC, fault): the Total Action of every combination from the batch engine (the truth the
decisions are scored against), and y0 read three ways, each with the one feature definition of
:mod:`tac.grid.features`:

* ``batch``: the batch engine's bus angles after clearing;
* ``andes``: ANDES's, on its own integration of the same event;
* ``pmu``: the batch engine's angles through the PMU model: the C37.118-style estimator, Gaussian
  noise on every report (frequency) and on every pre-fault flow report, and the span shifted by
  -1, 0 or +1 report at random (a clearing instant seen one report early or late).

The model decides from each; per source: Spearman between the estimated and the simulated S
over the combinations, the regret of its pick (percent of the best S), and whether it picks what
it picks from the batch engine's y0.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from tac.errors import ConfigError, SimulationError
from tac.grid.features import PmuNoise

SOURCES = ("batch", "andes", "pmu")


@dataclass
class EventScore:
    oc: str
    fault: int
    y0: dict[str, np.ndarray | None] = field(default_factory=dict)
    pick: dict[str, int] = field(default_factory=dict)
    spearman: dict[str, float] = field(default_factory=dict)
    regret_pct: dict[str, float] = field(default_factory=dict)
    andes_error: str = ""
    shift: int = 0


def parse_ocs(case, spec: str) -> list:
    """``OC2,OC5`` (the case's named OCs) or ``random:N:seed`` (N sampled OCs from seed on)."""
    from tac.grid.factory import sample_oc

    if spec.startswith("random:"):
        try:
            _, n, seed = spec.split(":")
            n, seed = int(n), int(seed)
        except ValueError as exc:
            raise ConfigError(f"--ocs {spec!r}: expected random:<N>:<seed>") from exc
        return [sample_oc(case, seed + i) for i in range(n)]
    names = [v.strip() for v in spec.split(",") if v.strip()]
    if not names:
        raise ConfigError(f"--ocs {spec!r}: no OC named")
    return [case.oc(n) for n in names]


def andes_y0(case, eng, fault) -> np.ndarray:
    """y0 as ANDES measures it (pre-fault flows; y02 over the span after clearing)."""
    from tac.grid.features import FEATURES, pre_fault_features, y02_of_engine

    eng.reset()
    y01 = pre_fault_features(case, eng)
    eng.schedule_fault(fault)
    eng.advance_to(fault.t_clear)
    return np.concatenate([y01, y02_of_engine(case, eng, FEATURES)])


def pmu_y0(case, res, fault, noise: PmuNoise, rng: np.random.Generator) -> tuple[np.ndarray, int]:
    """y0 through the PMU model from a batch result's angles; returns (y0, span shift)."""
    from tac.grid.features import FEATURES

    return noise.y0(FEATURES, fault.t_clear, case.spec.f_nominal, res.y01, res.angles, rng)


def _score(model, S: np.ndarray, ok: np.ndarray, y0: np.ndarray) -> tuple[int, float, float]:
    from scipy.stats import spearmanr

    s_hat = model.predict_S(y0[None])[0]
    pick = int(np.argmin(np.where(ok, s_hat, np.inf)))
    best = float(np.min(S[ok]))
    rho = float(spearmanr(s_hat[ok], S[ok]).statistic)
    return pick, rho, 100.0 * (float(S[pick]) - best) / best


def validate_features(case, ocs, faults: list[int], model, noise: PmuNoise,
                      t_end: float | None = None, progress=None) -> list[EventScore]:
    from tac.grid.batch.run import BatchPlant, run_events
    from tac.grid.factory import make_engine
    from tac.grid.fault import Fault

    rng = np.random.default_rng(noise.seed)
    out = []
    for oc in ocs:
        plant = BatchPlant.build(case, oc)
        results = run_events(plant, faults, t_end=t_end, raise_pre=False)
        eng = make_engine("andes", case, oc)
        for f, res in zip(faults, results, strict=True):
            fault = Fault.for_case(case, f)
            ev = EventScore(plant.oc.name, f)
            out.append(ev)
            if "error" in res.info or not res.ok.any():
                ev.andes_error = "batch engine: " + res.info.get("error", "no combination ok")
                continue
            ev.y0["batch"] = np.concatenate([res.y01, res.y02])
            try:
                ev.y0["andes"] = andes_y0(case, eng, fault)
            except SimulationError as exc:
                ev.andes_error = str(exc)
            ev.y0["pmu"], ev.shift = pmu_y0(case, res, fault, noise, rng)
            for src, y0 in ev.y0.items():
                ev.pick[src], ev.spearman[src], ev.regret_pct[src] = _score(
                    model, res.S, res.ok, y0)
            if progress:
                progress(ev)
    return out


def summarise(scores: list[EventScore]) -> dict:
    summ: dict = {"events": len(scores)}
    for src in SOURCES:
        ev = [e for e in scores if src in e.pick]
        rho = np.array([e.spearman[src] for e in ev])
        reg = np.array([e.regret_pct[src] for e in ev])
        same = np.array([e.pick[src] == e.pick["batch"] for e in ev])
        y_rel = [np.linalg.norm(e.y0[src] - e.y0["batch"]) / np.linalg.norm(e.y0["batch"])
                 for e in ev]
        summ[src] = {"n": len(ev), "spearman_mean": float(rho.mean()) if len(ev) else np.nan,
                     "spearman_min": float(rho.min()) if len(ev) else np.nan,
                     "regret_mean_pct": float(reg.mean()) if len(ev) else np.nan,
                     "regret_max_pct": float(reg.max()) if len(ev) else np.nan,
                     "same_pick": float(same.mean()) if len(ev) else np.nan,
                     "y0_rel_diff_median": float(np.median(y_rel)) if len(ev) else np.nan}
    summ["andes_failed"] = [f"{e.oc}/f{e.fault}: {e.andes_error}" for e in scores
                            if e.andes_error]
    return summ


def last_line(summ: dict) -> str:
    a, p = summ["andes"], summ["pmu"]
    return (f"features spearman_andes={a['spearman_mean']:.3f} "
            f"regret_andes_mean={a['regret_mean_pct']:.3f} same_pick_andes={a['same_pick']:.3f} "
            f"spearman_pmu={p['spearman_mean']:.3f} regret_pmu_mean={p['regret_mean_pct']:.3f}")


def write_report(out: Path, scores: list[EventScore], summ: dict, command: str, meta: dict) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    rows = [{"oc": e.oc, "fault": e.fault, "shift": e.shift, "andes_error": e.andes_error,
             "pick": e.pick, "spearman": e.spearman, "regret_pct": e.regret_pct} for e in scores]
    (out / "features.json").write_text(json.dumps({"summary": summ, "events": rows, **meta},
                                                  indent=1))
    fig, ax = plt.subplots(1, 2, figsize=(11, 4))
    for i, src in enumerate(SOURCES):
        ev = [e for e in scores if src in e.pick]
        ax[0].scatter(np.full(len(ev), i) + np.linspace(-0.2, 0.2, max(1, len(ev))),
                      [e.spearman[src] for e in ev], s=12)
        ax[1].scatter(np.full(len(ev), i) + np.linspace(-0.2, 0.2, max(1, len(ev))),
                      [e.regret_pct[src] for e in ev], s=12)
    for a, title in zip(ax, ("Spearman (estimated vs simulated S)", "regret of the pick (%)"),
                        strict=True):
        a.set_xticks(range(len(SOURCES)), [f"y0 from {s}" for s in SOURCES])
        a.set_title(title)
        a.grid(alpha=0.3)
    ax[0].axhline(0.95, color="k", lw=0.8, ls="--")
    ax[1].axhline(1.0, color="k", lw=0.8, ls="--")
    fig.tight_layout()
    fig.savefig(out / "features.png", dpi=110)
    plt.close(fig)
    lines = [f"# Features across the measurement chain: {meta['case']}", "",
             f"Command: `{command}`", "",
             f"Model `{meta['model']}` (features `{meta['features']}`); OCs {meta['ocs']}; faults "
             f"{meta['faults']}; S of every combination from the batch engine; PMU model: "
             f"{meta['noise']}.", "",
             "| y0 from | events | Spearman mean | Spearman min | regret mean % | regret max % "
             "| same pick as batch | y0 rel. diff (median) |",
             "|---|---|---|---|---|---|---|---|"]
    for src in SOURCES:
        s = summ[src]
        lines.append(f"| {src} | {s['n']} | {s['spearman_mean']:.3f} | {s['spearman_min']:.3f} "
                     f"| {s['regret_mean_pct']:.3f} | {s['regret_max_pct']:.3f} "
                     f"| {s['same_pick']:.3f} | {s['y0_rel_diff_median']:.4f} |")
    lines += ["", f"ANDES failed on {len(summ['andes_failed'])} of {summ['events']} events:", ""]
    lines += [f"- {w}" for w in summ["andes_failed"]] or ["- none"]
    lines += ["", "![decisions per y0 source](features.png)", "", last_line(summ), ""]
    (out / "features.md").write_text("\n".join(lines))


def cmd_validate_features(a) -> int:
    import shlex
    import sys

    from tqdm import tqdm

    from tac.grid.case import load_case
    from tac.learn.artifact import load_model

    case = load_case(a.case)
    model = load_model(a.model or f"models/{case.case_id}/default", case_hash=case.hash,
                       dc_ids=case.dc_ids)
    faults = ([int(f) for f in a.faults.split(",")] if a.faults else case.fault_buses)
    noise = PmuNoise.from_pmu_config(a.pmu_config, seed=a.seed)
    if a.noise_hz is not None:
        noise.frequency_hz = a.noise_hz
    t0 = time.time()
    ocs = parse_ocs(case, a.ocs)
    bar = tqdm(total=len(ocs) * len(faults), desc="validate features", unit="event")
    scores = validate_features(case, ocs, faults, model, noise, t_end=a.t_end,
                               progress=lambda ev: bar.update(1))
    bar.close()
    summ = summarise(scores)
    out = Path(a.out or f"reports/features/{case.case_id}")
    command = "tac validate features " + shlex.join(sys.argv[3:] if sys.argv[1:3] == [
        "validate", "features"] else sys.argv[1:])
    meta = {"case": case.case_id, "model": model.model_id, "features": model.features,
            "ocs": [o.name for o in ocs], "faults": faults, "wall_s": time.time() - t0,
            "noise": f"frequency noise {noise.frequency_hz:g} Hz per report, flow noise "
                     f"{noise.flow_mw:g} MW per report ({noise.prefault_reports} averaged), "
                     f"span shifted by up to +-{noise.jitter_reports} report, seed {noise.seed}"}
    write_report(out, scores, summ, command, meta)
    for src in SOURCES:
        s = summ[src]
        print(f"{src:5s}: {s['n']} events, Spearman mean {s['spearman_mean']:.3f} "
              f"(min {s['spearman_min']:.3f}), regret mean {s['regret_mean_pct']:.3f} % "
              f"(max {s['regret_max_pct']:.3f} %), same pick as batch {s['same_pick']:.3f}")
    print(f"ANDES failed on {len(summ['andes_failed'])} of {summ['events']} events; "
          f"report: {out / 'features.md'}")
    print(last_line(summ))
    return 0


def register(cli) -> None:
    v = cli.command("validate", "features", help="the shipped model's decisions from y0 measured "
                    "by the batch engine, ANDES and the PMU model, scored against simulated S",
                    func=cmd_validate_features)
    v.add_argument("--case", required=True)
    v.add_argument("--ocs", default="random:2:9137",
                   help="OC names (comma list) or random:<N>:<seed> (default random:2:9137)")
    v.add_argument("--faults", default=None, help="fault buses, comma list (default: the case's)")
    v.add_argument("--model", default=None, help="default models/<case>/default")
    v.add_argument("--pmu-config", default="config/pmu/impaired.yaml",
                   help="PMU impairments for the PMU model's noise (default impaired.yaml)")
    v.add_argument("--noise-hz", type=float, default=None, help="override the frequency noise")
    v.add_argument("--seed", type=int, default=0, help="noise and jitter seed")
    v.add_argument("--t-end", type=float, default=None, help="horizon (default the case's)")
    v.add_argument("--out", default=None, help="report folder (default reports/features/<case>)")
