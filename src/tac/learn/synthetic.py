"""An analytic, Total-Action-like test system (for tests and benchmarks, not for results).

Modes i = 1..m with frequency w_i. An operating condition o (a few scalars) sets the tie-line flows
y01 and the open-loop damping; a fault at bus b excites each mode with amplitude A_i(b, o), seen in
the clearing-time frequency deviations y02 through fixed mode shapes. DC l adds damping c_il to
mode i, with saturation and pairwise adverse interactions, so S depends on the combination
non-additively and the best combination depends on (o, b):

    zeta_i = max(zeta_min, zeta0_i(o) + sum_l q_l c_il - kappa (sum_l q_l c_il)^2
                 - sum_{l<m} q_l q_m d_lm,i)
    S = sum_i A_i^2 / (2 zeta_i w_i)
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tac.combos import all_combos
from tac.data.dataset import Dataset, DatasetMeta, Event
from tac.grid.features import FEATURES

DEFAULT_FAULTS = ("13", "7", "28", "27", "6", "57", "69", "107", "154", "157", "85")


@dataclass
class SyntheticSystem:
    n_c: int = 4
    n_tl: int = 5
    n_g: int = 6
    n_modes: int = 4
    n_oc_dims: int = 3
    seed: int = 0
    faults: tuple[str, ...] = DEFAULT_FAULTS

    def __post_init__(self) -> None:
        r = np.random.default_rng(self.seed)
        m, n_c = self.n_modes, self.n_c
        self.w = 2 * np.pi * r.uniform(0.3, 1.5, m)
        self.zeta0 = r.uniform(0.01, 0.05, m)
        self.zeta_oc = r.normal(0, 0.006, (m, self.n_oc_dims))
        self.c = r.uniform(0.0, 0.05, (m, n_c)) * (r.random((m, n_c)) < 0.6)
        self.c_oc = r.normal(0, 0.15, (m, n_c))  # DC effectiveness depends on the OC
        self.kappa = 6.0
        d = r.uniform(0, 0.02, (m, n_c, n_c)) * (r.random((m, n_c, n_c)) < 0.3)
        self.d = np.triu(d, 1)
        self.P0 = r.uniform(-300, 300, self.n_tl)
        self.L = r.normal(0, 80, (self.n_tl, self.n_oc_dims))
        self.shapes = r.normal(0, 1, (m, self.n_g))
        base = {f: r.gamma(1.5, 1.0, m) for f in self.faults}
        # corridor 13 - 7: the buses in between excite the modes like a blend of the two ends
        for f, a in (("28", 0.25), ("27", 0.5), ("6", 0.75)):
            if f in base and "13" in base and "7" in base:
                base[f] = (1 - a) * base["13"] + a * base["7"]
        self.excite = base
        self.ex_oc = r.normal(0, 0.2, (m, self.n_oc_dims))

    def random_oc(self, rng: np.random.Generator) -> np.ndarray:
        return rng.uniform(-1, 1, self.n_oc_dims)

    def y0(self, o: np.ndarray, fault: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        A = self.excite[fault] * np.exp(self.ex_oc @ o) * 0.01
        y01 = self.P0 + self.L @ o
        y02 = A @ self.shapes
        return y01, y02, A

    def total_action(self, o: np.ndarray, A: np.ndarray, combos: np.ndarray) -> np.ndarray:
        q = np.asarray(combos, float)  # [K, n_c]
        c = self.c * (1 + self.c_oc * o[0])
        c = np.clip(c, 0, None)
        lin = q @ c.T  # [K, m]
        inter = np.stack([((q @ di) * q).sum(1) for di in self.d], 1)
        zeta = self.zeta0 + self.zeta_oc @ o
        z = zeta[None] + lin - self.kappa * lin**2 - inter
        z = np.maximum(z, 0.004)
        return (A[None] ** 2 / (2 * z * self.w[None])).sum(1)

    def make_dataset(
        self,
        root: str | Path,
        n_oc: int = 6,
        seed: int | None = None,
        faults: tuple[str, ...] | None = None,
        case_id: str = "synthetic",
        t_switch: float = 2.55,
    ) -> Dataset:
        rng = np.random.default_rng(self.seed + 1 if seed is None else seed)
        faults = faults or self.faults
        meta = DatasetMeta(
            case_id=case_id,
            case_hash=f"synthetic-{self.seed}-{self.n_c}",
            dc_ids=[f"DC{i + 1}" for i in range(self.n_c)],
            tie_lines=[f"{i}-{i + 1}" for i in range(self.n_tl)],
            gen_buses=list(range(1, self.n_g + 1)),
            reference_bus=1,
            engine="synthetic",
            features=FEATURES.tag,  # stands in for the current definition
            t_fault=2.0,
            t_clear=2.05,
            t_switch=t_switch,
            t_end=20.0,
            dt=1 / 30,
        )
        ds = Dataset.create(root, meta)
        combos = all_combos(self.n_c)
        for i in range(n_oc):
            o = self.random_oc(rng)
            for f in faults:
                y01, y02, A = self.y0(o, f)
                S = self.total_action(o, A, combos)
                ds.write_event(
                    Event(
                        event_id=f"OC{i + 1:02d}_F{f}",
                        oc={"name": f"OC{i + 1:02d}", "o": o.tolist()},
                        fault={"bus": int(f)},
                        y01=y01,
                        y02=y02,
                        combos=combos,
                        S=S,
                        ok=np.ones(len(S), bool),
                    )
                )
        return ds
