"""`tac bench decide`: decision latency y0 -> q on one CPU thread."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch

from tac.learn.artifact import load_model

from .bench import random_y0, synthetic_like, time_decisions
from .decide import Coordinator

IDLE_S = 1 / 60  #: a live coordinator idles between PMU frames (one 60 fps report)


def _line(tag: str, r: dict) -> str:
    return (
        f"{tag:<34} method={r['method']:<10} evals={r['evaluations']:<8} n={r['n']:<5} "
        f"p50_ms={r['p50_ms']:.3f} p99_ms={r['p99_ms']:.3f} mean_ms={r['mean_ms']:.3f}"
    )


def cmd_bench_decide(a: argparse.Namespace) -> int:
    torch.set_num_threads(a.threads)
    model = load_model(a.model)
    y0s = random_y0(model, 256, a.seed)
    results: dict[str, dict] = {}
    print(
        f"model {model.model_id}: {model.net.structure()} "
        f"({sum(p.numel() for p in model.net.parameters())} parameters), torch threads "
        f"{torch.get_num_threads()}"
    )
    coord = Coordinator(model)
    r = time_decisions(coord, y0s, a.repeats)
    results[f"model_nc{model.n_c}"] = r
    print(_line(f"model n_c={model.n_c} ({2**model.n_c} combos)", r))
    r = time_decisions(coord, y0s, min(a.repeats, 300), idle_s=IDLE_S)
    results[f"model_nc{model.n_c}_after_idle"] = r
    print(_line(f"  each after {IDLE_S * 1e3:.1f} ms idle (live)", r))
    mask = np.ones(model.n_c, bool)
    mask[0] = False
    r = time_decisions(coord, y0s, a.repeats, in_service=mask)
    results[f"model_nc{model.n_c}_one_out"] = r
    print(_line(f"model n_c={model.n_c}, {model.dc_ids[0]} out", r))
    for n_c in a.n_c:
        m = synthetic_like(model, n_c, a.seed)
        c = Coordinator(m, max_exhaustive=max(n_c, 16) if a.exhaustive_large else 16)
        reps = a.repeats if n_c <= 12 else max(5, a.repeats // 20)
        r = time_decisions(c, y0s, reps, method="exhaustive", budget_s=a.budget_s)
        results[f"nc{n_c}_exhaustive"] = r
        print(_line(f"n_c={n_c} ({2**n_c} combos) random weights", r))
        r = time_decisions(c, y0s, max(20, a.repeats // 10), method="local", budget_s=a.budget_s)
        results[f"nc{n_c}_local"] = r
        print(_line(f"n_c={n_c} local search", r))
        if n_c > 16:  # the coordinator as deployed: no table beyond 16 DCs, auto = local
            r = time_decisions(Coordinator(m), y0s, max(20, a.repeats // 10), budget_s=a.budget_s)
            results[f"nc{n_c}_auto"] = r
            print(_line(f"n_c={n_c} auto (no table)", r))
        if a.check_local and n_c <= 20:
            agree, regrets = 0, []
            for y in y0s[: a.check_local]:
                ex = c.decide(y, method="exhaustive")
                d = c.decide(y, method="local")
                agree += int(np.array_equal(d.q, ex.q))
                regrets.append(max(0.0, d.S_hat_chosen / ex.S_hat_chosen - 1))
            results[f"nc{n_c}_local_vs_exhaustive"] = {
                "n": a.check_local,
                "agree": agree / a.check_local,
                "mean_regret": float(np.mean(regrets)),
                "max_regret": float(max(regrets)),
            }
            print(
                f"  local vs exhaustive on {a.check_local} y0: same q {agree}/{a.check_local}, "
                f"estimated regret mean {100 * np.mean(regrets):.3f} % "
                f"max {100 * max(regrets):.3f} %"
            )
    if model.n_c == 7:
        r128 = results["model_nc7"]
        tag = "model"
    else:
        m7 = synthetic_like(model, 7, a.seed)
        r128 = time_decisions(Coordinator(m7), y0s, a.repeats)
        tag = "same structure, 7 DCs, random weights"
        print(_line("n_c=7 (128 combos) " + tag, r128))
    if a.json:
        Path(a.json).parent.mkdir(parents=True, exist_ok=True)
        Path(a.json).write_text(
            json.dumps(
                {
                    "model": model.model_id,
                    "threads": a.threads,
                    "results": results,
                    "combos128": tag,
                },
                indent=1,
            )
        )
    print(f"decide combos=128 p50_ms={r128['p50_ms']:.3f} p99_ms={r128['p99_ms']:.3f}")
    return 0


def register(cli) -> None:
    p = cli.command(
        "bench",
        "decide",
        help="decision latency y0 -> q (p50/p99, one CPU thread)",
        func=cmd_bench_decide,
    )
    p.add_argument("--model", required=True, help="model folder")
    p.add_argument("--repeats", type=int, default=2000)
    p.add_argument(
        "--n-c",
        nargs="*",
        type=int,
        default=[10, 15, 20],
        help="also time same-structure random-weight models with these numbers of DCs",
    )
    p.add_argument(
        "--exhaustive-large",
        action="store_true",
        default=True,
        help="pre-build all combinations for the large n_c too (default on)",
    )
    p.add_argument(
        "--check-local",
        type=int,
        default=20,
        help="compare local search to exhaustive on this many y0 per n_c (0 = skip)",
    )
    p.add_argument("--budget-s", type=float, default=20.0, help="time cap per timing series")
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", default=None, help="also write the results here")
