"""f. Decision time of the coordinator (every combination in one batch + argmin), p50 / p99."""

from __future__ import annotations

import time

import numpy as np

from .context import Context
from .reference import PAPER

TITLE = "Decision time"


def run(ctx: Context) -> dict:
    import platform

    import torch

    y0s = np.stack([ev.y0 for ev in ctx.events.values()])
    n = max(10, ctx.cfg.n_decide)
    for i in range(20):  # warm-up
        ctx.coord.decide(y0s[i % len(y0s)])
    wall, inf = [], []
    for i in range(n):
        t0 = time.perf_counter()
        d = ctx.coord.decide(y0s[i % len(y0s)])
        wall.append((time.perf_counter() - t0) * 1e3)
        inf.append(d.inference_ms)
    w = np.asarray(wall)
    return {"n": n, "n_combos": 2**ctx.n_c, "p50_ms": float(np.percentile(w, 50)),
            "p99_ms": float(np.percentile(w, 99)), "mean_ms": float(w.mean()),
            "max_ms": float(w.max()), "threads": torch.get_num_threads(),
            "cpu": platform.processor() or platform.machine(), "method": d.method,
            "params": int(sum(p.numel() for p in ctx.model.net.parameters())), "figures": []}


def render(res: dict, info: dict) -> list[str]:
    return [f"`Coordinator.decide` (every one of the {res['n_combos']} combinations in one batch + "
            f"argmin, method {res['method']}, {res['params']} parameters), {res['n']} decisions on "
            f"the dataset's y0, CPU ({res['cpu']}), {res['threads']} torch thread:", "",
            "| | p50 | p99 | mean | max |", "|---|---:|---:|---:|---:|",
            f"| ours | {res['p50_ms']:.3f} ms | {res['p99_ms']:.3f} ms | {res['mean_ms']:.3f} ms | "
            f"{res['max_ms']:.3f} ms |",
            f"| paper ({PAPER['decision_setup']}) | | | {PAPER['decision_ms']:.0f} ms | |"]
