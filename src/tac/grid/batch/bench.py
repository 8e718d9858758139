"""`tac bench engines`: simulations per hour, ANDES vs the batch engine, in one run.

Same case, OC, horizon and combinations on both: ANDES runs ``andes_sims`` of them (one
simulation at a time, as ``tac data generate`` does), the batch engine every (fault, combination)
of the OC in one integration. Peak memory is the process's peak RSS (``ru_maxrss``) after each
part, and the torch tensors' own peak on CUDA.
"""

from __future__ import annotations

import resource
import time

import numpy as np
import torch

from tac.combos import all_combos
from tac.grid.engine import total_action_batch
from tac.grid.fault import Fault


def _rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def bench(case_name: str, oc: str | None = None, n_faults: int | None = None,
          andes_sims: int = 3, t_end: float | None = None, h: float | None = None,
          threads: int | None = None, devices: tuple[str, ...] = ("cpu",)) -> dict:
    from tac.grid.batch.run import DEFAULT_H, BatchPlant, run_events
    from tac.grid.case import load_case

    if threads:
        torch.set_num_threads(threads)
    case = load_case(case_name)
    t_end = case.spec.t_end if t_end is None else t_end
    h = h or DEFAULT_H
    faults = list(case.fault_buses)[: n_faults or None]
    combos = all_combos(len(case.dc_ids))
    plant = BatchPlant.build(case, oc, device="cpu")
    print(f"case {case.case_id} OC {plant.oc.name}: {len(faults)} faults x {len(combos)} "
          f"combinations, horizon {t_end} s, batch step {h:.4f} s, torch threads "
          f"{torch.get_num_threads()}", flush=True)
    # --- ANDES: a few combinations of the first fault, on the data-generation path ---
    f0 = Fault.for_case(case, faults[0])
    rows = np.linspace(0, len(combos) - 1, andes_sims).astype(int)
    t0 = time.time()
    total_action_batch(case, plant.oc, f0, combos[rows], t_end=t_end, engine=plant.andes)
    andes_s = (time.time() - t0) / len(rows)
    andes_rate = 3600.0 / andes_s
    rss_andes = _rss_mb()
    print(f"andes: {len(rows)} sims, {andes_s:.2f} s/sim -> {andes_rate:.0f} sims/h "
          f"(peak RSS {rss_andes:.0f} MB)", flush=True)
    out = {"case": case.case_id, "oc": plant.oc.name, "t_end": t_end, "h": h,
           "n_faults": len(faults), "n_combos": len(combos), "andes_sims_per_h": andes_rate}
    for dev in devices:
        if dev.startswith("cuda") and not torch.cuda.is_available():
            print(f"{dev}: not available, skipped")
            continue
        p = plant if dev == "cpu" else BatchPlant.build(case, plant.oc, device=dev,
                                                          andes_engine=plant.andes)
        if dev.startswith("cuda"):
            torch.cuda.reset_peak_memory_stats()
        t0 = time.time()
        res = run_events(p, faults, combos, t_end=t_end, h=h)
        wall = time.time() - t0
        n = sum(len(r.S) for r in res)
        n_ok = sum(int(r.ok.sum()) for r in res)
        rate = n / wall * 3600.0
        mem = (f"peak CUDA {torch.cuda.max_memory_allocated() / 2**20:.0f} MB"
               if dev.startswith("cuda") else f"peak RSS {_rss_mb():.0f} MB")
        print(f"batch[{dev}]: {n} sims ({n_ok} ok) in {wall:.1f} s -> {rate:.0f} sims/h, "
              f"{mem}", flush=True)
        out[f"batch_{dev}_sims_per_h"] = rate
        out[f"batch_{dev}_wall_s"] = wall
    b = out.get("batch_cpu_sims_per_h", max(v for k, v in out.items() if k.endswith("sims_per_h")))
    out["speedup"] = b / andes_rate
    print(f"engines speedup={out['speedup']:.1f} andes_sims_per_h={andes_rate:.0f} "
          f"batch_sims_per_h={b:.0f}")
    return out
