"""Combination search over a black-box estimate: exhaustive, sequential per DC, local search.

A `score_fn` maps a batch of 0/1 combinations [M, n_c] (uint8) to estimated TA [M]; a search
returns the combination it picks. DCs not in `free` (out of service) are held at 0 and never
searched. Each result counts the combinations evaluated.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

ScoreFn = Callable[[np.ndarray], np.ndarray]


@dataclass
class SearchResult:
    q: np.ndarray  # [n_c] uint8
    value: float
    evaluations: int
    method: str


def _free(n_c: int, free: np.ndarray | None) -> np.ndarray:
    if free is None:
        return np.arange(n_c)
    free = np.asarray(free)
    return np.nonzero(free)[0] if free.dtype == bool else np.asarray(free, dtype=np.int64)


def sub_combos(n_c: int, free_idx: np.ndarray) -> np.ndarray:
    """All 2^len(free) combinations over the free DCs, others 0: [2^f, n_c] uint8."""
    f = len(free_idx)
    k = np.arange(2**f, dtype=np.int64)
    out = np.zeros((2**f, n_c), np.uint8)
    out[:, free_idx] = (k[:, None] >> np.arange(f)) & 1
    return out


def exhaustive(
    score_fn: ScoreFn, n_c: int, free: np.ndarray | None = None, chunk: int = 1 << 16
) -> SearchResult:
    """Evaluate every combination of the free DCs (in chunks) and return the argmin."""
    fi = _free(n_c, free)
    f = len(fi)
    best_v, best_q = np.inf, np.zeros(n_c, np.uint8)
    total = 2**f
    for start in range(0, total, chunk):
        k = np.arange(start, min(total, start + chunk), dtype=np.int64)
        c = np.zeros((len(k), n_c), np.uint8)
        c[:, fi] = (k[:, None] >> np.arange(f)) & 1
        v = np.asarray(score_fn(c), float)
        i = int(np.argmin(v))
        if v[i] < best_v:
            best_v, best_q = float(v[i]), c[i].copy()
    return SearchResult(best_q, best_v, total, "exhaustive")


def sequential(
    score_fn: ScoreFn,
    n_c: int,
    free: np.ndarray | None = None,
    order: np.ndarray | None = None,
    sweeps: int = 1,
    start: np.ndarray | None = None,
) -> SearchResult:
    """The paper's per-DC sequence: from all off, set each DC in turn to whichever of off/on
    gives the lower estimate with the others fixed; `sweeps` > 1 repeats until nothing changes."""
    fi = _free(n_c, free)
    order = fi if order is None else np.asarray(order)
    q = np.zeros(n_c, np.uint8) if start is None else np.asarray(start, np.uint8).copy()
    q[np.setdiff1d(np.arange(n_c), fi)] = 0
    v = float(score_fn(q[None])[0])
    n_eval = 1
    for _ in range(sweeps):
        changed = False
        for dc in order:
            alt = q.copy()
            alt[dc] ^= 1
            va = float(score_fn(alt[None])[0])
            n_eval += 1
            if va < v:
                q, v, changed = alt, va, True
        if not changed:
            break
    return SearchResult(q, v, n_eval, "sequential")


def local_search(
    score_fn: ScoreFn,
    n_c: int,
    free: np.ndarray | None = None,
    restarts: int = 8,
    seed: int = 0,
    two_flip: bool = True,
    max_iter: int = 200,
    kicks: int = 2,
    kick_size: int = 3,
) -> SearchResult:
    """Greedy best-improvement descent from several starts at once (all-off, all-on, the best
    single DC, `restarts` random ones): each iteration evaluates the 1-flip neighbourhoods of all
    active starts in one batch; a start stuck at a 1-flip optimum tries its 2-flip neighbourhood
    (one more batch) before it stops. Then `kicks` rounds of iterated local search: copies of the
    best point with `kick_size` random bits flipped descend the same way. Returns the best found."""
    fi = _free(n_c, free)
    f = len(fi)

    def full(xs: np.ndarray) -> np.ndarray:
        c = np.zeros((len(xs), n_c), np.uint8)
        c[:, fi] = xs
        return c

    if f == 0:
        q = np.zeros(n_c, np.uint8)
        return SearchResult(q, float(score_fn(q[None])[0]), 1, "local")
    rng = np.random.default_rng(seed)
    flips1 = np.eye(f, dtype=np.uint8)
    if two_flip and f >= 2:
        a, b = np.triu_indices(f, 1)
        flips2 = np.zeros((len(a), f), np.uint8)
        flips2[np.arange(len(a)), a] = 1
        flips2[np.arange(len(a)), b] = 1
    else:
        flips2 = np.zeros((0, f), np.uint8)
    # all-off with its 1-flip neighbourhood (= every single DC) in one batch
    base = np.concatenate([np.zeros((1, f), np.uint8), flips1, np.ones((1, f), np.uint8)])
    bv = np.asarray(score_fn(full(base)), float)
    n_eval = len(base)
    X = [base[0], base[1 + int(np.argmin(bv[1:-1]))], base[-1]]
    V = [bv[0], float(np.min(bv[1:-1])), bv[-1]]
    if restarts:
        R = rng.integers(0, 2, (restarts, f)).astype(np.uint8)
        rv = np.asarray(score_fn(full(R)), float)
        n_eval += len(R)
        X += list(R)
        V += list(rv)
    X, V, n = _descend(score_fn, full, np.array(X), np.array(V, float), flips1, flips2, max_iter)
    n_eval += n
    for _ in range(kicks):
        k = int(np.argmin(V))
        m = max(2, restarts)
        K = np.repeat(X[k][None], m, 0)
        for row in K:
            row[rng.choice(f, min(kick_size, f), replace=False)] ^= 1
        kv = np.asarray(score_fn(full(K)), float)
        n_eval += m
        K, kv, n = _descend(score_fn, full, K, kv, flips1, flips2, max_iter)
        n_eval += n
        X, V = np.concatenate([X, K]), np.concatenate([V, kv])
    k = int(np.argmin(V))
    return SearchResult(full(X[k][None])[0], float(V[k]), n_eval, "local")


def _descend(score_fn, full, X, V, flips1, flips2, max_iter):
    """Parallel best-improvement descent of the rows of X (see local_search)."""
    f = X.shape[1]
    n_eval = 0
    active = np.ones(len(X), bool)
    for _ in range(max_iter):
        idx = np.nonzero(active)[0]
        if not len(idx):
            break
        nb = (X[idx, None, :] ^ flips1[None]).reshape(-1, f)
        vals = np.asarray(score_fn(full(nb)), float).reshape(len(idx), f)
        n_eval += nb.shape[0]
        j = vals.argmin(1)
        better = vals[np.arange(len(idx)), j] < V[idx]
        mv = idx[better]
        X[mv] = X[mv] ^ flips1[j[better]]
        V[mv] = vals[better, j[better]]
        stuck = idx[~better]
        if len(stuck) and len(flips2):
            nb = (X[stuck, None, :] ^ flips2[None]).reshape(-1, f)
            vals2 = np.asarray(score_fn(full(nb)), float).reshape(len(stuck), len(flips2))
            n_eval += nb.shape[0]
            j2 = vals2.argmin(1)
            b2 = vals2[np.arange(len(stuck)), j2] < V[stuck]
            mv2 = stuck[b2]
            X[mv2] = X[mv2] ^ flips2[j2[b2]]
            V[mv2] = vals2[b2, j2[b2]]
            active[stuck[~b2]] = False
        else:
            active[stuck] = False
    return X, V, n_eval
