"""The on-disk dataset: one self-describing folder, one atomic file per event.

Layout::

    <root>/dataset.json          DatasetMeta (case id + hash, DC ids, feature names, timing, versions)
    <root>/events/<event>.npz     one (OC, fault) event: y01, y02, all 2^n_c combinations and their S
    <root>/failed/<event>.json    an event that could not be simulated, with its reason

An *event* is the unit of work, of resumability and of data splits (all combinations of one
event stay together). Files are written to a temporary name and renamed, so a killed run leaves
no partial event; rerunning skips the events already present.
"""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import BaseModel, ConfigDict, ValidationError

from tac.errors import ArtifactError

SCHEMA_VERSION = 1


class DatasetMeta(BaseModel):
    """What a dataset was made from; two datasets with equal meta (but `created`) can be merged."""

    model_config = ConfigDict(extra="forbid")

    schema_version: int = SCHEMA_VERSION
    case_id: str
    case_hash: str
    # the DC design overlay the plant was loaded with ("" = the tuning in the case file, or a set
    # made before the field existed); :attr:`case_name` is what load_case takes
    dc_design: str = ""
    dc_ids: list[str]
    tie_lines: list[str]  # feature order of y01, e.g. "6-7"
    gen_buses: list[int]  # feature order of y02
    reference_bus: int
    engine: str
    t_fault: float
    t_clear: float
    t_switch: float  # t_a: combination switched on
    t_end: float  # t_e: S integrated up to here
    dt: float
    # the definition y0 was read with (tac.grid.features.FEATURES.tag); the default names the
    # one used before the field existed
    features: str = "busfreq-at-clearing/1"
    versions: dict[str, str] = {}
    created: str = ""

    @property
    def case_name(self) -> str:
        """``case_id`` or ``case_id@dc_design``: the case (and DC design) this set was made on."""
        return f"{self.case_id}@{self.dc_design}" if self.dc_design else self.case_id

    @property
    def feature_names(self) -> list[str]:
        return [f"p_tl[{t}]" for t in self.tie_lines] + [f"dw_sg[{b}]" for b in self.gen_buses]

    def compatible(self, other: DatasetMeta) -> bool:
        a = self.model_dump(exclude={"created", "versions", "engine", "dc_design"})
        b = other.model_dump(exclude={"created", "versions", "engine", "dc_design"})
        return a == b


@dataclass
class Event:
    """All combinations of one (operating condition, fault)."""

    event_id: str
    oc: dict[str, Any]  # the operating condition's parameters (name, scalings, seed ...)
    fault: dict[str, Any]  # bus, t_fault, t_clear, impedance
    y01: np.ndarray  # [n_tl] pre-fault tie-line flows (MW)
    y02: np.ndarray  # [n_g] generator-bus frequency deviation at clearing (Hz, w.r.t. reference)
    combos: np.ndarray  # [K, n_c] uint8 on/off
    S: np.ndarray  # [K] Total Action at t_end (NaN where the sample failed)
    ok: np.ndarray  # [K] bool
    reasons: list[str] = field(default_factory=list)  # [K] "" where ok
    extra: dict[str, np.ndarray] = field(default_factory=dict)  # optional traces

    def validate(self, meta: DatasetMeta) -> None:
        n_c, n_tl, n_g = len(meta.dc_ids), len(meta.tie_lines), len(meta.gen_buses)
        k = self.combos.shape[0]
        checks = [
            (self.y01.shape == (n_tl,), f"y01 shape {self.y01.shape} != ({n_tl},)"),
            (self.y02.shape == (n_g,), f"y02 shape {self.y02.shape} != ({n_g},)"),
            (self.combos.ndim == 2 and self.combos.shape[1] == n_c,
             f"combos shape {self.combos.shape} has not {n_c} columns"),
            (self.S.shape == (k,) and self.ok.shape == (k,), "S/ok length != number of combos"),
            (len(self.reasons) in (0, k), "reasons length != number of combos"),
            (bool(np.all(np.isfinite(self.y01))) and bool(np.all(np.isfinite(self.y02))),
             "non-finite features"),
            (bool(np.all(np.isfinite(self.S[self.ok]))), "non-finite S on a row marked ok"),
        ]
        for good, why in checks:
            if not good:
                raise ArtifactError(f"event {self.event_id!r}: {why}")


def _atomic_write(path: Path, write) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


class Dataset:
    """A dataset folder. `create` starts or resumes one; `open` reads an existing one."""

    def __init__(self, root: Path, meta: DatasetMeta) -> None:
        self.root = Path(root)
        self.meta = meta

    # -- opening ---------------------------------------------------------------------------
    @classmethod
    def open(cls, root: str | Path) -> Dataset:
        root = Path(root)
        meta_path = root / "dataset.json"
        if not meta_path.is_file():
            raise ArtifactError(f"{root}: not a TAC dataset (no dataset.json)")
        try:
            meta = DatasetMeta.model_validate_json(meta_path.read_text())
        except ValidationError as exc:
            raise ArtifactError(f"{meta_path}: invalid dataset metadata: {exc}") from exc
        if meta.schema_version != SCHEMA_VERSION:
            raise ArtifactError(
                f"{meta_path}: schema_version {meta.schema_version}, this TAC reads {SCHEMA_VERSION}"
            )
        return cls(root, meta)

    @classmethod
    def create(cls, root: str | Path, meta: DatasetMeta) -> Dataset:
        """Start a dataset, or resume one made with the same case/settings (refused otherwise)."""
        root = Path(root)
        if (root / "dataset.json").exists():
            existing = cls.open(root)
            if not existing.meta.compatible(meta):
                raise ArtifactError(
                    f"{root}: exists with different settings (case hash, DCs, features or timing); "
                    "use another --out or delete it"
                )
            return existing
        root.mkdir(parents=True, exist_ok=True)
        data = meta.model_dump_json(indent=2).encode()
        _atomic_write(root / "dataset.json", lambda fh: fh.write(data))
        return cls(root, meta)

    # -- events ----------------------------------------------------------------------------
    def _event_path(self, event_id: str) -> Path:
        return self.root / "events" / f"{event_id}.npz"

    def has_event(self, event_id: str) -> bool:
        return self._event_path(event_id).is_file() or (self.root / "failed" / f"{event_id}.json").is_file()

    def write_event(self, ev: Event) -> None:
        ev.validate(self.meta)
        arrays = {
            "y01": np.asarray(ev.y01, float), "y02": np.asarray(ev.y02, float),
            "combos": np.asarray(ev.combos, np.uint8), "S": np.asarray(ev.S, float),
            "ok": np.asarray(ev.ok, bool),
            "reasons": np.asarray(ev.reasons or [""] * len(ev.S), dtype=str),
            "oc_json": np.asarray(json.dumps(ev.oc, sort_keys=True)),
            "fault_json": np.asarray(json.dumps(ev.fault, sort_keys=True)),
        }
        arrays.update({f"extra_{k}": np.asarray(v) for k, v in ev.extra.items()})
        _atomic_write(self._event_path(ev.event_id), lambda fh: np.savez_compressed(fh, **arrays))

    def write_failure(self, event_id: str, oc: dict, fault: dict, reason: str) -> None:
        data = json.dumps({"event_id": event_id, "oc": oc, "fault": fault, "reason": reason},
                          indent=2).encode()
        _atomic_write(self.root / "failed" / f"{event_id}.json", lambda fh: fh.write(data))

    def event_ids(self) -> list[str]:
        return sorted(p.stem for p in (self.root / "events").glob("*.npz"))

    def failures(self) -> list[dict]:
        return [json.loads(p.read_text()) for p in sorted((self.root / "failed").glob("*.json"))]

    def read_event(self, event_id: str) -> Event:
        path = self._event_path(event_id)
        try:
            with np.load(path, allow_pickle=False) as z:
                ev = Event(
                    event_id=event_id, oc=json.loads(str(z["oc_json"])),
                    fault=json.loads(str(z["fault_json"])), y01=z["y01"], y02=z["y02"],
                    combos=z["combos"], S=z["S"], ok=z["ok"], reasons=[str(r) for r in z["reasons"]],
                    extra={k[6:]: z[k] for k in z.files if k.startswith("extra_")},
                )
        except (OSError, KeyError, ValueError) as exc:
            raise ArtifactError(f"{path}: unreadable event file: {exc}") from exc
        ev.validate(self.meta)
        return ev

    def events(self) -> Iterator[Event]:
        for eid in self.event_ids():
            yield self.read_event(eid)

    def table(self) -> dict[str, np.ndarray]:
        """All ok rows as flat arrays: event (index into `event_ids`), y01, y02, combo, S."""
        ids, rows = self.event_ids(), {"event": [], "y01": [], "y02": [], "combo": [], "S": []}
        for i, eid in enumerate(ids):
            ev = self.read_event(eid)
            m = ev.ok
            n = int(m.sum())
            rows["event"].append(np.full(n, i))
            rows["y01"].append(np.repeat(ev.y01[None], n, 0))
            rows["y02"].append(np.repeat(ev.y02[None], n, 0))
            rows["combo"].append(ev.combos[m])
            rows["S"].append(ev.S[m])
        if not ids:
            raise ArtifactError(f"{self.root}: dataset has no events")
        out = {k: np.concatenate(v) for k, v in rows.items()}
        out["event_ids"] = np.asarray(ids)
        return out
