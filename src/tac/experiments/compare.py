"""One event, several schemes: the closed-loop run against no DC, the fixed set and the
best combination, each re-simulated offline on the same engine, OC and fault."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tac.grid import Fault, total_action_batch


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
                    best: bool = False) -> list[SchemeResult]:
    """S (and E(t)) of no DC, the fixed set and `chosen`, switched at `t_switch`; with
    `best`, every combination is simulated and the best one added."""
    n_c = len(case.dc_ids)
    named = {"no DC": np.zeros(n_c, np.uint8), "fixed set": fixed_set(case),
             "DIC (offline re-run)": np.asarray(chosen, np.uint8)}
    if best:
        from tac.grid import all_combos

        combos = all_combos(n_c)
    else:
        combos = np.unique(np.stack(list(named.values())), axis=0)
    r = total_action_batch(case, oc, fault, combos=combos, t_switch=t_switch, t_end=t_end,
                           keep_traces=True)
    def row(q):
        return int(np.nonzero((r.combos == q).all(axis=1))[0][0])
    out = [SchemeResult(n, q, float(r.S[row(q)]), r.t_grid, r.E[row(q)]) for n, q in named.items()]
    if best:
        k = int(np.nanargmin(r.S))
        out.append(SchemeResult("best combination", r.combos[k], float(r.S[k]), r.t_grid, r.E[k]))
    return out
