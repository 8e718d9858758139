"""The MBC superset G: offline TAS decisions per scenario (OC x fault), online nearest pick.

Offline, every scenario's TAS, switching-law combination and (optionally) eq. 3 S per status are
stored with the event's features y0 = [y01 (pre-fault tie-line flows, MW), y02 (clearing
frequency deviations, Hz)]. Online, the measured y0 is standardised with the superset's mean/std
(zero mean, unit std, as the DIC features) and the nearest scenario's combination is applied.

Files under the output folder: ``superset.json`` (metadata and one record per scenario) and
``superset.npz`` (the feature matrix, the combinations and the TAS as arrays).
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tac.errors import ArtifactError, ConfigError, SimulationError
from tac.grid.case import Case, load_case
from tac.mbc.decide import ModelBasedCoordinator
from tac.mbc.initial import resolve_fault

JSON_NAME, NPZ_NAME = "superset.json", "superset.npz"


@dataclass
class Superset:
    meta: dict
    entries: list[dict]  # one per scenario that solved

    # -- features -----------------------------------------------------------------------------
    @property
    def Y(self) -> np.ndarray:
        return np.array([e["y01"] + e["y02"] for e in self.entries], float)

    def _scale(self) -> tuple[np.ndarray, np.ndarray]:
        Y = self.Y
        mean, std = Y.mean(axis=0), Y.std(axis=0)
        return mean, np.where(std > 1e-12, std, 1.0)

    def nearest(self, y01, y02) -> tuple[dict, float]:
        """The scenario closest to the measured features (standardised Euclidean distance)."""
        if not self.entries:
            raise ArtifactError("MBC superset: no scenarios")
        y = np.concatenate([np.ravel(y01), np.ravel(y02)]).astype(float)
        n01, n02 = len(self.meta["tie_lines"]), len(self.meta["gen_buses"])
        if y.size != n01 + n02:
            raise ConfigError(
                f"MBC superset: features have {np.ravel(y01).size} + {np.ravel(y02).size} "
                f"entries, the superset has {n01} tie-lines + {n02} generator buses"
            )
        mean, std = self._scale()
        d = np.linalg.norm((self.Y - mean) / std - (y - mean) / std, axis=1)
        k = int(np.argmin(d))
        return self.entries[k], float(d[k])

    def pick(self, y01, y02) -> np.ndarray:
        """The combination (uint8 [n_c]) of the nearest scenario."""
        return np.array(self.nearest(y01, y02)[0]["q"], np.uint8)

    # -- files --------------------------------------------------------------------------------
    def save(self, out: str | Path) -> Path:
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        (out / JSON_NAME).write_text(json.dumps({"meta": self.meta, "entries": self.entries},
                                                indent=1))
        np.savez_compressed(
            out / NPZ_NAME, Y=self.Y, q=np.array([e["q"] for e in self.entries], np.uint8),
            tas=np.array([e["tas"] for e in self.entries], float),
            fault_bus=np.array([e["fault_bus"] for e in self.entries], int),
            oc=np.array([e["oc"] for e in self.entries]),
        )
        return out / JSON_NAME

    @classmethod
    def load(cls, path: str | Path, case: Case | None = None) -> Superset:
        p = Path(path)
        p = p / JSON_NAME if p.is_dir() else p
        if not p.is_file():
            raise ArtifactError(f"MBC superset: {p} not found (run `tac mbc superset`)")
        try:
            raw = json.loads(p.read_text())
            sup = cls(raw["meta"], raw["entries"])
        except (json.JSONDecodeError, KeyError, TypeError) as exc:
            raise ArtifactError(f"MBC superset: {p} is not a superset file: {exc}") from exc
        if case is not None and sup.meta.get("case_hash") != case.hash:
            raise ArtifactError(
                f"MBC superset {p}: built for case {sup.meta.get('case')} "
                f"(hash {sup.meta.get('case_hash')}), not {case.case_id} (hash {case.hash})"
            )
        return sup


def build_superset(
    case: Case | str,
    out: str | Path | None = None,
    ocs: list[str] | None = None,
    faults: list[int] | None = None,
    statuses: bool = False,
    progress: bool = True,
    **mbc_kw,
) -> Superset:
    """Decide every (OC, fault) scenario offline; save under ``out`` when given.

    ``ocs``/``faults`` default to all of the case's OCs and fault buses; a scenario that fails to
    simulate is recorded in ``meta['failed']``.
    """
    case = case if isinstance(case, Case) else load_case(case)
    oc_list = [case.oc(o) for o in ocs] if ocs else case.operating_conditions()
    buses = [resolve_fault(case, b).bus for b in faults] if faults else list(case.fault_buses)
    t_start = time.time()
    entries, failed = [], []
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(oc_list) * len(buses), desc=f"MBC superset {case.case_id}")
    for oc in oc_list:
        try:
            mbc = ModelBasedCoordinator(case, oc, **mbc_kw)
            _ = mbc.engine
        except SimulationError as exc:
            failed += [{"oc": oc.name, "fault_bus": b, "reason": str(exc)} for b in buses]
            if bar is not None:
                bar.update(len(buses))
            continue
        for b in buses:
            try:
                d = mbc.decide(b, statuses=statuses)
                rec = d.to_dict()
                rec.pop("case")
                entries.append(rec)
            except SimulationError as exc:
                failed.append({"oc": oc.name, "fault_bus": b, "reason": str(exc)})
            if bar is not None:
                bar.update(1)
    if bar is not None:
        bar.close()
    meta = {
        "kind": "tac.mbc.superset", "case": case.case_id, "case_hash": case.hash,
        "dc_ids": list(case.dc_ids), "tie_lines": list(case.tie_lines),
        "gen_buses": list(case.gen_buses), "ocs": [o.name for o in oc_list], "faults": buses,
        "options": {k: v for k, v in mbc_kw.items() if k in ("t0", "horizon", "h", "tas",
                                                              "linearisation")},
        "statuses": statuses, "failed": failed, "wall_s": time.time() - t_start,
    }
    sup = Superset(meta, entries)
    if out is not None:
        sup.save(out)
    return sup
