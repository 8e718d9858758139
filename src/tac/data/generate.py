"""Algorithm 1 of the paper: OCs x faults x 2^n_c combinations -> a TAC dataset.

One *event* (OC, fault) is one task: all its combinations run in one worker on one ANDES system
(``TDS.reinit`` between combinations). Tasks run on a Dask cluster: a local one on 127.0.0.1 by
default (``workers`` processes), or the user's scheduler address. Finished events are written
atomically by the client as they arrive, so a killed run loses at most the events in flight and a
rerun skips what is on disk. An event whose features cannot be formed (OC infeasible, fault not
solving before the switching time) is recorded under ``failed/`` with its reason.
"""

from __future__ import annotations

import platform
import time
from collections.abc import Iterable
from dataclasses import dataclass
from datetime import UTC, datetime

import numpy as np

from tac.data.dataset import Dataset, DatasetMeta, Event
from tac.errors import TacError
from tac.grid import andes_codegen
from tac.grid.case import Case, load_case
from tac.grid.fault import Fault
from tac.grid.oc import OperatingCondition


@dataclass
class Task:
    case_path: str
    oc: dict
    fault: dict
    t_switch: float
    t_end: float
    keep_traces: bool

    @property
    def event_id(self) -> str:
        return f"{self.oc['name']}__f{self.fault['bus']}"


def versions() -> dict[str, str]:
    import andes

    import tac

    return {
        "tac": tac.__version__,
        "andes": andes.__version__,
        "numpy": np.__version__,
        "python": platform.python_version(),
    }


def make_meta(case: Case, t_switch: float, t_end: float, engine: str = "andes") -> DatasetMeta:
    s = case.spec
    return DatasetMeta(
        case_id=case.case_id,
        case_hash=case.hash,
        dc_ids=case.dc_ids,
        tie_lines=case.tie_lines,
        gen_buses=case.gen_buses,
        reference_bus=case.reference_bus,
        engine=engine,
        t_fault=s.t_fault,
        t_clear=s.t_clear,
        t_switch=t_switch,
        t_end=t_end,
        dt=s.dt,
        versions=versions(),
        created=datetime.now(UTC).isoformat(timespec="seconds"),
    )


# engines cached per worker process: building the ANDES system costs seconds
_ENGINES: dict[tuple, object] = {}


def run_oc_tasks(tasks: list[Task]) -> list[dict]:
    """Worker side, batch engine: every fault of one OC in one batched integration."""
    from tac.grid.batch.run import BatchPlant, run_events

    t0 = time.time()
    task = tasks[0]
    try:
        case = load_case(task.case_path)
        oc = OperatingCondition.from_dict(task.oc)
        plant = BatchPlant.build(case, oc)
        results = run_events(plant, [Fault(**t.fault) for t in tasks], t_switch=task.t_switch,
                             t_end=task.t_end, keep_traces=task.keep_traces, raise_pre=False)
    except TacError as exc:
        return [_failure(t, str(exc), time.time() - t0) for t in tasks]
    wall = (time.time() - t0) / len(tasks)
    return [
        _failure(t, r.info["error"], wall) if "error" in r.info else _success(t, r, wall)
        for t, r in zip(tasks, results, strict=True)
    ]


def _failure(task: Task, reason: str, wall_s: float) -> dict:
    return {"event_id": task.event_id, "ok": False, "reason": reason, "task": task,
            "wall_s": wall_s}


def _success(task: Task, res, wall_s: float) -> dict:
    extra = {}
    if task.keep_traces and res.E is not None:
        extra = {"t_grid": res.t_grid, "E": res.E}
    ev = Event(
        event_id=task.event_id,
        oc={**task.oc, **{k: v for k, v in res.info.items() if k not in ("oc", "fault")}},
        fault=task.fault,
        y01=res.y01,
        y02=res.y02,
        combos=res.combos,
        S=res.S,
        ok=res.ok,
        reasons=res.reasons,
        extra=extra,
    )
    return {"event_id": task.event_id, "ok": True, "event": ev, "wall_s": wall_s,
            "n_sims": len(res.S)}


def run_task(task: Task) -> dict:
    """Worker side: simulate one event. Never raises for simulation trouble: returns a failure."""
    from tac.grid.engine import make_engine, total_action_batch

    t0 = time.time()
    try:
        case = load_case(task.case_path)
        oc = OperatingCondition.from_dict(task.oc)
        key = (case.hash, oc)
        eng = _ENGINES.get(key)
        if eng is None:
            _ENGINES.clear()  # one OC at a time per worker keeps memory flat
            eng = make_engine("andes", case, oc)
            _ENGINES[key] = eng
        fault = Fault(**task.fault)
        res = total_action_batch(
            case,
            oc,
            fault,
            t_switch=task.t_switch,
            t_end=task.t_end,
            engine=eng,
            keep_traces=task.keep_traces,
        )
    except TacError as exc:
        return _failure(task, str(exc), time.time() - t0)
    return _success(task, res, time.time() - t0)


def plan(
    case: Case,
    ocs: Iterable[OperatingCondition],
    fault_buses: Iterable[int],
    t_switch: float,
    t_end: float,
    keep_traces: bool,
) -> list[Task]:
    tasks = []
    for oc in ocs:
        for b in fault_buses:
            f = Fault.for_case(case, int(b))
            tasks.append(
                Task(str(case.path), oc.to_dict(), f.to_dict(), t_switch, t_end, keep_traces)
            )
    return tasks


def generate(
    case: Case,
    out: str,
    ocs: list[OperatingCondition],
    fault_buses: list[int],
    t_switch: float | None = None,
    t_end: float | None = None,
    workers: int = 1,
    scheduler: str | None = None,
    keep_traces: bool = False,
    progress: bool = True,
    engine: str = "andes",
) -> dict:
    """Run Algorithm 1 into dataset folder ``out`` (created or resumed). Returns a summary.

    ``engine="batch"``: one task per OC, all its faults and combinations in one batched
    integration (:mod:`tac.grid.batch`); the dataset format is the same."""
    from tac.grid.engine import ENGINES

    if engine not in ENGINES:
        raise TacError(f"engine {engine!r}: unknown (available: {', '.join(ENGINES)})")
    from tqdm import tqdm

    t_switch = case.spec.t_switch if t_switch is None else t_switch
    t_end = case.spec.t_end if t_end is None else t_end
    ds = Dataset.create(out, make_meta(case, t_switch, t_end, engine))
    tasks = plan(case, ocs, fault_buses, t_switch, t_end, keep_traces)
    todo = [t for t in tasks if not ds.has_event(t.event_id)]
    summary = {
        "planned": len(tasks),
        "skipped": len(tasks) - len(todo),
        "written": 0,
        "failed": 0,
        "sims": 0,
        "wall_s": 0.0,
    }
    if not todo:
        return summary
    andes_codegen.ensure_code()  # once in the parent (under a lock), so workers find it ready
    t0 = time.time()
    bar = tqdm(total=len(todo), desc=f"{case.case_id} events", unit="ev", disable=not progress)

    def handle(r: dict) -> None:
        if r["ok"]:
            ds.write_event(r["event"])
            summary["written"] += 1
            summary["sims"] += r["n_sims"]
        else:
            t = r["task"]
            ds.write_failure(r["event_id"], t.oc, t.fault, r["reason"])
            summary["failed"] += 1
        bar.update(1)
        bar.set_postfix(sims=summary["sims"], failed=summary["failed"])

    from dask.distributed import Client, LocalCluster, as_completed

    cluster = None
    if scheduler:
        client = Client(scheduler)
    else:
        cluster = LocalCluster(
            n_workers=max(1, workers),
            threads_per_worker=1,
            processes=True,
            ip="127.0.0.1",
            dashboard_address=None,
        )
        client = Client(cluster)
    try:
        # whole OCs stay together on a worker where possible (engine reuse): submit in plan order
        if engine == "batch":
            groups: dict[str, list[Task]] = {}
            for t in todo:
                groups.setdefault(t.oc["name"], []).append(t)
            futures = [
                client.submit(run_oc_tasks, g, pure=False, key=f"tac-{k}-{time.time_ns()}")
                for k, g in groups.items()
            ]
            for fut in as_completed(futures):
                for r in fut.result():
                    handle(r)
        else:
            futures = [
                client.submit(run_task, t, pure=False, key=f"tac-{t.event_id}-{time.time_ns()}")
                for t in todo
            ]
            for fut in as_completed(futures):
                handle(fut.result())
    finally:
        bar.close()
        client.close()
        if cluster is not None:
            cluster.close()
    summary["wall_s"] = time.time() - t0
    return summary
