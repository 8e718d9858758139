"""`tac experiment faults`: a fault campaign on the closed loop (issue 13).

Every event (a fault bus at an operating condition) runs the whole graph in one process, in
lockstep (so that a run is repeatable), once unimpaired and once per impairment scenario: the
PMU scenarios of tac.pmu.scenarios (loss, loss bursts, clock skew, NaN storms, and the harsher
ones of issue 27: 40 % loss, a generator-bus or tie-line PMU dead, +-100 ms skew on a third, a
PMU stuck), an agent killed before the fault, the supervisor
restarted mid-run, the coordinator restarted before the fault. A killed node leaves the executor
and falls silent (no callbacks, nothing published), as a dead process is to its peers; a
restarted one is built anew from the same parameters, with none of its state (see
:meth:`tac_tools.testing.RosHarness.kill`).

Per scenario the report gives: the share of decisions equal to the unimpaired one, the Total
Action against the unimpaired closed loop and against no DC (never worse than no DC is the bar),
the time to exclude a lost agent and the messages lost between the plant and the supervisor.
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml
from pydantic import BaseModel, ConfigDict, Field, field_validator

from tac.config import parse_config
from tac.pmu.scenarios import SCENARIOS as PMU_SCENARIOS
from tac_ros.workspace import repo_root


@dataclass(frozen=True)
class Scenario:
    name: str
    what: str
    pmus: str = ""  # a PMU scenario of tac.pmu.scenarios.SCENARIOS (the plant's impairments)
    node: str = ""  # "agent" | "supervisor" | "coordinator" (a node killed / restarted)
    t_kill: float = 0.0  # sim s
    restart_after: float | None = None  # sim s after the kill; None: stays dead


SCENARIOS = {s.name: s for s in (
    Scenario("unimpaired", "the reference run of each event"),
    # the PMU scenarios: one list for this campaign and `tac validate impairments`
    *(Scenario(p.name, p.what, pmus=p.name) for p in PMU_SCENARIOS.values()),
    Scenario("agent_killed", "one agent killed before the fault (the DC the unimpaired run "
             "switched on first; stays dead)", node="agent", t_kill=1.0),
    Scenario("supervisor_restart", "the supervisor killed mid-run (0.2 s after clearing) and "
             "restarted 0.1 s later", node="supervisor", t_kill=2.25, restart_after=0.1),
    Scenario("coordinator_restart", "the coordinator killed before the fault and restarted "
             "0.1 s later", node="coordinator", t_kill=0.6, restart_after=0.1),
)}


class FaultCampaign(BaseModel):
    model_config = ConfigDict(extra="forbid")
    case: str = "wecc179"
    graph: str = "config/graph/wecc179.yaml"
    ocs: list[str] = Field(default_factory=lambda: ["OC2"], min_length=1)
    faults: list[int] = Field(default_factory=list, description="fault buses (default: the "
                              "case's)")
    horizon_s: float = Field(8.0, gt=2.5)
    scenarios: list[str] = Field(default_factory=lambda: list(SCENARIOS))
    seed: int = 0
    lockstep_timeout_s: float = Field(3.0, gt=0, description="wall s before the plant drops "
                                      "a silent peer from the lockstep barrier")
    timeout_s: float = Field(600.0, gt=0, description="wall s per run")

    @field_validator("scenarios")
    @classmethod
    def _known(cls, v: list[str]) -> list[str]:
        bad = [s for s in v if s not in SCENARIOS]
        if bad:
            raise ValueError(f"unknown scenarios {bad}; known: {list(SCENARIOS)}")
        if "unimpaired" not in v:
            v = ["unimpaired", *v]
        return v


def pmu_impairments(name: str, case, seed: int) -> dict:
    """The plant's PMU impairment config (tac.runtime.plant.fleet_configs) of a PMU scenario."""
    return PMU_SCENARIOS[name].fleet(case, seed)


def run_event(graph: Path, spec, case, oc: str, bus: int, sc: Scenario, horizon: float, seed: int,
              lockstep_timeout: float, timeout: float, victim: str = "",
              domain_id: int | None = None) -> dict:
    """One closed-loop run in one process, lockstep; what the campaign tabulates."""
    from tac_tools.testing import RosHarness, build_graph, rebuild_node

    tmp = Path(tempfile.mkdtemp(prefix="tac-faults-"))
    pmu_cfg = ""
    if sc.pmus:
        pmu_cfg = str(tmp / "pmus.yaml")
        Path(pmu_cfg).write_text(yaml.safe_dump(
            pmu_impairments(sc.pmus, case, seed)))
    extra = {
        "grid_sim": {"fault_bus": bus, "horizon_s": horizon, "operating_condition": oc,
                     "pmu_config": pmu_cfg, "lockstep": True, "real_time_factor": 0.0,
                     "lockstep_timeout_s": lockstep_timeout, "wait_for_graph_s": 60.0},
        "supervisor": {"lockstep": True, "pmu_config": pmu_cfg},
        "coordinator": {"lockstep": True},
        "ibr_agent": {"lockstep": True},
    }
    wall0 = time.monotonic()
    out = {"oc": oc, "bus": bus, "scenario": sc.name, "victim": victim}
    with RosHarness(events=True, domain_id=domain_id) as h:
        nodes = build_graph(h, graph, extra=extra)
        plant = nodes["/grid_sim"]
        role = {"supervisor": "/supervisor", "coordinator": "/coordinator"}.get(
            sc.node, f"/ibr/{victim}/ibr_agent")
        killed_at = back_at = None
        got_before = 0  # PMU samples a killed supervisor had received
        t_excluded = None
        end = time.monotonic() + timeout
        while not plant.done and time.monotonic() < end:
            h.executor.spin_once(timeout_sec=0.01)
            t = plant.plant.t
            if sc.node and killed_at is None and t >= sc.t_kill - 1e-9:
                dead = nodes.pop(role)
                h.kill(dead)
                got_before = getattr(dead, "samples_in", 0) if sc.node == "supervisor" else 0
                killed_at = t
            if (sc.restart_after is not None and killed_at is not None and back_at is None
                    and t >= killed_at + sc.restart_after - 1e-9):
                nodes[role] = rebuild_node(h, graph, dead, extra)
                back_at = t
            if sc.node == "agent" and killed_at is not None and t_excluded is None:
                coord = nodes["/coordinator"]
                if victim in coord.roster.excluded(coord.get_clock().now().nanoseconds * 1e-9):
                    t_excluded = t
        h.spin_for(0.3)  # the last step's samples and statuses, still in flight
        if not plant.done:
            raise TimeoutError(f"{sc.name} at bus {bus}, {oc}: the plant did not reach the "
                               f"horizon in {timeout:.0f} s wall (t={plant.plant.t:.3f})")
        res = plant.plant.result()
        coord = nodes["/coordinator"]
        sup = nodes["/supervisor"]
        d = coord.last_decision
        received = got_before + sup.samples_in
        dropped = list(plant.lockstep.barrier.dropped) if getattr(plant, "lockstep", None) else []
        out.update({
            "S": float(res["S"]), "q": [int(v) for v in d.q] if d is not None else None,
            "excluded": list(d.excluded_dc_ids) if d is not None else [],
            "q_log": res["q_log"], "samples_sent": int(plant.app.n_samples),
            "samples_received": int(received), "killed_at": killed_at, "back_at": back_at,
            "t_excluded": t_excluded, "lockstep_dropped": sorted(dropped),
            "wall_s": time.monotonic() - wall0})
    return out


def no_dc(case, oc: str, bus: int, horizon: float, engine: str) -> float:
    """S with every DC off, on the plant's engine and stepping path."""
    return _scheme(case, oc, bus, horizon, engine, np.zeros(len(case.dc_ids)), case.spec.t_clear)


def fixed_pre(case, oc: str, bus: int, horizon: float, engine: str) -> float:
    """S with the case's fixed set switched on before the fault (from t = 0) and never
    changed, on the plant's engine and stepping path: what a utility runs without TAC."""
    fixed = np.array([float(d in case.spec.fixed_set) for d in case.dc_ids])
    return _scheme(case, oc, bus, horizon, engine, fixed, 0.0)


def _scheme(case, oc, bus, horizon, engine, q, t_switch) -> float:
    from tac.grid import Fault, make_engine
    from tac.runtime.plant import simulate_scheme

    eng = make_engine(engine, case, oc)
    f = Fault(bus, case.spec.t_fault, case.spec.t_clear)
    return float(simulate_scheme(case, eng, f, q, t_switch, horizon)["S"])


FIXED_SLACK = 0.02  #: issue 27: DIC never worse than the fixed set on before the fault by more


def summarise(rows: list[dict], ref: dict, nodc: dict, fixed: dict | None = None) -> list[dict]:
    """Per scenario: same-decision share, TA vs unimpaired / no DC / the fixed set switched on
    before the fault, exclusion time, losses."""
    out = []
    for name in dict.fromkeys(r["scenario"] for r in rows):
        rs = [r for r in rows if r["scenario"] == name]
        key = [(r["oc"], r["bus"]) for r in rs]
        same = [r["q"] == ref[k]["q"] for r, k in zip(rs, key, strict=True)]
        vs_ref = [r["S"] / ref[k]["S"] for r, k in zip(rs, key, strict=True)]
        vs_nodc = [r["S"] / nodc[k] for r, k in zip(rs, key, strict=True)]
        excl = [r["t_excluded"] - r["killed_at"] for r in rs if r["t_excluded"] is not None]
        out.append({
            "scenario": name, "events": len(rs), "same_decision": float(np.mean(same)),
            "no_decision": sum(r["q"] is None for r in rs),
            "ta_vs_unimpaired_mean": float(np.mean(vs_ref)),
            "ta_vs_unimpaired_max": float(np.max(vs_ref)),
            "reduction_vs_nodc_mean": float(100 * (1 - np.mean(vs_nodc))),
            "worse_than_nodc": int(sum(v > 1 + 1e-9 for v in vs_nodc)),
            **_vs_fixed(rs, key, fixed),
            "exclude_s_max": float(max(excl)) if excl else None,
            "exclude_s_mean": float(np.mean(excl)) if excl else None,
            "messages_lost": int(sum(r["samples_sent"] - r["samples_received"] for r in rs)),
            "lockstep_dropped_runs": sum(bool(r["lockstep_dropped"]) for r in rs),
            "wall_s": float(sum(r["wall_s"] for r in rs))})
    return out


def _vs_fixed(rs, key, fixed) -> dict:
    if not fixed or any(k not in fixed for k in key):
        return {"ta_vs_fixed_mean": None, "ta_vs_fixed_max": None, "worse_than_fixed": None}
    v = [r["S"] / fixed[k] for r, k in zip(rs, key, strict=True)]
    return {"ta_vs_fixed_mean": float(np.mean(v)), "ta_vs_fixed_max": float(np.max(v)),
            "worse_than_fixed": int(sum(x > 1 + FIXED_SLACK for x in v))}


def run(args: argparse.Namespace) -> int:
    from tac.grid import load_case
    from tac.grid.batch.run import plant_cache
    from tac_tools.graph import load_graph

    root = repo_root()
    cfg_path = Path(args.config)
    cfg = parse_config(FaultCampaign, yaml.safe_load(cfg_path.read_text()), str(cfg_path))
    case = load_case(cfg.case)
    spec = load_graph(root / cfg.graph)
    faults = cfg.faults or list(case.fault_buses)
    events = [(oc, b) for oc in cfg.ocs for b in faults][: args.events or None]
    if getattr(args, "scenarios", None):  # the command line's pick of the config's scenarios
        cfg = parse_config(FaultCampaign, {**cfg.model_dump(),
                                           "scenarios": args.scenarios.split(",")},
                           f"{cfg_path} with --scenarios")
    scenarios = [SCENARIOS[s] for s in cfg.scenarios]
    out = Path(args.out or root / "reports" / "faults" / case.case_id)
    out.mkdir(parents=True, exist_ok=True)
    n_runs = len(events) * len(scenarios)
    print(f"fault campaign: {case.case_id}, {len(events)} events x {len(scenarios)} scenarios "
          f"= {n_runs} closed-loop runs (lockstep, horizon {cfg.horizon_s} s)", flush=True)
    wall0 = time.monotonic()
    if args.report_only:  # the report again from the runs of an earlier campaign
        saved = json.loads((out / "runs.json").read_text())
        rows = saved["rows"]
        nodc = {tuple(k.split(":")[:1]) + (int(k.split(":")[1]),): v
                for k, v in saved["no_dc"].items()}
        fixed = {tuple(k.split(":")[:1]) + (int(k.split(":")[1]),): v
                 for k, v in saved.get("fixed_pre", {}).items()}
        ref = {(r["oc"], r["bus"]): r for r in rows if r["scenario"] == "unimpaired"}
        wall0 -= saved.get("wall_s", 0.0)
    else:
        with plant_cache():  # one ANDES load per OC, not one per run
            rows, ref, nodc, fixed = _runs(root / cfg.graph, spec, case, cfg, events,
                                           scenarios, getattr(args, "workers", 1),
                                           getattr(args, "scheduler", None))
    table = summarise(rows, ref, nodc, fixed)
    (out / "runs.json").write_text(json.dumps({
        "config": cfg.model_dump(), "rows": rows, "wall_s": time.monotonic() - wall0,
        "no_dc": {f"{o}:{b}": v for (o, b), v in nodc.items()},
        "fixed_pre": {f"{o}:{b}": v for (o, b), v in fixed.items()}}, indent=1))
    _plot(out / "faults_ta.png", table, case.case_id)
    _write(out / "README.md", cfg, cfg_path, case, events, table, time.monotonic() - wall0,
           args)
    worst = max(t["ta_vs_unimpaired_max"] for t in table)
    worse = sum(t["worse_than_nodc"] for t in table)
    same = min(t["same_decision"] for t in table)
    wf = sum(t["worse_than_fixed"] or 0 for t in table)
    print(f"wrote {out / 'README.md'}")
    print(f"faults runs={len(rows)} events={len(events)} min_same_decision={same:.3f} "
          f"worst_ta_vs_unimpaired={worst:.4f} worse_than_nodc={worse} "
          f"worse_than_fixed={wf}")
    return 0


def event_runs(graph: Path, spec, case, cfg: FaultCampaign, oc: str, bus: int, scenarios,
               domain_id: int | None = None, log=None) -> tuple[list[dict], float, float]:
    """One event under every scenario, in order (an agent's kill picks the DC the unimpaired
    run switched on first): its rows, S with no DC and with the fixed set on before the fault."""
    from tac_tools.demo import plant_engine

    nodc = no_dc(case, oc, bus, cfg.horizon_s, plant_engine(spec))
    fixed = fixed_pre(case, oc, bus, cfg.horizon_s, plant_engine(spec))
    rows, ref = [], None
    for sc in scenarios:
        victim = ""
        if sc.node == "agent":  # the DC the unimpaired run switched on first
            on = [dc for _, dc, q in ref["q_log"] if q == 1.0] if ref else []
            victim = on[0] if on else case.dc_ids[0]
        r = run_event(graph, spec, case, oc, bus, sc, cfg.horizon_s, cfg.seed + bus,
                      cfg.lockstep_timeout_s, cfg.timeout_s, victim, domain_id)
        if sc.name == "unimpaired":
            ref = r
        rows.append(r)
        if log:
            log(f"{oc} bus {bus} {sc.name}: S={r['S']:.5g} (no DC {nodc:.5g}, fixed "
                f"{fixed:.5g}) q={r['q']} excluded={r['excluded']} "
                f"lost={r['samples_sent'] - r['samples_received']} {r['wall_s']:.1f}s")
    return rows, nodc, fixed


def _worker_event(graph: str, cfg_dump: dict, oc: str, bus: int, names: list[str]):
    """A Dask task: one event's runs in a worker process, on a DDS domain of the worker's own
    (two graphs on one domain would hear each other's topics)."""
    from dask.distributed import get_worker

    from tac.grid import load_case
    from tac.grid.batch.run import plant_cache
    from tac_tools.graph import load_graph

    cfg = FaultCampaign.model_validate(cfg_dump)
    case = load_case(cfg.case)
    try:
        name = get_worker().name
        idx = int(name) if str(name).isdigit() else abs(hash(name)) % 50
    except ValueError:
        idx = 0
    base = int(os.environ.get("ROS_DOMAIN_ID") or 0)
    with plant_cache():
        return event_runs(Path(graph), load_graph(Path(graph)), case, cfg, oc, bus,
                          [SCENARIOS[n] for n in names], domain_id=(base + 1 + idx) % 200)


def _runs(graph: Path, spec, case, cfg: FaultCampaign, events, scenarios, workers: int = 1,
          scheduler: str | None = None):
    rows: list[dict] = []
    nodc: dict = {}
    fixed: dict = {}
    n_runs, wall0 = len(events) * len(scenarios), time.monotonic()
    k = 0

    def log(msg: str) -> None:
        nonlocal k
        k += 1
        el = time.monotonic() - wall0
        print(f"[{k}/{n_runs} {el:.0f}s, ~{el / k * (n_runs - k):.0f}s left] {msg}", flush=True)

    if workers <= 1 and not scheduler:
        for oc, bus in events:
            rs, nodc[(oc, bus)], fixed[(oc, bus)] = event_runs(graph, spec, case, cfg, oc, bus,
                                                               scenarios, log=log)
            rows += rs
    else:  # one task per event on Dask workers (tac.data.generate's client)
        from dask.distributed import as_completed

        from tac.data.generate import dask_client

        names = [sc.name for sc in scenarios]
        with dask_client(workers, 1, scheduler) as client:
            futs = {client.submit(_worker_event, str(graph), cfg.model_dump(), oc, bus, names,
                                  pure=False): (oc, bus) for oc, bus in events}
            got = {}
            for fut in as_completed(futs):
                ev = futs[fut]
                got[ev] = fut.result()
                for r in got[ev][0]:
                    log(f"{ev[0]} bus {ev[1]} {r['scenario']}: S={r['S']:.5g} q={r['q']} "
                        f"{r['wall_s']:.1f}s")
        for ev in events:  # the campaign's order, whatever order the workers finished in
            rs, nodc[ev], fixed[ev] = got[ev]
            rows += rs
    return rows, {(r["oc"], r["bus"]): r for r in rows if r["scenario"] == "unimpaired"}, \
        nodc, fixed


def _plot(path: Path, table: list[dict], case_id: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = [t["scenario"] for t in table]
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4), dpi=110)
    a1.bar(names, [t["reduction_vs_nodc_mean"] for t in table], color="tab:green")
    a1.set_ylabel("mean TA reduction vs no DC (%)")
    a1.set_title(f"{case_id}: closed loop under impairments")
    a2.bar(names, [100 * t["same_decision"] for t in table], color="tab:blue")
    a2.set_ylabel("decisions equal to the unimpaired one (%)")
    a2.set_ylim(0, 105)
    for a in (a1, a2):
        a.tick_params(axis="x", rotation=35, labelsize=8)
        a.grid(True, axis="y", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def _write(path: Path, cfg, cfg_path: Path, case, events, table, wall: float, args) -> None:
    cmd = f"tac experiment faults --config {cfg_path}" + (
        f" --events {args.events}" if args.events else "") + (
        f" --scenarios {args.scenarios}" if getattr(args, "scenarios", None) else "") + (
        f" --workers {args.workers}" if getattr(args, "workers", 1) > 1 else "")
    lines = [f"# Fault campaign — {case.case_id}", "",
             f"Command: `{cmd}` ({len(events)} events: fault buses "
             f"{sorted({b for _, b in events})} at {', '.join(cfg.ocs)}; horizon "
             f"{cfg.horizon_s} s; {wall / 60:.0f} min wall on this machine). Each run is the "
             "whole graph in one process, in lockstep (`tac.runtime.lockstep`); a killed node "
             "leaves the executor and falls silent, a restarted one is rebuilt from its "
             "parameters with no state. TA ratios are per event, then averaged. With an agent "
             "killed the decision differs by construction (its DC is forced off).", "",
             "| scenario | events | same decision | no decision | TA / unimpaired (mean, max) |"
             " TA reduction vs no DC (mean) | worse than no DC | TA / fixed set on before the "
             f"fault (mean, max) | > {100 * FIXED_SLACK:.0f} % worse than fixed |"
             " time to exclude (s, max) | samples lost | lockstep dropped a peer |",
             "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for t in table:
        ex = f"{t['exclude_s_max']:.3f}" if t["exclude_s_max"] is not None else "-"
        fx = (f"{t['ta_vs_fixed_mean']:.4f}, {t['ta_vs_fixed_max']:.4f} | "
              f"{t['worse_than_fixed']}" if t.get("ta_vs_fixed_mean") is not None else "- | -")
        lines.append(
            f"| {t['scenario']} | {t['events']} | {100 * t['same_decision']:.0f} % | "
            f"{t['no_decision']} | {t['ta_vs_unimpaired_mean']:.4f}, "
            f"{t['ta_vs_unimpaired_max']:.4f} | {t['reduction_vs_nodc_mean']:.1f} % | "
            f"{t['worse_than_nodc']} | {fx} | {ex} | {t['messages_lost']} | "
            f"{t['lockstep_dropped_runs']} |")
    lines += ["", "Scenarios:", ""]
    lines += [f"- `{s}`: {SCENARIOS[s].what}" for s in cfg.scenarios]
    lines += ["", "Fixed set: the case's fixed DCs ("
              f"{', '.join(case.spec.fixed_set)}) switched on from t = 0 and never changed, "
              "simulated on the plant's engine and stepping path like no DC.", "",
              "Samples lost: PMU samples the plant published that the supervisor did not "
              "receive (the impairments' own losses happen before publishing; with the "
              "supervisor restarted, the samples sent while it was down). "
              "Time to exclude: sim time from the kill to the coordinator leaving the DC out "
              "of its search.", "", "![per scenario](faults_ta.png)", "",
              "Every run: `runs.json` (S, q, q timeline, counts per run).", ""]
    path.write_text("\n".join(lines))


def register(cli) -> None:
    p = cli.command("experiment", "faults", help="Fault campaign on the closed loop "
                    "(impairments, killed and restarted nodes).", func=run)
    p.add_argument("--config", default="config/experiments/faults_wecc179.yaml")
    p.add_argument("--events", type=int, default=0, help="only the first N events (0: all)")
    p.add_argument("--out", help="report folder (default reports/faults/<case>)")
    p.add_argument("--scenarios", default=None, help="comma list: run only these scenarios "
                   "(default: the config's)")
    p.add_argument("--workers", type=int, default=1, help="events run side by side on a local "
                   "Dask cluster of this many worker processes, each graph on a DDS domain of "
                   "its own (default 1: in this process)")
    p.add_argument("--scheduler", default=None, help="a Dask scheduler address to run the "
                   "events on instead (tac data generate --scheduler's)")
    p.add_argument("--report-only", action="store_true", help="rewrite the report and plot "
                   "from the folder's runs.json (no runs)")
