"""How good is MBC: eq. 3 against simulated Total Action, and MBC's pick against the best one.

* :func:`linear_check`: one (small) fault, DCs switched at clearing in the simulation, so eq. 3
  (x0 at clearing, horizon to t_end) and the nonlinear S measure the same thing.
* :func:`compare_with_dataset`: every event of a data set (``tac data generate``: S of every
  combination, simulated) against MBC with the data set's protocol (``t0='switch'``).
"""

from __future__ import annotations

import numpy as np

from tac.combos import all_combos, combo_codes
from tac.errors import ArtifactError, TacError
from tac.grid.combination_runs import total_action_batch
from tac.grid.fault import Fault
from tac.mbc.decide import ModelBasedCoordinator
from tac.mbc.linear import clear_cache


def linear_check(case, oc, bus: int, xf: float, t_clear: float, combos=None,
                 mbc: ModelBasedCoordinator | None = None) -> dict:
    """Eq. 3 vs simulated S for one fault with the combination applied at clearing."""
    mbc = mbc or ModelBasedCoordinator(case, oc, t0="clear")
    case = mbc.case
    fault = Fault(bus=bus, t_fault=case.spec.t_fault, t_clear=t_clear, xf=xf)
    n_c = len(case.dc_ids)
    combos = all_combos(n_c) if combos is None else np.asarray(combos, np.uint8).reshape(-1, n_c)
    ic = mbc.initial(fault)
    S_eq3 = np.array([mbc.action(ic, c) for c in combos])
    res = total_action_batch(case, mbc.oc, fault, combos, t_switch=t_clear, engine=mbc.engine)
    rel = S_eq3 / res.S - 1.0
    return {"bus": bus, "xf": xf, "t_clear": t_clear, "combos": combos.tolist(),
            "S_eq3": S_eq3.tolist(), "S_sim": res.S.tolist(), "rel_err": rel.tolist(),
            "max_abs_rel_err": float(np.nanmax(np.abs(rel)))}


def _spearman(a: np.ndarray, b: np.ndarray) -> float:
    ra, rb = np.argsort(np.argsort(a)), np.argsort(np.argsort(b))
    return float(np.corrcoef(ra, rb)[0, 1])


def compare_with_dataset(data_dir, ocs=None, faults=None, statuses: bool = True,
                         progress: bool = True, **mbc_kw) -> list[dict]:
    """Per event: simulated S of MBC's combination (TAS law and eq. 3 argmin) vs the best.

    An event MBC cannot decide (its ANDES run fails, with ``linearisation="andes"``) gives a row
    with ``failed`` (the reason)."""
    from tac.data.dataset import Dataset
    from tac.grid.case import load_case
    from tac.grid.oc import OperatingCondition

    ds = Dataset.open(data_dir)
    case = load_case(ds.meta.case_name)
    if case.hash != ds.meta.case_hash:
        raise ArtifactError(f"{data_dir}: made for another version of case {case.case_id}")
    horizon = ds.meta.t_end - ds.meta.t_switch
    evs = [e for e in ds.events()
           if (ocs is None or e.oc["name"] in ocs) and (faults is None or e.fault["bus"] in faults)]
    evs.sort(key=lambda e: (e.oc["name"], e.fault["bus"]))
    rows, mbcs = [], {}
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(evs), desc="MBC vs data")
    kw = {"t0": "switch", "horizon": horizon, **mbc_kw}
    for ev in evs:
        name = ev.oc["name"]
        if name not in mbcs:
            mbcs.clear()  # one plant at a time, and its linear models
            clear_cache()
            mbcs[name] = ModelBasedCoordinator(case, OperatingCondition.from_dict(ev.oc), **kw)
            faults = [Fault(**e.fault) for e in evs if e.oc["name"] == name]
            try:  # the batch linearisation's x0 of the OC's faults in one batch
                mbcs[name].prefetch(faults)
            except TacError:
                pass  # each event then tries alone, and says why it fails
        mbc = mbcs[name]
        fault = Fault(**ev.fault)
        try:  # MBC's x0 comes from a nonlinear run, which may fail one event: record why, go on
            d = mbc.decide(fault, statuses=statuses)
        except TacError as exc:
            rows.append({"oc": name, "fault_bus": fault.bus, "failed": str(exc)})
            if bar is not None:
                bar.update(1)
            continue
        codes = combo_codes(ev.combos)
        S_sim = np.full(2 ** len(case.dc_ids), np.nan)
        S_sim[codes] = np.where(ev.ok, ev.S, np.nan)
        best = int(np.nanargmin(S_sim))
        row = {
            "oc": name, "fault_bus": fault.bus, "S_none": float(S_sim[0]),
            "S_best": float(S_sim[best]), "best": best, "mbc": d.code,
            "S_mbc": float(S_sim[d.code]), "tas": d.tas.tolist(),
            "regret_pct": float(100 * (S_sim[d.code] / S_sim[best] - 1)),
            "reduction_pct": float(100 * (1 - S_sim[d.code] / S_sim[0])),
            "best_reduction_pct": float(100 * (1 - S_sim[best] / S_sim[0])),
            "wall_s": d.info["wall_s"],
        }
        if d.S_status is not None:
            ex = int(np.nanargmin(d.S_status))
            ok = np.isfinite(S_sim)
            row.update({"eq3_argmin": ex, "S_eq3_argmin": float(S_sim[ex]),
                        "spearman": _spearman(d.S_status[ok], S_sim[ok]),
                        "eq3_rel_err_q0": float(d.S_status[0] / S_sim[0] - 1)})
        rows.append(row)
        if bar is not None:
            bar.update(1)
    if bar is not None:
        bar.close()
    return rows
