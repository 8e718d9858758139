"""The linearised plant A(q) per switching status q, from ANDES's EIG routine or the batch engine.

``linearisation="andes"`` (:class:`Linearizer`): the plant is the one :class:`tac.grid.andes_engine.AndesEngine` builds for a (case, OC); the DCs'
``q`` are set on it at the pre-fault equilibrium and ANDES EIG reduces the DAE Jacobians to the
state matrix ``A = T^-1 (fx - fy gy^-1 gx)``. States that ANDES leaves fully decoupled (unused PI
integrators of REECA1 with their flags at 0: a bare ``1e-9`` diagonal) are dropped. Models are cached
per (case hash, OC, q) in memory and, optionally, as ``.npz`` files in a cache folder.

``linearisation="batch"`` (:class:`BatchLinearizer`): the batch engine's own right-hand side,
differentiated by torch autograd at the equilibrium with the fault off
(:mod:`tac.grid.batch.linearise`; the algebraic variables are eliminated inside the model, as
``fx - fy gy^-1 gx`` does in EIG), each DC's loop term added with its ``q``. The states are the
batch model's (flat, in :func:`tac.grid.batch.linearise.state_names` order); the same rule drops
the decoupled ones. It needs no ANDES time-domain run, so it decides every event the batch
engine simulates.
"""

from __future__ import annotations

import hashlib
import json
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tac.errors import ConfigError
from tac.grid.case import Case, load_case
from tac.grid.oc import OperatingCondition, resolve_oc

_MEM: dict[str, LinearModel] = {}
LINEARISATIONS = ("andes", "batch")


@dataclass(frozen=True)
class LinearModel:
    """x' = A x about the pre-fault equilibrium, for one switching status ``q``."""

    key: str
    q: tuple[float, ...]
    A: np.ndarray  # [n, n]
    mu: np.ndarray  # [n] eigenvalues
    N: np.ndarray  # [n, n] right eigenvectors (columns)
    x_names: tuple[str, ...]  # the n states (ANDES names, or the batch model's)
    x_pos: np.ndarray  # [n] index of each state in the engine's full state vector
    omega_idx: np.ndarray  # [p] rows of the machine speeds, in engine machine order

    @property
    def n(self) -> int:
        return len(self.mu)

    def project(self, x_full: np.ndarray) -> np.ndarray:
        """A full state deviation (ANDES's, or the batch model's) restricted to these states."""
        return np.asarray(x_full, float)[self.x_pos]


def check_q(case: Case, q) -> tuple[float, ...]:
    """``q`` as a tuple of n_c floats in [0, 1]; ConfigError naming the problem otherwise."""
    try:
        arr = np.asarray(q, float).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"case {case.case_id}: q {q!r} is not a vector of numbers") from exc
    n_c = len(case.dc_ids)
    if arr.size != n_c:
        raise ConfigError(
            f"case {case.case_id}: q has {arr.size} entries, the case has {n_c} DCs "
            f"({case.dc_ids})"
        )
    if not np.all(np.isfinite(arr)) or np.any(arr < 0) or np.any(arr > 1):
        raise ConfigError(f"case {case.case_id}: q {arr.tolist()} must lie in [0, 1]")
    return tuple(round(float(v), 9) for v in arr)


def model_key(case: Case, oc: OperatingCondition, q: tuple[float, ...],
              linearisation: str = "andes") -> str:
    """Cache key of (case hash, OC, q) and the linearisation (ANDES keys as before)."""
    key = [case.hash, oc.name, oc.load_scale, oc.wind_scale, list(q)]
    raw = json.dumps(key if linearisation == "andes" else [*key, linearisation], sort_keys=True)
    return hashlib.sha1(raw.encode()).hexdigest()[:20]


class Linearizer:
    """Builds (and caches) :class:`LinearModel` for one (case, OC) on an ANDES plant."""

    linearisation = "andes"

    def __init__(
        self,
        case: Case | str,
        oc: OperatingCondition | str | None = None,
        engine=None,
        cache_dir: str | Path | None = None,
    ) -> None:
        self.case = case if isinstance(case, Case) else load_case(case)
        self.oc = resolve_oc(self.case, oc)
        self._engine = engine
        self.cache_dir = Path(cache_dir) if cache_dir is not None else None
        self.n_eig = 0  # EIG runs made (cache misses)

    @property
    def engine(self):
        """The ANDES engine (built on first use)."""
        if self._engine is None:
            from tac.grid.andes_engine import AndesEngine

            self._engine = AndesEngine(self.case, self.oc)
        return self._engine

    @property
    def machine_H(self) -> np.ndarray:
        return self.engine.machine_H

    def model(self, q) -> LinearModel:
        """A(q) and its eigen-decomposition (cached)."""
        return _cached(self, q)

    def _linearise(self, key: str, q: tuple[float, ...]) -> LinearModel:
        eng = self.engine
        ss = eng.ss
        eng.reset()  # the pre-fault equilibrium, q = 0
        for dc, v in zip(self.case.dc_ids, q, strict=True):
            eng.set_q(dc, v)
        with warnings.catch_warnings():  # EIG's left eigenvectors (unused here) are ill-posed
            warnings.simplefilter("ignore")
            eng.eigen()  # sets the algebraic copy of q, refreshes the Jacobians, runs EIG
        A = np.array(ss.EIG.As, float)
        names = [str(s) for s in ss.EIG.x_name]
        eng.reset()
        self.n_eig += 1
        keep = coupled(A)
        A = A[np.ix_(keep, keep)]
        names = [s for s, k in zip(names, keep, strict=True) if k]
        full = {str(s): i for i, s in enumerate(ss.dae.x_name)}
        x_pos = np.array([full[s] for s in names], int)
        local = {s: i for i, s in enumerate(names)}
        omega_idx = np.array([local[str(ss.dae.x_name[a])] for a in eng.omega_addr], int)
        mu, N = np.linalg.eig(A)
        return LinearModel(key, q, A, mu, N, tuple(names), x_pos, omega_idx)


class BatchLinearizer:
    """:class:`LinearModel` for one (case, OC) from the batch engine's autograd Jacobian."""

    linearisation = "batch"

    def __init__(self, case: Case | str, oc: OperatingCondition | str | None = None,
                 plant=None, cache_dir: str | Path | None = None, frozen: bool = False) -> None:
        """``frozen``: the states on an anti-windup limit at the equilibrium frozen, as ANDES EIG
        has them (:func:`tac.grid.batch.linearise.at_limit_rows`); by default differentiated
        from inside the limit, as the nonlinear model moves off it (a converter at zero output,
        on its lower power limit, still answers its DC's positive modulation)."""
        self.case = case if isinstance(case, Case) else load_case(case)
        self.frozen = frozen
        if frozen:
            self.linearisation = "batch-frozen"
        self.oc = resolve_oc(self.case, oc)
        self._plant = plant
        self._loops = None
        self.cache_dir = Path(cache_dir) if cache_dir is not None else None
        self.n_eig = 0  # linearisations made (cache misses)

    @property
    def plant(self):
        """The batch plant (:class:`tac.grid.batch.run.BatchPlant`, built on first use)."""
        if self._plant is None:
            from tac.grid.batch.run import BatchPlant

            self._plant = BatchPlant.build(self.case, self.oc)
        return self._plant

    @property
    def machine_H(self) -> np.ndarray:
        return np.asarray(self.plant.model.H, float).copy()

    def loops(self):
        """A(0) and the DC loop terms (:func:`tac.grid.batch.linearise.dc_loops`), with the
        states every status keeps (coupled in A(0) or in a loop term) and the speed rows."""
        if self._loops is None:
            from tac.grid.batch.linearise import dc_loops
            from tac.grid.batch.run import _dc_positions

            m = self.plant.model
            lp = dc_loops(m, frozen=self.frozen)
            pattern = np.abs(lp.A0)
            for r, c, blk in zip(lp.rows, lp.cols, lp.blocks, strict=True):
                pattern[np.ix_(r, c)] += np.abs(blk)
            keep = np.flatnonzero(coupled(pattern))
            w0 = m.pos_of[("GENROU", "omega")]
            start = sum(m.pd.dev[mod].n for mod, _ in m.keys[:w0])
            local = {int(i): k for k, i in enumerate(keep)}
            omega_idx = np.array([local[start + g] for g in range(m.ng)], int)
            self._loops = (lp, keep, omega_idx, np.array(_dc_positions(self.plant), int))
        return self._loops

    def model(self, q) -> LinearModel:
        """A(q) and its eigen-decomposition (cached)."""
        return _cached(self, q)

    def _linearise(self, key: str, q: tuple[float, ...]) -> LinearModel:
        lp, keep, omega_idx, dc_pos = self.loops()
        A = lp.A(np.asarray(q, float)[dc_pos])[np.ix_(keep, keep)]
        self.n_eig += 1
        mu, N = np.linalg.eig(A)
        return LinearModel(key, q, A, mu, N, tuple(lp.names[i] for i in keep), keep.copy(),
                           omega_idx)


def coupled(A: np.ndarray) -> np.ndarray:
    """The states with any off-diagonal coupling (the others are decoupled: dropped)."""
    off = np.abs(A - np.diag(np.diag(A)))
    return (off.sum(axis=0) + off.sum(axis=1)) > 0


def make_linearizer(case: Case | str, oc=None, linearisation: str = "andes", engine=None,
                    cache_dir=None):
    """:class:`Linearizer` (ANDES EIG) or :class:`BatchLinearizer` (``engine``: an ANDES engine,
    or for ``batch`` a :class:`tac.grid.batch.run.BatchPlant`)."""
    if linearisation not in LINEARISATIONS:
        raise ConfigError(f"MBC: linearisation {linearisation!r} must be one of "
                          f"{LINEARISATIONS}")
    if linearisation == "batch":
        return BatchLinearizer(case, oc, plant=engine, cache_dir=cache_dir)
    return Linearizer(case, oc, engine=engine, cache_dir=cache_dir)


def _cached(lin, q) -> LinearModel:
    qt = check_q(lin.case, q)
    key = model_key(lin.case, lin.oc, qt, lin.linearisation)
    if key in _MEM:
        return _MEM[key]
    path = lin.cache_dir / f"A_{key}.npz" if lin.cache_dir is not None else None
    if path is not None and path.is_file():
        lm = _load(path, key, qt)
    else:
        lm = lin._linearise(key, qt)
        if path is not None:
            _save(path, lm)
    _MEM[key] = lm
    return lm


def _save(path: Path, lm: LinearModel) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(
        path, A=lm.A, mu=lm.mu, N=lm.N, x_names=np.array(lm.x_names), x_pos=lm.x_pos,
        omega_idx=lm.omega_idx, q=np.array(lm.q),
    )


def _load(path: Path, key: str, q: tuple[float, ...]) -> LinearModel:
    d = np.load(path, allow_pickle=False)
    return LinearModel(
        key, q, d["A"], d["mu"], d["N"], tuple(str(s) for s in d["x_names"]), d["x_pos"],
        d["omega_idx"],
    )


def clear_cache() -> None:
    """Forget the in-memory models (the disk cache is kept)."""
    _MEM.clear()
