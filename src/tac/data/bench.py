"""`tac bench engines`: simulations per hour, ANDES vs the batch engine, per process and per machine.

Same case, OC, faults, horizon and combinations on both engines, each timed on the data
generator's own worker code (:mod:`tac.data.generate`: ``run_task`` for ANDES, one event at a time
with one ANDES run per combination; ``run_oc_tasks`` for the batch engine, every fault x
combination of the OC in one batched integration):

* per process: one run in this process (ANDES: ``andes_sims`` combinations of the first fault;
  batch: the whole OC), engines built beforehand;
* per machine: the generator's Dask cluster with its default parallelism for the engine
  (:func:`tac.data.generate.default_parallelism`: N worker processes on the N cores, one torch
  thread each), every worker running the same work as the per-process run at the same time (for
  the batch engine one whole-OC task per worker, as a data set of at least N OCs runs), engines
  built in every worker first; the rate is all the workers' simulations over the wall time from
  submission to the last result.

Also: the machine's peak float64 GFLOP/s (a torch matmul on all threads, best of a few) and the
batch engine's achieved GFLOP/s (the flops of its RK4 steps, counted by :class:`FlopCounter`, over
the wall time). Peak memory: this process's peak RSS (``ru_maxrss``) after each part, the
workers' peak RSS summed per machine run, and the torch tensors' own peak on CUDA. The last line
is machine-readable::

    engines speedup=<per-process> per_machine=<x> andes_sims_per_h=<a> batch_sims_per_h=<b> gflops=<g>

(speedup: batch over ANDES sims/h per process; per_machine: the same per machine; a, b: sims/h
per machine; g: the batch engine's achieved GFLOP/s per machine), the line before it the peak.
"""

from __future__ import annotations

import math
import time
from collections import Counter

import numpy as np
import torch
from torch.utils._python_dispatch import TorchDispatchMode
from torch.utils._pytree import tree_leaves

from tac.combos import all_combos

# --- flop counting --------------------------------------------------------------------------------
_MATMUL = {"mm", "bmm", "addmm", "baddbmm", "addbmm", "mv", "addmv", "dot", "vdot"}
_COMPLEX_X4 = {"mul", "mul_", "div", "div_", "reciprocal", "reciprocal_", "addcmul", "addcdiv"}
_COPIES = {"clone", "copy", "copy_", "_to_copy", "fill", "fill_", "zero_", "lift_fresh",
           "lift_fresh_copy", "detach", "alias", "_conj", "conj", "resolve_conj", "resolve_neg"}
_EXTRA_ELEMENTWISE = {"polar", "index_add", "index_add_", "cumsum", "cumprod", "lerp"}


def _is_fc(t) -> bool:
    return isinstance(t, torch.Tensor) and (t.is_floating_point() or t.is_complex())


def op_flops(func, args, kwargs, out) -> int:
    """Real floating-point operations of one ATen op (the :class:`FlopCounter` rule)."""
    name = func.overloadpacket.__name__
    leaves_in = [t for t in tree_leaves((args, kwargs)) if isinstance(t, torch.Tensor)]
    if not any(_is_fc(t) for t in leaves_in):
        return 0  # integer / boolean work (masks, indices)
    outs = [t for t in tree_leaves(out) if isinstance(t, torch.Tensor)]
    cplx = any(t.is_complex() for t in leaves_in + outs)
    if name in _MATMUL:
        a, b = (args[1], args[2]) if name.startswith("add") or name == "baddbmm" else args[:2]
        if name in ("dot", "vdot"):
            n = 2 * a.numel()
        elif name in ("mv", "addmv"):
            n = 2 * a.shape[0] * a.shape[1]
        else:  # [.., m, k] @ [.., k, n]
            batch = a.shape[0] if a.dim() == 3 else 1
            n = 2 * batch * a.shape[-2] * a.shape[-1] * b.shape[-1]
        return n * (4 if cplx else 1)
    if name in _COPIES:
        return 0
    if name.startswith("_foreach_"):
        base = name[len("_foreach_"):]
        first = args[0] if isinstance(args[0], list | tuple) else [args[0]]
        n = sum(t.numel() for t in first if isinstance(t, torch.Tensor))
        return n * ((4 if base in _COMPLEX_X4 else 2) if cplx else 1)
    tags = func.tags
    if torch.Tag.reduction in tags:
        n = leaves_in[0].numel()  # the adds / compares of reducing the input
        return n * (2 if cplx else 1)
    if torch.Tag.pointwise in tags or name in _EXTRA_ELEMENTWISE:
        if name.startswith("index_add"):
            n = args[3].numel()
        else:
            n = sum(t.numel() for t in outs) or max(t.numel() for t in leaves_in)
        return n * ((4 if name in _COMPLEX_X4 else 2) if cplx else 1)
    return 0  # views, indexing, gathers, concatenation, allocation: data movement


class FlopCounter(TorchDispatchMode):
    """Counts the real floating-point operations of the torch ops run inside it.

    The rule, per ATen op (the dispatcher's view, after autograd and composite decomposition):

    * matrix products (``mm``, ``bmm``, ``addmm``, ``baddbmm``, ``addbmm``, ``mv``, ``addmv``,
      ``dot``): ``2 m n k`` (per batch), x4 when complex (a complex multiply-add is four real
      ones);
    * elementwise ops (ATen's ``pointwise`` tag, plus ``polar``, ``index_add``, ``cumsum``, the
      ``_foreach_*`` list ops): one flop per output element; when complex, x4 for
      ``mul``/``div``/``reciprocal`` (and ``addcmul``/``addcdiv``), x2 for the others (a complex
      add is two real adds);
    * reductions (the ``reduction`` tag: ``sum``, ``mean``, ``amax``, ``all`` ...): one flop per
      *input* element (reducing n values takes ~n adds or compares; counting per output element
      would count a 30-machine sum as one flop), x2 when complex;
    * nothing for ops on integer / boolean tensors only (masks, indices), pure copies
      (``clone``, ``copy_``, ``_to_copy``, ``fill_``) and data movement (views, ``index``,
      ``cat``, ``expand``, ``complex``, ``view_as_real``, allocation).

    ``flops`` is the total, ``by_op`` the total per op name."""

    def __init__(self):
        super().__init__()
        self.flops = 0
        self.by_op: Counter = Counter()

    def __torch_dispatch__(self, func, types, args=(), kwargs=None):
        kwargs = kwargs or {}
        out = func(*args, **kwargs)
        n = op_flops(func, args, kwargs, out)
        if n:
            self.flops += n
            self.by_op[func.overloadpacket.__name__] += n
        return out


def rk4_step_flops(model, B: int, h: float) -> int:
    """Flops of one steady RK4 step (fault off) of a batch of ``B`` on an eager Stepper: the
    second step of a fresh one (the first has no IBR voltage guess yet)."""
    from tac.grid.batch.integrate import Stepper

    st = Stepper(model, B, h)
    st.step()
    with FlopCounter() as fc:
        st.step()
    return fc.flops


def _n_steps(t0: float, t1: float, h: float) -> int:
    return max(1, math.ceil((t1 - t0) / h - 1e-9))  # as tac.grid.batch.run integrates a segment


def run_steps(t_fault: float, t_clear: float, t_switch: float, t_end: float,
              h: float) -> tuple[int, int]:
    """RK4 steps of one run_events call: (stage 1, one sample per fault, to switching;
    stage 2, every fault x combination, to the end)."""
    s1 = _n_steps(0.0, t_fault, h) + _n_steps(t_fault, t_clear, h) + _n_steps(t_clear, t_switch, h)
    return s1, _n_steps(t_switch, t_end, h)


def peak_gflops(n: int = 1024, repeats: int = 5, threads: int | None = None) -> float:
    """The machine's float64 matmul rate: ``n x n @ n x n`` on ``threads`` torch threads (default:
    every core), best of ``repeats``, in GFLOP/s (2 n^3 flops a product)."""
    from tac.data.generate import machine_cores

    old = torch.get_num_threads()
    torch.set_num_threads(threads or machine_cores())
    try:
        g = torch.Generator().manual_seed(0)
        a = torch.randn(n, n, dtype=torch.float64, generator=g)
        b = torch.randn(n, n, dtype=torch.float64, generator=g)
        torch.mm(a, b)  # warm-up
        best = math.inf
        for _ in range(repeats):
            t0 = time.perf_counter()
            torch.mm(a, b)
            best = min(best, time.perf_counter() - t0)
    finally:
        torch.set_num_threads(old)
    return 2.0 * n**3 / best / 1e9


# --- the runs ------------------------------------------------------------------------------------
def _machine_run(engine: str, work, workers: int, threads: int, case_path: str,
                 oc: dict) -> dict:
    """``work`` (a Task for ANDES, a list of Tasks for batch) on every worker of a fresh local
    cluster of the generator, at the same time."""
    from tac.data.generate import dask_client, peak_rss_mb, run_oc_tasks, run_task, warm_worker

    fn = run_oc_tasks if engine == "batch" else run_task
    with dask_client(workers, threads) as client:
        addrs = sorted(client.nthreads())
        build = client.run(warm_worker, case_path, oc, engine,
                           work if engine == "batch" else None)  # incl. the batch compile
        t0 = time.time()
        futs = [client.submit(fn, work, workers=[a], allow_other_workers=False, pure=False,
                              key=f"bench-{engine}-{i}-{time.time_ns()}")
                for i, a in enumerate(addrs)]
        res = client.gather(futs)
        wall = time.time() - t0
        rss = client.run(peak_rss_mb)
    rows = [r for x in res for r in (x if isinstance(x, list) else [x])]
    bad = [r for r in rows if not r["ok"]]
    if bad:
        from tac.errors import SimulationError

        raise SimulationError(f"bench engines: {engine} worker run failed: {bad[0]['reason']}")
    n = sum(r["n_sims"] for r in rows)
    n_ok = sum(int(r["event"].ok.sum()) for r in rows)
    return {"workers": len(addrs), "threads": threads, "sims": n, "ok": n_ok, "wall_s": wall,
            "sims_per_h": n / wall * 3600.0, "rss_mb": sum(rss.values()),
            "build_s": max(build.values())}


def bench(case_name: str, oc: str | None = None, n_faults: int | None = None,
          andes_sims: int = 3, t_end: float | None = None, h: float | None = None,
          threads: int | None = None, devices: tuple[str, ...] = ("cpu",),
          cores: int | None = None, batch_parallelism: tuple[int, int] | None = None) -> dict:
    """Run the benchmark (see the module docstring); returns its figures.

    ``threads``: torch threads of the per-process batch run (default: the generator's per-worker
    threads for the batch engine); ``cores``: the cores the per-machine runs use (default:
    every core of this process's affinity); ``batch_parallelism``: (workers, threads) of the
    batch engine's per-machine run instead of the generator's default."""
    from tac.data.generate import (
        Task,
        default_parallelism,
        machine_cores,
        peak_rss_mb,
        run_oc_tasks,
        run_task,
        warm_worker,
        worker_engine,
        worker_plant,
    )
    from tac.grid.batch.run import DEFAULT_H, BatchPlant, run_events
    from tac.grid.case import load_case
    from tac.grid.fault import Fault
    from tac.grid.oc import resolve_oc

    n_cores = cores or machine_cores()
    a_workers, a_threads = default_parallelism("andes", n_cores)
    b_workers, b_threads = batch_parallelism or default_parallelism("batch", n_cores)
    torch.set_num_threads(threads or b_threads)
    case = load_case(case_name)
    sp = case.spec
    t_end = sp.t_end if t_end is None else t_end
    h = h or DEFAULT_H
    faults = list(case.fault_buses)[: n_faults or None]
    combos = all_combos(len(case.dc_ids))
    K = len(combos)
    ocx = resolve_oc(case, oc)
    # the generator's own worker functions, engines prepared as its workers keep them
    worker_engine(case, ocx)
    plant = worker_plant(case, ocx)  # on the same ANDES engine
    tasks = [Task(case.ref, ocx.to_dict(), Fault.for_case(case, b).to_dict(), sp.t_switch,
                  t_end, False) for b in faults]
    rows = np.linspace(0, K - 1, andes_sims).astype(int)
    a_task = Task(**{**tasks[0].__dict__, "combos": combos[rows].tolist()})
    print(f"case {case.case_id} OC {ocx.name}: {len(faults)} faults x {K} combinations, "
          f"horizon {t_end} s, batch step {h:.4f} s; per process: torch threads "
          f"{torch.get_num_threads()}; per machine: {n_cores} cores, ANDES {a_workers} x "
          f"{a_threads}, batch {b_workers} x {b_threads} (workers x torch threads)", flush=True)
    peak = peak_gflops(threads=n_cores)
    out = {"case": case.case_id, "oc": ocx.name, "t_end": t_end, "h": h,
           "n_faults": len(faults), "n_combos": K, "peak_gflops": peak}
    # --- per process ---
    r = run_task(a_task)
    if not r["ok"]:
        from tac.errors import SimulationError

        raise SimulationError(f"bench engines: ANDES run failed: {r['reason']}")
    andes_s = r["wall_s"] / len(rows)
    out["andes_process_sims_per_h"] = andes_rate = 3600.0 / andes_s
    print(f"andes per process: {len(rows)} sims, {andes_s:.2f} s/sim -> {andes_rate:.0f} sims/h "
          f"(peak RSS {peak_rss_mb():.0f} MB)", flush=True)
    s1, s2 = run_steps(sp.t_fault, sp.t_clear, sp.t_switch, t_end, h)
    f1, f2 = rk4_step_flops(plant.model, len(faults), h), rk4_step_flops(plant.model, len(faults) * K, h)
    run_flops = s1 * f1 + s2 * f2
    out["run_flops"] = run_flops
    print(f"batch flops: {f2 / 1e6:.2f} Mflop per RK4 step of B={len(faults) * K} "
          f"({f2 / (len(faults) * K) / 1e3:.1f} kflop per sample-step), {s1} + {s2} steps -> "
          f"{run_flops / 1e9:.3f} Gflop per run", flush=True)
    gen_dev = str(plant.model.device)  # the generator's (auto) device: cuda where present
    runs = [gen_dev] + [d for d in devices if d != gen_dev and not (gen_dev.startswith("cuda")
                                                                   and d == "cuda")]
    for dev in runs:
        if dev.startswith("cuda") and not torch.cuda.is_available():
            print(f"batch[{dev}]: not available, skipped")
            continue
        if dev == gen_dev:  # the generator's worker path (its compiled step made first)
            tw = time.time()
            warm_worker(case.ref, ocx.to_dict(), "batch", tasks)
            print(f"batch[{dev}] warm-up (compile of the step for B={len(faults) * K}, once per "
                  f"process; not timed): {time.time() - tw:.1f} s", flush=True)
            t0 = time.time()
            res = run_oc_tasks(tasks)
            n = sum(x["n_sims"] for x in res if x["ok"])
            n_ok = sum(int(x["event"].ok.sum()) for x in res if x["ok"])
            mem = f"peak RSS {peak_rss_mb():.0f} MB"
        else:
            p = BatchPlant.build(case, ocx, device=dev, andes_engine=plant.andes)
            if dev.startswith("cuda"):
                torch.cuda.reset_peak_memory_stats()
            t0 = time.time()
            rr = run_events(p, faults, combos, t_end=t_end, h=h)
            n, n_ok = sum(len(x.S) for x in rr), sum(int(x.ok.sum()) for x in rr)
            mem = (f"peak CUDA {torch.cuda.max_memory_allocated() / 2**20:.0f} MB"
                   if dev.startswith("cuda") else f"peak RSS {peak_rss_mb():.0f} MB")
        wall = time.time() - t0
        rate = n / wall * 3600.0
        gf = run_flops / wall / 1e9
        print(f"batch[{dev}] per process: {n} sims ({n_ok} ok) in {wall:.1f} s -> {rate:.0f} "
              f"sims/h, {gf:.3f} GFLOP/s, {mem}", flush=True)
        out[f"batch_{dev}_sims_per_h"] = rate
        out[f"batch_{dev}_wall_s"] = wall
        out[f"batch_{dev}_gflops"] = gf
    b_proc = out[f"batch_{gen_dev}_sims_per_h"]
    out["batch_process_sims_per_h"] = b_proc
    # --- per machine ---
    ma = _machine_run("andes", a_task, a_workers, a_threads, case.ref, ocx.to_dict())
    print(f"andes per machine: {ma['workers']} workers x {ma['threads']} thread: {ma['sims']} sims "
          f"in {ma['wall_s']:.1f} s -> {ma['sims_per_h']:.0f} sims/h, peak RSS {ma['rss_mb']:.0f} MB "
          f"summed over workers", flush=True)
    mb = _machine_run("batch", tasks, b_workers, b_threads, case.ref, ocx.to_dict())
    gflops = b_workers * run_flops / mb["wall_s"] / 1e9
    print(f"batch per machine: {mb['workers']} workers x {mb['threads']} thread: {mb['sims']} sims "
          f"({mb['ok']} ok) in {mb['wall_s']:.1f} s -> {mb['sims_per_h']:.0f} sims/h, "
          f"{gflops:.3f} GFLOP/s, peak RSS {mb['rss_mb']:.0f} MB summed over workers "
          f"({mb['rss_mb'] / mb['workers']:.0f} MB per worker, mostly fixed; "
          f"{mb['rss_mb'] / mb['sims'] * 1000:.0f} MB per 1,000 sims of this run; plant build "
          f"{mb['build_s']:.1f} s per worker, not timed)", flush=True)
    out.update(andes_machine=ma, batch_machine=mb, gflops=gflops,
               andes_sims_per_h=ma["sims_per_h"], batch_sims_per_h=mb["sims_per_h"],
               speedup=b_proc / andes_rate, per_machine=mb["sims_per_h"] / ma["sims_per_h"])
    print(f"peak gflops={peak:.1f} (torch float64 matmul 1024x1024, {n_cores} threads, "
          f"best of 5; achieved {gflops / peak * 100:.3g} % of it)")
    print(f"engines speedup={out['speedup']:.1f} per_machine={out['per_machine']:.1f} "
          f"andes_sims_per_h={ma['sims_per_h']:.0f} batch_sims_per_h={mb['sims_per_h']:.0f} "
          f"gflops={gflops:.3f}")
    return out
