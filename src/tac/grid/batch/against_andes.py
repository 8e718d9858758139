"""Batch engine against ANDES on the same case, OC, faults and combinations.

Metrics per event: TA relative error per combination, Spearman rank correlation over the
combinations, RMSE of the machine speeds (all-off and all-on combinations, on a common 1/30 s
grid) and the clearing features y02. The ANDES side is simulated here, or read from an ANDES
dataset (``reference``: the TA of every combination; speeds are then simulated for two of them).
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from tac.combos import all_combos
from tac.errors import ConfigError
from tac.grid.combination_runs import total_action_batch
from tac.grid.fault import Fault

TARGETS = {"median_rel_err": 0.03, "max_rel_err": 0.10, "spearman": 0.98}


@dataclass
class EventCheck:
    oc: str
    fault: int
    n_combos: int
    median_rel_err: float
    max_rel_err: float
    spearman: float
    speed_rmse_pu: float
    y02_max_abs_diff_hz: float
    best_same: bool
    andes_s: float
    batch_s: float
    # the largest ANDES TA gap (relative) between two combinations the engines order differently:
    # a Spearman below target from near-ties shows as a gap within the TA error
    swapped_max_gap: float = 0.0

    @property
    def passed(self) -> bool:
        return (self.median_rel_err <= TARGETS["median_rel_err"]
                and self.max_rel_err <= TARGETS["max_rel_err"]
                and self.spearman >= TARGETS["spearman"])


def swapped_max_gap(s_batch: np.ndarray, s_ref: np.ndarray) -> float:
    """The largest relative gap in ``s_ref`` between two entries the two orderings disagree on."""
    sb, sa = np.asarray(s_batch, float), np.asarray(s_ref, float)
    swapped = np.sign(sb[:, None] - sb[None, :]) * np.sign(sa[:, None] - sa[None, :]) < 0
    gap = np.abs(sa[:, None] - sa[None, :]) / np.minimum(sa[:, None], sa[None, :])
    return float(gap[swapped].max()) if swapped.any() else 0.0


def andes_speeds(eng, case, fault: Fault, combo, t_switch: float, t_end: float):
    """(t, w [T, p]) of one ANDES run on the data-generation path."""
    from tac.grid.features import CLEAR_EPS

    eng.reset()
    eng.schedule_fault(fault)
    eng.advance_to(fault.t_clear - CLEAR_EPS)
    eng.advance_to(t_switch)
    for dc, q in zip(case.dc_ids, combo, strict=True):
        eng.set_q(dc, int(q))
    eng.advance_to(t_end)
    return eng.speed_trace()


def check_event(plant, fault_bus: int, combos=None, t_end=None, reference=None,
                speed_combos=2) -> tuple[EventCheck, dict]:
    from scipy.stats import spearmanr

    from tac.grid.batch.run import run_events

    case = plant.case
    sp = case.spec
    t_end = sp.t_end if t_end is None else t_end
    fault = Fault.for_case(case, fault_bus)
    combos = all_combos(len(case.dc_ids)) if combos is None else np.asarray(combos, np.uint8)
    t0 = time.time()
    rb = run_events(plant, [fault], combos, t_end=t_end, keep_speeds=True)[0]
    t_batch = time.time() - t0
    t0 = time.time()
    if reference is not None:
        S_a, y02_a = reference
    else:
        ra = total_action_batch(case, plant.oc, fault, combos, t_end=t_end, engine=plant.andes)
        S_a, y02_a = ra.S, ra.y02
    t_andes = time.time() - t0
    ok = rb.ok & np.isfinite(S_a)
    rel = np.abs(rb.S[ok] - S_a[ok]) / np.abs(S_a[ok])
    rho = float(spearmanr(rb.S[ok], S_a[ok])[0]) if ok.sum() > 2 else float("nan")
    swapped_gap = swapped_max_gap(rb.S[ok], S_a[ok])
    # speeds: all-off and all-on (or the first speed_combos rows)
    pick = [0, len(combos) - 1][:speed_combos]
    grid = np.arange(fault.t_clear, t_end + 1e-9, 1 / 30)
    rmse, traces = [], {}
    for k in pick:
        ta, wa = andes_speeds(plant.andes, case, fault, combos[k], sp.t_switch, t_end)
        tb, wb = rb.info["t_speed"], rb.info["speed"][k]
        wa_g = np.stack([np.interp(grid, ta, wa[:, j]) for j in range(wa.shape[1])], 1)
        wb_g = np.stack([np.interp(grid, tb, wb[:, j]) for j in range(wb.shape[1])], 1)
        rmse.append(float(np.sqrt(np.mean((wa_g - wb_g) ** 2))))
        traces[k] = (grid, wa_g, wb_g)
    ev = EventCheck(
        oc=plant.oc.name, fault=fault_bus, n_combos=int(ok.sum()),
        median_rel_err=float(np.median(rel)), max_rel_err=float(rel.max()), spearman=rho,
        speed_rmse_pu=max(rmse), y02_max_abs_diff_hz=float(np.max(np.abs(rb.y02 - y02_a))),
        best_same=bool(np.nanargmin(np.where(ok, rb.S, np.nan))
                       == np.nanargmin(np.where(ok, S_a, np.nan))),
        andes_s=t_andes, batch_s=t_batch, swapped_max_gap=swapped_gap,
    )
    return ev, {"S_batch": rb.S, "S_andes": S_a, "traces": traces, "combos": combos}


def _reference(path: str | None, oc: str, bus: int, combos: np.ndarray):
    if path is None:
        return None
    from tac.data.dataset import Dataset

    ds = Dataset.open(path)
    eid = f"{oc}__f{bus}"
    if not ds.has_event(eid):
        raise ConfigError(f"--reference {path}: no event {eid}")
    ev = ds.read_event(eid)
    key = {tuple(c): i for i, c in enumerate(np.asarray(ev.combos))}
    try:
        rows = [key[tuple(c)] for c in combos]
    except KeyError:
        raise ConfigError(f"--reference {path}: event {eid} lacks some combinations") from None
    return np.asarray(ev.S, float)[rows], np.asarray(ev.y02, float)


def validate(case_name: str, ocs: list[str] | None, faults: list[int] | None, out: str,
             t_end: float | None = None, n_combos: int | None = None,
             reference: str | None = None, seed: int = 0,
             command: str | None = None) -> list[EventCheck]:
    from tac.grid.batch.run import BatchPlant
    from tac.grid.case import load_case

    case = load_case(case_name)
    ocs = ocs or [case.spec.base_oc]
    faults = faults or list(case.fault_buses)
    combos = all_combos(len(case.dc_ids))
    if n_combos and n_combos < len(combos):
        rng = np.random.default_rng(seed)
        mid = rng.choice(np.arange(1, len(combos) - 1), n_combos - 2, replace=False)
        combos = combos[np.r_[0, np.sort(mid), len(combos) - 1]]
    checks, details = [], []
    for oc in ocs:
        plant = BatchPlant.build(case, oc)
        for b in faults:
            ref = _reference(reference, plant.oc.name, b, combos)
            ev, det = check_event(plant, b, combos, t_end=t_end, reference=ref)
            checks.append(ev)
            details.append(det)
            print(f"{ev.oc} fault {b}: TA err median {ev.median_rel_err:.2%} max "
                  f"{ev.max_rel_err:.2%}, Spearman {ev.spearman:.4f}, speed RMSE "
                  f"{ev.speed_rmse_pu:.2e} pu, best same {ev.best_same}, largest TA gap of a "
                  f"swapped pair {ev.swapped_max_gap:.2%}"
                  f" ({'PASS' if ev.passed else 'FAIL'})", flush=True)
    command = command or (f"tac validate engines --case {case_name} --out {out}"
                          + (f" --reference {reference}" if reference else ""))
    write_report(case, checks, details, out, t_end or case.spec.t_end, reference, command)
    return checks


def write_report(case, checks, details, out, t_end, reference, command: str) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    outp = Path(out)
    outp.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(1, 2, figsize=(11, 4.2))
    for ev, det in zip(checks, details, strict=True):
        ax[0].scatter(det["S_andes"], det["S_batch"], s=8, label=f"{ev.oc} f{ev.fault}")
    lim = [min(np.nanmin(d["S_andes"]) for d in details),
           max(np.nanmax(d["S_andes"]) for d in details)]
    ax[0].plot(lim, lim, "k--", lw=0.8)
    ax[0].set(xlabel="TA, ANDES", ylabel="TA, batch engine", title="Total Action per combination")
    ax[0].legend(fontsize=7)
    ev, det = checks[0], details[0]
    k = max(det["traces"])
    grid, wa, wb = det["traces"][k]
    j = int(np.argmax(np.ptp(wa, axis=0)))
    ax[1].plot(grid, (wa[:, j] - 1) * case.spec.f_nominal, label="ANDES")
    ax[1].plot(grid, (wb[:, j] - 1) * case.spec.f_nominal, "--", label="batch")
    ax[1].set(xlabel="t (s)", ylabel="speed deviation (Hz)",
              title=f"{ev.oc} f{ev.fault}, combination {k}, machine {j}")
    ax[1].legend()
    fig.tight_layout()
    fig.savefig(outp / "engines.png", dpi=110)
    plt.close(fig)
    rows = "\n".join(
        f"| {e.oc} | {e.fault} | {e.n_combos} | {e.median_rel_err:.2%} | {e.max_rel_err:.2%} | "
        f"{e.spearman:.4f} | {e.speed_rmse_pu:.1e} | {e.y02_max_abs_diff_hz:.3f} | "
        f"{'yes' if e.best_same else 'no'} | {e.swapped_max_gap:.2%} | "
        f"{'PASS' if e.passed else 'FAIL'} |" for e in checks)
    md = f"""# Batch engine vs ANDES — {case.case_id}

Command: `{command}`
(horizon {t_end} s; TA of the ANDES side {'from the dataset ' + reference if reference else 'simulated here'}).

Targets: median TA error <= {TARGETS['median_rel_err']:.0%}, max <= {TARGETS['max_rel_err']:.0%},
Spearman >= {TARGETS['spearman']} on every event. "swapped gap": the largest ANDES TA gap between
two combinations the engines rank in opposite order (a gap within the TA error is a near-tie).

| OC | fault | combos | TA err median | TA err max | Spearman | speed RMSE (pu) | y02 max diff (Hz) | same best | swapped gap | |
|---|---|---|---|---|---|---|---|---|---|---|
{rows}

![TA scatter and a speed trace](engines.png)
"""
    (outp / "README.md").write_text(md)
    rows_json = [{**asdict(c), "combos": d["combos"].tolist(),
                  "S_batch": np.asarray(d["S_batch"], float).tolist(),
                  "S_andes": np.asarray(d["S_andes"], float).tolist()}
                 for c, d in zip(checks, details, strict=True)]
    (outp / "engines.json").write_text(json.dumps(rows_json, indent=1))
    return outp / "README.md"
