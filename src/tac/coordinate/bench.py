"""Decision-latency benchmark: y0 -> q through `Coordinator.decide`, one CPU thread."""

from __future__ import annotations

import time

import numpy as np
import torch

from tac.learn.artifact import TAModel
from tac.learn.models import build_net
from tac.learn.scaling import Scaler, TargetScaler

from .decide import Coordinator


def synthetic_like(model: TAModel, n_c: int, seed: int = 0) -> TAModel:
    """A model of the same structure as `model` but with `n_c` DCs and random weights (timing only)."""
    torch.manual_seed(seed)

    def with_nc(st: dict) -> dict:
        st = dict(st)
        if "members" in st:
            st["members"] = [with_nc(m) for m in st["members"]]
        else:
            st["n_c"] = n_c
        return st

    net = build_net(with_nc(model.net.structure())).eval()
    return TAModel(
        net=net,
        scaler=Scaler(model.scaler.mean.copy(), model.scaler.std.copy()),
        target=TargetScaler(model.target.mu, model.target.sigma),
        case_id="bench",
        case_hash="bench",
        dc_ids=[f"DC{i + 1}" for i in range(n_c)],
        feature_names=list(model.feature_names),
        info={"switch_delays": model.switch_delays},  # a delay-aware model's delay range
        model_id=f"bench-nc{n_c}",
    )


def time_decisions(
    coord: Coordinator,
    y0s: np.ndarray,
    repeats: int,
    method: str | None = None,
    warmup: int = 20,
    in_service=None,
    budget_s: float = 60.0,
    idle_s: float = 0.0,
) -> dict[str, float]:
    """Wall time of `repeats` decisions (cycling through y0s); p50/p99/mean in ms.

    idle_s: sleep that long before each timed decision, as a live coordinator idles between
    frames: on this kind of machine the first decision after any sleep (even 0.5 ms) costs
    ~3x a back-to-back one in CPU time, not in waiting (caches and predictors cold on wake-up).
    """
    for i in range(min(warmup, repeats)):
        coord.decide(y0s[i % len(y0s)], in_service, method)
    ts = []
    t_end = time.perf_counter() + budget_s
    for i in range(repeats):
        if idle_s > 0:
            time.sleep(idle_s)
        t0 = time.perf_counter()
        d = coord.decide(y0s[i % len(y0s)], in_service, method)
        ts.append(time.perf_counter() - t0)
        if time.perf_counter() > t_end and len(ts) >= 5:
            break
    a = np.array(ts) * 1e3
    return {
        "n": len(a),
        "p50_ms": float(np.percentile(a, 50)),
        "p99_ms": float(np.percentile(a, 99)),
        "mean_ms": float(a.mean()),
        "evaluations": d.evaluations,
        "method": d.method,
    }


def random_y0(model: TAModel, n: int, seed: int = 0) -> np.ndarray:
    """Random measured y0 around the training mean (a delay-aware model's delay input is the
    coordinator's to add)."""
    r = np.random.default_rng(seed)
    k = len(model.y0_names)
    return model.scaler.mean[:k] + model.scaler.std[:k] * r.standard_normal((n, k))
