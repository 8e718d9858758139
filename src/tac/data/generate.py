"""Algorithm 1 of the paper: OCs x faults x 2^n_c combinations -> a TAC dataset.

One *event* (OC, fault) is one task: all its combinations run in one worker on one ANDES system
(``TDS.reinit`` between combinations). With the batch engine one task is all the faults of one OC
in one batched integration (split into fault chunks when there are fewer OCs than workers, so
that every core has work). Tasks run on a Dask cluster: a local one on 127.0.0.1 by default, or
the user's scheduler address. By default the local cluster uses the whole machine: one worker
process per core of this process's affinity (``os.sched_getaffinity``) with the torch threads per
worker chosen for the engine (:func:`default_parallelism`). Finished events are written
atomically by the client as they arrive, so a killed run loses at most the events in flight and a
rerun skips what is on disk. An event whose features cannot be formed (OC infeasible, fault not
solving before the switching time) is recorded under ``failed/`` with its reason.
"""

from __future__ import annotations

import math
import os
import platform
import resource
import time
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from datetime import UTC, datetime

import numpy as np

from tac.data.dataset import Dataset, DatasetMeta, Event
from tac.errors import TacError
from tac.grid import andes_codegen
from tac.grid.case import Case, load_case
from tac.grid.fault import Fault
from tac.grid.features import FEATURES, check_timing
from tac.grid.oc import OperatingCondition


@dataclass
class Task:
    case_path: str
    oc: dict
    fault: dict
    t_switch: float
    t_end: float
    keep_traces: bool
    combos: list[list[int]] | None = None  # None: every combination (a subset: `tac bench`)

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
        dc_design=case.design or "",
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
        features=FEATURES.tag,
        versions=versions(),
        created=datetime.now(UTC).isoformat(timespec="seconds"),
    )


def machine_cores() -> int:
    """The cores this process may run on (its affinity; the cgroup / taskset view)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def default_parallelism(engine: str, n_cores: int | None = None) -> tuple[int, int]:
    """(worker processes, torch threads per worker) that use ``n_cores`` cores (default: all of
    :func:`machine_cores`) for ``engine``.

    ANDES: one simulation is serial (sparse DAE solves, Python-level device loops), so one
    process per core with one thread each.

    batch: one process per core with one torch thread each, not one process with ``n_cores``
    threads. Measured on the project's shared 2-core machine (load average 4-5 from other work at
    the time), the batch engine's per-machine run of ``tac bench engines`` (every worker running
    every fault x combination of the base OC on the generator's worker code), back to back:
    Kundur, 20 s horizon: 2 processes x 1 thread 7,076 and 8,651 sims/h, 1 process x 2 threads
    1,028 and 973 sims/h; WECC-179, 4 s horizon: 2 x 1 159,929 sims/h, 1 x 2 33,610 sims/h. One
    RK4 step is hundreds of small ops on ``[n_dev, B]`` tensors (mostly under torch's
    32k-element intra-op grain), so extra threads buy little even on idle cores and OpenMP
    workers spinning at barriers cost a lot on busy ones (steady steps alone: Kundur B=48 9.4 ms
    on 1 thread vs 547 ms on 2; WECC-179 B=1408 172 ms vs 4,761 ms); worker processes share
    nothing. The generator splits an OC's faults across workers when there are fewer OCs than
    workers (:func:`batch_groups`), so that one-OC data sets use every core too."""
    n = machine_cores() if n_cores is None else max(1, int(n_cores))
    if engine not in ("andes", "batch"):
        raise TacError(f"engine {engine!r}: unknown (available: andes, batch)")
    return n, 1


def _init_worker(threads: int) -> int:
    """Worker side: torch threads of this process (Dask's nanny starts workers with
    OMP_NUM_THREADS=1)."""
    import torch

    torch.set_num_threads(max(1, int(threads)))
    return torch.get_num_threads()


def peak_rss_mb() -> float:
    """Peak resident set size of this process, MB (``ru_maxrss``)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


@contextmanager
def dask_client(workers: int, threads: int = 1, scheduler: str | None = None) -> Iterator:
    """A Dask client: on ``scheduler`` if given, else on a local cluster of ``workers`` worker
    processes (one task thread each) listening on 127.0.0.1 only, no dashboard. Every worker's
    torch threads are set to ``threads``."""
    from dask.distributed import Client, LocalCluster

    cluster = None
    if scheduler:
        client = Client(scheduler)
    else:
        cluster = LocalCluster(
            n_workers=max(1, workers),
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address=None,
        )
        client = Client(cluster)
    try:
        if cluster is not None:
            client.wait_for_workers(max(1, workers))
        client.run(_init_worker, threads)
        yield client
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


# per worker process: the engines of the OC it is working on (building ANDES costs seconds);
# one OC at a time keeps memory flat
_WORKER: dict = {}


def _slot(case: Case, oc: OperatingCondition) -> dict:
    key = (case.hash, oc)
    if _WORKER.get("key") != key:
        _WORKER.clear()
        _WORKER["key"] = key
    return _WORKER


def worker_engine(case: Case, oc: OperatingCondition):
    """The ANDES engine of (case, OC) in this process, built on first use."""
    from tac.grid.factory import make_engine

    s = _slot(case, oc)
    if s.get("andes") is None:
        s["andes"] = make_engine("andes", case, oc)
    return s["andes"]


def worker_plant(case: Case, oc: OperatingCondition):
    """The batch plant of (case, OC) in this process, built on first use (on this process's
    ANDES engine of the OC if it has one)."""
    from tac.grid.batch.run import BatchPlant

    s = _slot(case, oc)
    if s.get("batch") is None:
        s["batch"] = BatchPlant.build(case, oc, andes_engine=s.get("andes"))
    return s["batch"]


def warm_worker(case_path: str, oc: dict, engine: str, tasks: list[Task] | None = None) -> float:
    """Build the worker's engine for (case, OC) ahead of timed work, and with the batch engine
    ``tasks`` its compiled step for their batch size (a few steps); returns the seconds."""
    t0 = time.time()
    case, oc_ = load_case(case_path), OperatingCondition.from_dict(oc)
    plant = (worker_plant if engine == "batch" else worker_engine)(case, oc_)
    if engine == "batch" and tasks:
        from tac.grid.batch.run import DEFAULT_H, run_events

        t = tasks[0]
        run_events(plant, [Fault(**k.fault) for k in tasks], t.combos, t_switch=t.t_switch,
                   t_end=t.t_switch + 3 * DEFAULT_H, raise_pre=False)
    return time.time() - t0


def run_oc_tasks(tasks: list[Task]) -> list[dict]:
    """Worker side, batch engine: every fault of one OC (or a chunk of them) in one batched
    integration."""
    from tac.grid.batch.run import run_events

    t0 = time.time()
    task = tasks[0]
    try:
        case = load_case(task.case_path)
        oc = OperatingCondition.from_dict(task.oc)
        plant = worker_plant(case, oc)
        results = run_events(plant, [Fault(**t.fault) for t in tasks], task.combos,
                             t_switch=task.t_switch, t_end=task.t_end,
                             keep_traces=task.keep_traces, raise_pre=False)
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
    if res.angles is not None:  # what y02 was read from: its span can be re-read (jitter, noise)
        t, a_gen, a_ref = res.angles
        extra.update(y02_t=np.asarray(t), y02_angles=np.column_stack([a_gen, a_ref]))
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
    from tac.grid.combination_runs import total_action_batch

    t0 = time.time()
    try:
        case = load_case(task.case_path)
        oc = OperatingCondition.from_dict(task.oc)
        eng = worker_engine(case, oc)
        fault = Fault(**task.fault)
        res = total_action_batch(
            case,
            oc,
            fault,
            task.combos,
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
                Task(case.ref, oc.to_dict(), f.to_dict(), t_switch, t_end, keep_traces)
            )
    return tasks


def batch_groups(tasks: list[Task], workers: int) -> list[list[Task]]:
    """The batch engine's tasks: the events of one OC together (one batched integration), in
    plan order; when there are fewer OCs than ``workers``, each OC's faults are split into
    contiguous chunks so that there are at least ``workers`` tasks (as far as faults allow)."""
    groups: dict[str, list[Task]] = {}
    for t in tasks:
        groups.setdefault(t.oc["name"], []).append(t)
    n_split = max(1, math.ceil(max(1, workers) / max(1, len(groups))))
    out = []
    for g in groups.values():
        n = min(n_split, len(g))
        size = math.ceil(len(g) / n)
        out.extend(g[i : i + size] for i in range(0, len(g), size))
    return out


def generate(
    case: Case,
    out: str,
    ocs: list[OperatingCondition],
    fault_buses: list[int],
    t_switch: float | None = None,
    t_end: float | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    keep_traces: bool = False,
    progress: bool = True,
    engine: str = "andes",
    threads: int | None = None,
) -> dict:
    """Run Algorithm 1 into dataset folder ``out`` (created or resumed). Returns a summary.

    ``workers`` / ``threads``: local worker processes and torch threads per worker (default:
    :func:`default_parallelism` for the engine on every core of this machine; ``workers=1`` runs
    one worker process). ``engine="batch"``: one task per OC (or per chunk of its faults, see
    :func:`batch_groups`), all its faults and combinations in one batched integration
    (:mod:`tac.grid.batch`); the dataset format is the same. The summary has the planned /
    skipped / written / failed events, the simulations, the wall time, the parallelism and the
    workers' peak RSS summed (``peak_rss_mb``)."""
    from tac.grid.factory import ENGINES

    if engine not in ENGINES:
        raise TacError(f"engine {engine!r}: unknown (available: {', '.join(ENGINES)})")
    from tqdm import tqdm

    d_workers, d_threads = default_parallelism(engine)
    workers = d_workers if workers is None else max(1, int(workers))
    threads = d_threads if threads is None else max(1, int(threads))
    t_switch = case.spec.t_switch if t_switch is None else t_switch
    t_end = case.spec.t_end if t_end is None else t_end
    check_timing(case, case.spec.t_clear, t_switch, t_end)  # every event gets its y02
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
        "workers": workers,
        "threads": threads,
    }
    if not todo:
        return summary
    andes_codegen.ensure_code()  # once in the parent (under a lock), so workers find it ready
    n_combos = 2 ** len(case.dc_ids)
    t0 = time.time()
    bar = tqdm(total=len(todo) * n_combos, desc=f"{case.case_id} sims", unit="sim",
               disable=not progress)
    done = {"events": 0, "sims": 0}

    def handle(r: dict) -> None:
        if r["ok"]:
            ds.write_event(r["event"])
            summary["written"] += 1
            summary["sims"] += r["n_sims"]
        else:
            t = r["task"]
            ds.write_failure(r["event_id"], t.oc, t.fault, r["reason"])
            summary["failed"] += 1
        done["events"] += 1
        done["sims"] += n_combos
        bar.update(n_combos)
        el = time.time() - t0
        bar.set_postfix(sims_per_s=f"{done['sims'] / el:.2f}" if el > 0 else "-",
                        events=f"{done['events']}/{len(todo)}", failed=summary["failed"])

    from dask.distributed import as_completed

    try:
        with dask_client(workers, threads, scheduler) as client:
            summary["scheduler"] = client.scheduler.address
            # whole OCs stay together on a worker where possible (engine reuse): submit in
            # plan order
            if engine == "batch":
                futures = [
                    client.submit(run_oc_tasks, g, pure=False,
                                  key=f"tac-{g[0].event_id}-{time.time_ns()}")
                    for g in batch_groups(todo, workers)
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
            summary["peak_rss_mb"] = round(sum(client.run(peak_rss_mb).values()), 1)
    finally:
        bar.close()
    summary["wall_s"] = time.time() - t0
    return summary
