"""One event, several schemes: the closed-loop run against no DC, the fixed set and the
best combination, each re-simulated offline on the same engine, OC and fault."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tac.grid import Fault


@dataclass
class SchemeResult:
    name: str
    q: np.ndarray
    S: float
    t: np.ndarray | None = None
    E: np.ndarray | None = None


def fixed_set(case) -> np.ndarray:
    """The case's fixed DC set (`fixed_set:` in the case file) as an on/off vector."""
    ids = list(getattr(case.spec, "fixed_set", []) or [])
    return np.array([1 if d in ids else 0 for d in case.dc_ids], np.uint8)


def counterfactuals(case, oc, fault: Fault, chosen, t_switch: float, t_end: float,
                    best: bool = False, engine: str = "andes",
                    fixed_pre: bool = False) -> list[SchemeResult]:
    """S and E(t) of no DC, the fixed set and `chosen`, switched at `t_switch`, each simulated
    on the graph plant's stepping path (tac.runtime.plant.simulate_scheme); with `best`, every
    combination is simulated and the best one added; with `fixed_pre`, the fixed set on from
    t = 0 (as deployed, before the fault) is added last."""
    from tac.combos import all_combos
    from tac.grid import make_engine
    from tac.runtime.plant import simulate_scheme

    n_c = len(case.dc_ids)
    named = {"no DC": np.zeros(n_c, np.uint8), "fixed set": fixed_set(case),
             "DIC (offline re-run)": np.asarray(chosen, np.uint8)}
    engine = make_engine(engine, case, oc)  # the graph plant's engine
    cache: dict[tuple, SchemeResult] = {}

    def run(name, q, t_sw=t_switch):
        key = (tuple(int(v) for v in q), t_sw)
        if key not in cache:
            r = simulate_scheme(case, engine, fault, q, t_sw, t_end)
            cache[key] = SchemeResult(name, np.asarray(q, np.uint8), r["S"], r["t"], r["E"])
        c = cache[key]
        return SchemeResult(name, c.q, c.S, c.t, c.E)

    out = [run(n, q) for n, q in named.items()]
    if best:
        allr = [run("best combination", q) for q in all_combos(n_c)]
        out.append(min(allr, key=lambda s: s.S))
    if fixed_pre:
        out.append(run("fixed set, on before the fault", fixed_set(case), 0.0))
    return out
