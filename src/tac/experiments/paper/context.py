"""The inputs every section shares: case, dataset events, model and coordinator (`Context`)."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from tac.combos import combo_codes
from tac.errors import ArtifactError, ConfigError, TacError

from .config import PaperConfig


@dataclass
class EventView:
    """One dataset event with S indexed by combination code (NaN where missing or failed)."""

    event_id: str
    oc_name: str
    bus: int
    oc: dict
    fault: dict
    y0: np.ndarray
    S: np.ndarray  # [2^n_c]


@dataclass
class Context:
    cfg: PaperConfig
    case: Any
    ds: Any
    model: Any
    coord: Any
    events: dict[tuple[str, int], EventView]
    fixed_code: int
    out: Path
    _plant: tuple[str, Any] | None = None
    _table: Any = None
    mbc_rows: dict[str, dict] = field(default_factory=dict)

    @property
    def n_c(self) -> int:
        return len(self.case.dc_ids)

    @property
    def base_oc(self) -> str:
        return self.case.spec.base_oc

    def ocs(self) -> list[str]:
        return sorted({k[0] for k in self.events}, key=oc_key)

    def faults(self, oc: str | None = None) -> list[int]:
        return sorted({k[1] for k in self.events if oc is None or k[0] == oc})

    def event(self, oc: str, bus: int) -> EventView:
        ev = self.events.get((oc, bus))
        if ev is None:
            raise ConfigError(f"{self.cfg.data}: no event ({oc}, fault {bus}) in the dataset "
                              f"(OCs {self.ocs()}, faults {self.faults()})")
        return ev

    def oc_set(self, spec: str, what: str) -> list[str]:
        if spec == "base":
            names = [self.base_oc]
        elif spec == "all":
            names = self.ocs()
        else:
            names = [v.strip() for v in spec.split(",") if v.strip()]
        bad = [n for n in names if n not in self.ocs()]
        if bad or not names:
            raise ConfigError(f"{what} {spec!r}: OCs {bad} not in the dataset ({self.ocs()}); "
                              "use base, all or a comma list")
        return names

    def oc_of(self, oc_name: str):
        from tac.grid.oc import OperatingCondition

        ev = next(e for (o, _), e in self.events.items() if o == oc_name)
        return OperatingCondition.from_dict(ev.oc)

    def table(self):
        """The data set as a :class:`tac.learn.EventTable` (read once)."""
        from tac.learn.data import EventTable

        if self._table is None:
            self._table = EventTable.from_dataset(self.ds)
        return self._table

    def other_model(self, path: str, flag: str):
        """Another model of this data set's plant and features (``flag`` names it in errors)."""
        from tac.learn.artifact import load_model

        if not Path(path).exists():
            raise ConfigError(f"{flag} {path}: model folder not found")
        try:
            return load_model(path, case_hash=self.ds.meta.case_hash,
                              dc_ids=list(self.ds.meta.dc_ids),
                              feature_names=list(self.ds.meta.feature_names))
        except ArtifactError as exc:
            raise ConfigError(f"{flag} {path}: {exc}") from exc

    def plant(self, oc_name: str):
        """The batch plant of one OC (one kept at a time)."""
        from tac.grid.batch import BatchPlant

        if self._plant is None or self._plant[0] != oc_name:
            self._plant = None
            self._plant = (oc_name, BatchPlant.build(self.case, self.oc_of(oc_name)))
        return self._plant[1]


def oc_key(name: str):
    """Sort key of OC names: OC2 before OC10."""
    digits = "".join(ch for ch in name if ch.isdigit())
    return (name.rstrip("0123456789"), int(digits) if digits else 0, name)


def load_inputs(cfg: PaperConfig) -> Context:
    """Open and cross-check the case, dataset and model; ConfigError naming what is wrong."""
    import torch

    from tac.coordinate import Coordinator
    from tac.data.dataset import Dataset
    from tac.grid.case import load_case
    from tac.learn.artifact import load_model

    torch.set_num_threads(1)
    try:
        case = load_case(cfg.case)
    except TacError as exc:
        raise ConfigError(f"--case {cfg.case!r}: {exc}") from exc
    data = Path(cfg.data)
    if not data.is_dir():
        raise ConfigError(f"--data {cfg.data}: dataset folder not found")
    try:
        ds = Dataset.open(data)
    except ArtifactError as exc:
        raise ConfigError(f"--data {cfg.data}: {exc}") from exc
    if ds.meta.case_id != case.case_id:
        raise ConfigError(f"--data {cfg.data}: dataset is for case {ds.meta.case_id!r}, "
                          f"not --case {case.case_id!r}")
    if ds.meta.case_hash != case.hash:
        made = f" with DC design {ds.meta.dc_design!r}" if ds.meta.dc_design else ""
        hint = (f"; pass --case {ds.meta.case_name}" if ds.meta.dc_design
                and ds.meta.dc_design != case.design else "")
        raise ConfigError(f"--data {cfg.data}: dataset was made{made} for another version of "
                          f"case {case.name!r} (hash {ds.meta.case_hash[:12]} != "
                          f"{case.hash[:12]}){hint}")
    if list(ds.meta.dc_ids) != list(case.dc_ids):
        raise ConfigError(f"--data {cfg.data}: DCs {ds.meta.dc_ids} differ from the case's "
                          f"{case.dc_ids}")
    if not Path(cfg.model).exists():
        raise ConfigError(f"--model {cfg.model}: model folder not found")
    try:
        mj = json.loads((Path(cfg.model) / "model.json").read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise ConfigError(f"--model {cfg.model}: not a TAC model ({exc})") from exc
    if mj.get("case_id") != case.case_id:
        raise ConfigError(f"--model {cfg.model}: model is for case {mj.get('case_id')!r}, "
                          f"not --case {case.case_id!r}")
    try:
        model = load_model(cfg.model, case_hash=ds.meta.case_hash, dc_ids=list(ds.meta.dc_ids),
                           feature_names=list(ds.meta.feature_names))
    except ArtifactError as exc:
        raise ConfigError(f"--model {cfg.model}: {exc}") from exc
    n_c = len(case.dc_ids)
    events: dict[tuple[str, int], EventView] = {}
    for ev in ds.events():
        S = np.full(2**n_c, np.nan)
        S[combo_codes(ev.combos)] = np.where(ev.ok & np.isfinite(ev.S), ev.S, np.nan)
        if not np.isfinite(S).any():
            continue
        key = (str(ev.oc["name"]), int(ev.fault["bus"]))
        events[key] = EventView(ev.event_id, key[0], key[1], ev.oc, ev.fault,
                                np.concatenate([ev.y01, ev.y02]).astype(float), S)
    if not events:
        raise ConfigError(f"--data {cfg.data}: dataset has no usable event")
    fixed = np.array([d in case.spec.fixed_set for d in case.dc_ids], np.uint8)
    out = Path(cfg.out)
    (out / "results").mkdir(parents=True, exist_ok=True)
    return Context(cfg=cfg, case=case, ds=ds, model=model, coord=Coordinator(model, threads=1),
                   events=events, fixed_code=int(combo_codes(fixed[None])[0]), out=out)
