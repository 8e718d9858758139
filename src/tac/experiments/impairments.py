"""`tac validate impairments`: the graph's own chain, offline, under the PMU scenarios (issue 27).

Per event (OC, fault) of a data set made with the batch engine (bus angles kept):

1. the plant (tac.runtime.plant.PlantRunner on the batch engine, as grid_sim runs it, every PMU
   of the case) is stepped once from t = 0 through the fault to ``t_clear + RUN_AFTER_CLEAR_S``;
   every truth it hands its PMU fleet is recorded (:class:`Recording`);
2. per scenario (tac.pmu.scenarios), the recording is replayed into a PMU fleet with that
   scenario's impairments (tac.pmu, same seeds as the closed-loop campaign: ``seed + fault
   bus``), so the impaired samples are those the plant would publish at each step;
3. each step's samples go to the supervisor (tac.repair.app.SupervisorApp.on_tick: the lockstep
   driver of the node, alignment and repair), its frames and the plant's events to the capture
   (tac.runtime.capture.FeatureCapture, as the coordinator builds it; events first, as the
   coordinator node does per tick);
4. the model decides (tac.coordinate.Coordinator, the coordinator's decision code, every DC in
   service); no y0 by the end of the run is no decision: every DC stays off (combination 0).

Each decision is scored against the data set's S of every combination (switched at the case's
t_switch) and against the fixed set switched on before the fault (batch engine,
``run_events(pre_combo=fixed)``). Capture variants (``--variants``) are measured side by side
on the same frames (tac.runtime.capture.CAPTURES; the first is the coordinator's default
``y0_capture``): ``frames`` (the capture before issue 27: every value of the span, repaired
ones included), ``measured`` (y0 from measured values only, repaired values only where a
channel has none), then the steps ``+stuck``, ``+proxy``, ``+extend``, ``+fill`` (the thin-data
guard), ``+deskew`` (tac.runtime.capture.STEPS). The report also holds the diagnosis: how far
each scenario's y01 and y02 are
from the clean (data set) y0, and how much of that is the supervisor's repair.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from tac.errors import ConfigError
from tac.runtime import capture
from tac.runtime.capture import APPLIED_EVENT, CAPTURES, CLEARED_EVENT, capture_for, first_y0

RUN_AFTER_CLEAR_S = 0.6  #: s of plant after clearing (the span's frames are out by ~0.25 s)
VARIANTS = CAPTURES  #: tac.runtime.capture's, the coordinator's (y0_capture) first
CLEAN = "clean"  #: the data set's y0


@dataclass
class Recording:
    """What a PlantRunner handed its PMU fleet for one event: ("s", t, truth) measure, ("d", t)
    deliver (end of a plant step), ("e", t, kind, t_event) a fault event announced at that step."""

    ops: list = field(default_factory=list)
    t0: float = 0.0


class _Recorder:
    """Stands in for PlantRunner.fleet: records every call, passes it on."""

    def __init__(self, fleet, rec: Recording) -> None:
        self.fleet, self.rec = fleet, rec
        self.streams = fleet.streams

    def step(self, t_now, truth):
        self.rec.ops.append(("s", t_now, dict(truth)))
        return self.fleet.step(t_now, truth)

    def deliver(self, now):
        self.rec.ops.append(("d", now))
        return self.fleet.deliver(now)


def record_event(case, engine, fault, until: float) -> Recording:
    """Step the plant (clean PMUs) through ``fault`` to ``until``, recording the PMU truths."""
    from tac.runtime.plant import PlantRunner, fleet_configs

    engine.reset()
    plant = PlantRunner(case, engine, fleet_configs(case, ""), engine.dt)
    rec = Recording(t0=engine.t)
    plant.fleet = _Recorder(plant.fleet, rec)
    plant.schedule_fault(fault)
    while plant.t < until - 1e-9:
        out = plant.step()
        for ev in out.events:
            rec.ops.append(("e", out.t, ev.kind, ev.t))
    return rec


def replay(rec: Recording, case, impairments: dict, captures: dict, lag: float = 0.1,
           method: str = "minimal-error") -> dict:
    """The recording through a PMU fleet with ``impairments``, the supervisor (lockstep driver)
    and each capture of ``captures`` (name -> FeatureCapture). Returns per capture the
    CapturedY0 (or None) and the frames of y02's span (for the diagnosis)."""
    from tac.pmu import PmuFleet
    from tac.repair import Supervisor, SupervisorConfig
    from tac.repair.app import SupervisorApp
    from tac.runtime.plant import APPLIED, fleet_configs

    cfgs = fleet_configs(case, impairments)
    fleet = PmuFleet(cfgs, t0=rec.t0)
    sup = Supervisor(SupervisorConfig.for_pmus(cfgs, fps=cfgs[0].fps, lag=lag, method=method))
    app = SupervisorApp(sup, {c.pmu_id: c for c in cfgs})
    got: dict = {k: None for k in captures}
    frames: list = []
    pending: list = []  # events of the step being delivered
    for op in rec.ops:
        if op[0] == "s":
            fleet.step(op[1], op[2])
        elif op[0] == "e":
            pending.append(op)
        else:
            t = op[1]
            samples = fleet.deliver(t)
            effects = app.on_tick(samples, t)
            step_events, pending = pending, []
            # the plant's events of a step come with that step (announced after stepping)
            inputs = [("event", APPLIED_EVENT if kind == APPLIED else CLEARED_EVENT, te)
                      for _, _, kind, te in step_events]
            for e in effects:
                f = getattr(e, "record", None)
                if not hasattr(f, "channels"):
                    continue
                frames.append(f)
                inputs.append(("frame", f.time, dict(zip(f.channels, f.values, strict=True)),
                               dict(zip(f.channels, (int(q) for q in f.quality), strict=True))))
            for name, cap in captures.items():
                r = first_y0(cap, inputs)
                if r is not None and got[name] is None:
                    got[name] = r
    return {"captured": got, "frames": frames, "stats": sup.diagnostics()}


# -- the data --------------------------------------------------------------------------------
def dataset_for(case, ocs, faults: list[int], data: str | None, progress: bool = True):
    """The data set of these OCs and faults (bus angles kept): ``data`` if given (it must hold
    them), else made with the batch engine (tac.data.generate, one worker) under data/."""
    from tac.data.dataset import Dataset

    if data is None:
        from tac.data.generate import generate

        tag = "-".join(sorted({o.name for o in ocs}))[:80]
        data = f"data/impairments/{case.case_id}-{tag}"
        generate(case, data, ocs, faults, engine="batch", workers=1, threads=1,
                 progress=progress)
    ds = Dataset.open(data)
    if ds.meta.case_hash != case.hash:
        raise ConfigError(f"{data}: a data set of another plant (case hash {ds.meta.case_hash},"
                          f" this case {case.hash})")
    by = {}
    for ev in ds.events():
        by[(ev.oc["name"], int(ev.fault["bus"]))] = ev
    want = [(o.name, b) for o in ocs for b in faults]
    missing = [k for k in want if k not in by]
    failed = {(f["oc"]["name"], int(f["fault"]["bus"])) for f in ds.failures()}
    lack = [k for k in missing if k not in failed]
    if lack:
        raise ConfigError(f"{data}: no event for {lack[:4]}{' ...' if len(lack) > 4 else ''}; "
                          "make it with tac data generate --engine batch")
    return data, [by[k] for k in want if k in by], sorted(failed & set(want))


def fixed_pre(case, oc, faults: list[int], cache: Path) -> dict[int, float]:
    """S of the fixed set switched on before the fault, per fault (batch engine; cached)."""
    from tac.grid.batch.run import BatchPlant, run_events

    key = f"{oc.name}"
    saved = json.loads(cache.read_text()) if cache.exists() else {}
    have = saved.get(key, {})
    todo = [f for f in faults if str(f) not in have]
    if todo:
        fixed = np.array([d in case.spec.fixed_set for d in case.dc_ids], np.uint8)
        res = run_events(BatchPlant.build(case, oc), todo, fixed[None], pre_combo=fixed,
                         raise_pre=False)
        for f, r in zip(todo, res, strict=True):
            have[str(f)] = float(r.S[0]) if r.ok[0] else float("nan")
        saved[key] = have
        cache.write_text(json.dumps(saved, indent=1))
    return {f: have[str(f)] for f in faults}


# -- the evaluation --------------------------------------------------------------------------
def make_captures(case, model, variants) -> dict:
    for v in variants:
        if v not in VARIANTS:
            raise ConfigError(f"--variants: {v!r} unknown; known: {', '.join(VARIANTS)}")
    return {v: capture_for(model, case, v) for v in variants}


def span_diagnosis(frames, cap, gen_ch, ref_ch) -> dict:
    """Of y02's span: the frames, and the share of its generator / reference values that the
    supervisor repaired (or left missing)."""
    lo, hi = cap.span()
    sp = [f for f in frames if lo + 1e-6 < f.time <= hi + 1e-6]
    if not sp:
        return {"span_frames": 0, "repaired_share": float("nan")}
    idx = [sp[0].channels.index(c) for c in [*gen_ch, ref_ch]]
    q = np.array([[int(f.quality[i]) for i in idx] for f in sp])
    return {"span_frames": len(sp), "repaired_share": float(np.mean(q > 1)),
            "incomplete_frames": int(sum(not np.all(np.isfinite(f.values[idx])) for f in sp))}


def evaluate(case, model, events, s_fixed: dict, scenarios, variants, seed: int,
             progress=None) -> list[dict]:
    """One row per (event, scenario): y0 and decision per capture variant, and the clean one."""
    from tac.coordinate import Coordinator
    from tac.grid.factory import make_engine
    from tac.grid.fault import Fault

    coord = Coordinator(model, threads=1)
    n_c = len(model.dc_ids)
    mask = [True] * n_c
    rows = []
    engines: dict[str, object] = {}
    for ev in events:
        from tac.grid.oc import OperatingCondition

        oc = OperatingCondition.from_dict(ev.oc)
        if oc.name not in engines:
            engines.clear()
            engines[oc.name] = make_engine("batch", case, oc)
        eng = engines[oc.name]
        bus = int(ev.fault["bus"])
        fault = Fault.for_case(case, bus)
        rec = record_event(case, eng, fault, fault.resolved(case).t_clear + RUN_AFTER_CLEAR_S)
        S, ok = np.asarray(ev.S, float), np.asarray(ev.ok, bool)
        best = float(np.min(S[ok]))
        clean_y0 = np.concatenate([ev.y01, ev.y02])
        clean_pick = coord.decide(clean_y0, mask).code
        base = {"oc": oc.name, "fault": bus, "best": best, "S_fixed_pre": s_fixed[(oc.name, bus)],
                "clean_pick": clean_pick, "clean_S": float(S[clean_pick]),
                "clean_y0": clean_y0.tolist()}
        for sc in [None, *scenarios]:
            name = "unimpaired" if sc is None else sc.name
            imp = {} if sc is None else sc.fleet(case, seed + bus)
            caps = make_captures(case, model, variants)
            out = replay(rec, case, imp, caps)
            row = {**base, "scenario": name, "victims": [] if sc is None else
                   sc.victims(case, seed + bus), "variants": {}}
            first = next(iter(caps.values()))
            row.update(span_diagnosis(out["frames"], first, first.gen_ch, first.ref_ch))
            for v, got in out["captured"].items():
                if got is None:
                    pick, y0 = 0, None  # no decision: every DC stays off
                else:
                    y0 = got.y0
                    pick = coord.decide(y0, mask).code
                row["variants"][v] = {
                    "decided": got is not None, "pick": pick, "S": float(S[pick]),
                    "y0": None if y0 is None else [float(x) for x in y0],
                    "partial": list(got.partial_channels) if got else [],
                    "unmeasured": list(got.unmeasured_channels) if got else [],
                    "filled": list(got.filled_channels) if got else []}
            rows.append(row)
            if progress:
                progress(row)
    return rows


def _rel(a, b) -> float:
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.linalg.norm(a - b) / max(np.linalg.norm(b), 1e-12))


def summarise(rows: list[dict], n_tl: int, variants) -> list[dict]:
    out = []
    for name in dict.fromkeys(r["scenario"] for r in rows):
        rs = [r for r in rows if r["scenario"] == name]
        for v in variants:
            vs = [r["variants"][v] for r in rs]
            same = [x["pick"] == r["clean_pick"] for x, r in zip(vs, rs, strict=True)]
            reg = [100 * (x["S"] - r["best"]) / r["best"] for x, r in zip(vs, rs, strict=True)]
            vs_clean = [x["S"] / r["clean_S"] for x, r in zip(vs, rs, strict=True)]
            vf = [100 * (1 - x["S"] / r["S_fixed_pre"]) for x, r in zip(vs, rs, strict=True)]
            e01 = [_rel(x["y0"][:n_tl], r["clean_y0"][:n_tl]) for x, r in
                   zip(vs, rs, strict=True) if x["y0"] is not None]
            e02 = [_rel(x["y0"][n_tl:], r["clean_y0"][n_tl:]) for x, r in
                   zip(vs, rs, strict=True) if x["y0"] is not None]
            out.append({
                "scenario": name, "variant": v, "events": len(rs),
                "same_pick_pct": 100 * float(np.mean(same)),
                "regret_mean_pct": float(np.mean(reg)), "regret_max_pct": float(np.max(reg)),
                "ta_vs_clean_mean": float(np.mean(vs_clean)),
                "ta_vs_clean_max": float(np.max(vs_clean)),
                "vs_fixed_mean_pct": float(np.mean(vf)), "vs_fixed_min_pct": float(np.min(vf)),
                "worse_than_fixed": int(sum(x < 0 for x in vf)),
                "no_decision": int(sum(not x["decided"] for x in vs)),
                "partial_decisions": int(sum(bool(x["partial"]) for x in vs)),
                "y01_err_mean": float(np.mean(e01)) if e01 else math.nan,
                "y01_err_max": float(np.max(e01)) if e01 else math.nan,
                "y02_err_mean": float(np.mean(e02)) if e02 else math.nan,
                "y02_err_max": float(np.max(e02)) if e02 else math.nan,
                "repaired_share": float(np.nanmean([r["repaired_share"] for r in rs])),
                "span_frames_refused": int(sum(r.get("incomplete_frames", 0) for r in rs))})
    return out


def last_line(table: list[dict], variant: str) -> str:
    t = [r for r in table if r["variant"] == variant and r["scenario"] != "unimpaired"]
    return (f"impairments worst_same_pick={min(r['same_pick_pct'] for r in t):.1f} "
            f"worst_regret_mean={max(r['regret_mean_pct'] for r in t):.2f} "
            f"worst_vs_fixed_mean={min(r['vs_fixed_mean_pct'] for r in t):.2f}")


def write_report(out: Path, rows, table, meta: dict, variants, headline: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    (out / "impairments.json").write_text(json.dumps({**meta, "table": table, "events": rows},
                                                     indent=1))
    names = list(dict.fromkeys(r["scenario"] for r in table))
    fig, ax = plt.subplots(1, 3, figsize=(15, 4.2), dpi=110)
    w = 0.8 / len(variants)
    for i, v in enumerate(variants):
        t = {r["scenario"]: r for r in table if r["variant"] == v}
        x = np.arange(len(names)) + (i - (len(variants) - 1) / 2) * w
        ax[0].bar(x, [t[n]["same_pick_pct"] for n in names], w, label=v)
        ax[1].bar(x, [t[n]["regret_mean_pct"] for n in names], w, label=v)
        ax[2].bar(x, [t[n]["vs_fixed_mean_pct"] for n in names], w, label=v)
    for a, title in zip(ax, ("same pick as clean y0 (%)", "regret vs best, mean (%)",
                             "TA vs fixed set on before the fault, mean (%)"), strict=True):
        a.set_xticks(range(len(names)), names, rotation=40, ha="right", fontsize=8)
        a.set_title(title, fontsize=10)
        a.grid(alpha=0.3, axis="y")
    ax[2].axhline(0, color="k", lw=0.8)
    ax[0].legend(fontsize=8, title="capture")
    fig.suptitle(f"{meta['case']}: the graph's chain offline under PMU impairments "
                 f"({meta['n_events']} events)", fontsize=11)
    fig.tight_layout()
    fig.savefig(out / "impairments.png")
    plt.close(fig)
    L = [f"# PMU impairments, offline: {meta['case']}", "", f"Command: `{meta['command']}`", "",
         f"Model `{meta['model']}`; OCs {meta['ocs']}; faults {meta['faults']} "
         f"({meta['n_events']} events; failed in the data set: {meta['failed'] or 'none'}); data "
         f"set `{meta['data']}`; {meta['wall_s'] / 60:.1f} min wall. The chain is the graph's "
         "(tac.experiments.impairments): the plant's PMU truths (PlantRunner on the batch "
         "engine) through each scenario's impairments (tac.pmu, seeds as the campaign's), the "
         "supervisor (SupervisorApp.on_tick, minimal-error repair, lag 0.1 s), the capture, "
         "the model's decision with every DC in service. No y0 by 0.6 s after clearing: no "
         "decision, every DC stays off. Scored against the data set's S of every combination "
         "(switched at t_switch) and the fixed set "
         f"({', '.join(meta['fixed_set'])}) switched on before the fault (batch engine).", "",
         "Capture variants (the first is the coordinator's default, `y0_capture`; steps of "
         "tac.runtime.capture, joined by `+`): `frames` = the capture before issue 27 (every "
         "value of the span's complete frames, repaired ones included); `measured` = each "
         "channel averaged over its measured values only (repaired ones only where it has "
         "none); `stuck` = a frequency channel whose measured values from the fault's "
         "inception to the span's end are one value, bit for bit, is no measurement; `proxy` "
         "= a frequency channel (a generator's or the reference's) without any measured report "
         "in the span is read at the nearest other PMU bus (fewest branches) at the same "
         "instants; `extend` = a generator without any report measured with the reference's "
         "in the span takes its measured reports minus the reference's measured mean, from "
         f"the span, else from up to {capture.EXTEND_REPORTS} reports after it (the decision "
         "waits for them); `fill` = the thin-data guard (a channel without any value takes the "
         "model's training mean, and the decision is marked partial); `deskew` = each "
         "frequency channel read at its PMU clock's offset, found from the jumps of the PMU's "
         "voltage magnitude at the fault's inception and at its clearing (one instant at "
         "every bus; an offset is taken only when it beats every other by "
         f"{capture.SKEW_CONFIDENCE:g}x and exceeds {capture.SKEW_DEADBAND} report).", "",
         "| scenario | capture | same pick as clean y0 | TA / clean y0's pick, mean / max | "
         "regret mean / max | TA vs fixed, mean "
         "(worst) | worse than fixed | no decision | partial y0 | y01 err mean / max | y02 err "
         "mean / max | span values repaired | span frames incomplete |",
         "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in table:
        L.append(
            f"| {r['scenario']} | {r['variant']} | {r['same_pick_pct']:.0f} % | "
            f"{r['ta_vs_clean_mean']:.4f} / {r['ta_vs_clean_max']:.4f} | "
            f"{r['regret_mean_pct']:.2f} / {r['regret_max_pct']:.2f} % | "
            f"{r['vs_fixed_mean_pct']:+.2f} ({r['vs_fixed_min_pct']:+.2f}) % | "
            f"{r['worse_than_fixed']} | {r['no_decision']} | {r['partial_decisions']} | "
            f"{100 * r['y01_err_mean']:.2f} / {100 * r['y01_err_max']:.2f} % | "
            f"{100 * r['y02_err_mean']:.1f} / {100 * r['y02_err_max']:.1f} % | "
            f"{100 * r['repaired_share']:.1f} % | {r['span_frames_refused']} |")
    L += ["", "y01 / y02 err: relative L2 distance of the coordinator's y01 / y02 from the data "
          "set's (clean) y0 of the same event, per event, then mean and max (no decision: left "
          "out). Span values repaired: share of the generator and reference frequencies in the "
          "frames of y02's span that the supervisor repaired (or left missing). TA vs fixed: "
          "100 (1 - S / S_fixed), negative = worse than the fixed set.", "",
          "Scenarios:", ""]
    L += [f"- `{n}`: {meta['what'].get(n, '')}" for n in names]
    L += ["", "![per scenario](impairments.png)", "",
          "Every event and variant: `impairments.json`.", "", headline, ""]
    (out / "README.md").write_text("\n".join(L))


def cmd_validate_impairments(a) -> int:
    import shlex
    import sys

    from tqdm import tqdm

    from tac.config import shown_path
    from tac.grid.case import load_case
    from tac.learn.artifact import load_model
    from tac.pmu.scenarios import SCENARIOS, load_scenarios

    from .feature_fidelity import parse_ocs

    case = load_case(a.case)
    scenarios = (load_scenarios(a.scenarios, case) if a.scenarios else list(SCENARIOS.values()))
    variants = [v for v in a.variants.split(",") if v]
    for v in variants:
        if v not in VARIANTS:
            raise ConfigError(f"--variants: {v!r} unknown; known: {', '.join(VARIANTS)}")
    model = load_model(a.model or f"models/{case.case_id}/default", case_hash=case.hash,
                       dc_ids=case.dc_ids)
    faults = [int(f) for f in a.faults.split(",")] if a.faults else list(case.fault_buses)
    t0 = time.time()
    ocs = parse_ocs(case, a.ocs)
    data, events, failed = dataset_for(case, ocs, faults, a.data)
    cache = Path(data) / "fixed_pre.json"
    s_fixed = {}
    for oc in tqdm(ocs, desc="fixed set on before the fault", unit="OC"):
        for f, s in fixed_pre(case, oc, faults, cache).items():
            s_fixed[(oc.name, f)] = s
    bar = tqdm(total=len(events) * (len(scenarios) + 1), desc="validate impairments",
               unit="run")
    rows = evaluate(case, model, events, s_fixed, scenarios, variants, a.seed,
                    progress=lambda r: bar.update(1))
    bar.close()
    n_tl = len(case.tie_lines)
    table = summarise(rows, n_tl, variants)
    argv = sys.argv[3:] if sys.argv[1:3] == ["validate", "impairments"] else sys.argv[1:]
    command = "tac validate impairments " + shlex.join(argv)
    out = Path(a.out or f"reports/impairments/{case.case_id}")
    headline = last_line(table, variants[0])
    meta = {"case": case.case_id, "model": model.model_id, "ocs": [o.name for o in ocs],
            "faults": faults, "n_events": len(events), "failed": [f"{o}/f{b}" for o, b in failed],
            "data": shown_path(data), "fixed_set": list(case.spec.fixed_set),
            "variants": variants, "seed": a.seed, "command": command,
            "wall_s": time.time() - t0,
            "what": {"unimpaired": "no impairment (the chain against the data set's y0)",
                     **{s.name: s.what for s in scenarios}}}
    write_report(out, rows, table, meta, variants, headline)
    for r in table:
        print(f"{r['scenario']:18s} {r['variant']:14s} same {r['same_pick_pct']:5.1f} % "
              f"regret {r['regret_mean_pct']:6.2f}/{r['regret_max_pct']:6.2f} % vs_fixed "
              f"{r['vs_fixed_mean_pct']:+7.2f} % worse {r['worse_than_fixed']:2d} nodec "
              f"{r['no_decision']:2d} y01 {100 * r['y01_err_mean']:6.2f} % y02 "
              f"{100 * r['y02_err_mean']:6.1f} % rep {100 * r['repaired_share']:5.1f} %")
    print(f"report: {out / 'README.md'}")
    for v in variants[1:]:
        print(f"[{v}] {last_line(table, v)}")
    print(headline)
    return 0


def register(cli) -> None:
    v = cli.command("validate", "impairments", help="the graph's chain offline (PMU impairments "
                    "-> supervisor -> capture -> decision) under every PMU scenario, scored "
                    "against simulated S", func=cmd_validate_impairments)
    v.add_argument("--case", required=True)
    v.add_argument("--ocs", default="random:1:2027",
                   help="OC names (comma list) or random:<N>:<seed> (default random:1:2027)")
    v.add_argument("--faults", default=None, help="fault buses, comma list (default: the case's)")
    v.add_argument("--scenarios", default=None, help="scenario file (YAML/JSON, "
                   "tac.pmu.scenarios); default: every scenario of the campaign")
    v.add_argument("--data", default=None, help="a data set of those OCs and faults with the "
                   "bus angles kept (default: made with the batch engine under data/impairments)")
    v.add_argument("--variants", default=",".join(VARIANTS),
                   help=f"capture variants, comma list; the first is the last line's "
                        f"(default {','.join(VARIANTS)}: the coordinator's first)")
    v.add_argument("--model", default=None, help="default models/<case>/default")
    v.add_argument("--seed", type=int, default=0, help="impairment seed (+ the fault bus)")
    v.add_argument("--out", default=None, help="report folder (default "
                   "reports/impairments/<case>)")
