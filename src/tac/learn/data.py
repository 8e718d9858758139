"""In-memory view of a dataset for learning: one row per event, one column per combination.

`EventTable` keeps y0 = [y01, y02] per event (never repeated per combination), the union of the
combinations seen (normally all 2^n_c) and the matrix S[event, combination] with a mask of valid
samples. Splits, scaling and metrics all work on events, so all combinations of an event stay
together by construction.

Delay-aware tables (:func:`load_table` on several data sets that differ only in the switching
time t_a): one row per (event, switching delay tau = t_a - t_clear), y0 extended by the column
:data:`DELAY_FEATURE` (s), so a model learns S(y0, tau, gamma). The rows of one event at every
delay share its OC and fault, so OC and fault splits keep them together.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from tac.combos import combo_codes
from tac.data.dataset import Dataset, DatasetMeta
from tac.errors import ArtifactError

DELAY_FEATURE = "tau_switch_s"  #: y0's last column in a delay-aware table / model


@dataclass
class EventTable:
    """Events x combinations. `S[e, k]` is NaN where `mask[e, k]` is False."""

    meta: DatasetMeta
    event_ids: list[str]
    y0: np.ndarray  # [E, F] raw features (y01 then y02)
    combos: np.ndarray  # [K, n_c] uint8, union of the combinations of all events
    S: np.ndarray  # [E, K]
    mask: np.ndarray  # [E, K] bool
    faults: list[str]  # [E] fault bus (as text)
    ocs: list[str]  # [E] operating-condition name
    info: list[dict[str, Any]] = field(default_factory=list)  # [E] {"oc": ..., "fault": ...}
    # [E] (t [n], [a_gen, a_ref] [n, n_g + 1]): the bus angles y02 was read from (data sets
    # that keep them), None per event otherwise; for re-reading y02 (tac.learn.augment)
    angles: list[tuple[np.ndarray, np.ndarray] | None] = field(default_factory=list)
    # [E] switching delay t_a - t_clear of each row, when y0 carries it (a delay-aware table)
    delays: np.ndarray | None = None

    @property
    def t_clears(self) -> list[float]:
        return [float(i["fault"].get("t_clear", self.meta.t_clear)) for i in self.info] \
            if self.info else [self.meta.t_clear] * self.n_events

    @property
    def n_events(self) -> int:
        return len(self.event_ids)

    @property
    def feature_names(self) -> list[str]:
        return self.meta.feature_names + ([DELAY_FEATURE] if self.delays is not None else [])

    def subset(self, idx: np.ndarray | list[int]) -> EventTable:
        idx = np.asarray(idx, dtype=np.int64)
        return EventTable(
            meta=self.meta,
            event_ids=[self.event_ids[i] for i in idx],
            y0=self.y0[idx],
            combos=self.combos,
            S=self.S[idx],
            mask=self.mask[idx],
            faults=[self.faults[i] for i in idx],
            ocs=[self.ocs[i] for i in idx],
            info=[self.info[i] for i in idx] if self.info else [],
            angles=[self.angles[i] for i in idx] if self.angles else [],
            delays=None if self.delays is None else self.delays[idx],
        )

    def combo_index(self, combo: np.ndarray) -> int:
        """Column of a given 0/1 combination; -1 if absent."""
        code = int(combo_codes(np.asarray(combo)[None])[0])
        hits = np.nonzero(combo_codes(self.combos) == code)[0]
        return int(hits[0]) if hits.size else -1

    @classmethod
    def from_dataset(cls, ds: Dataset | str | Path, min_ok: int = 2) -> EventTable:
        """Read every event; events with fewer than `min_ok` valid combinations are dropped."""
        if not isinstance(ds, Dataset):
            ds = Dataset.open(ds)
        meta = ds.meta
        n_c = len(meta.dc_ids)
        events = [ev for ev in ds.events() if int(ev.ok.sum()) >= min_ok]
        if not events:
            raise ArtifactError(f"{ds.root}: no event with at least {min_ok} valid combinations")
        codes = np.unique(np.concatenate([combo_codes(ev.combos) for ev in events]))
        combos = ((codes[:, None] >> np.arange(n_c)) & 1).astype(np.uint8)
        col = {int(c): i for i, c in enumerate(codes)}
        E, K = len(events), len(codes)
        S = np.full((E, K), np.nan)
        mask = np.zeros((E, K), bool)
        for e, ev in enumerate(events):
            cols = np.array([col[int(c)] for c in combo_codes(ev.combos)])
            good = ev.ok & np.isfinite(ev.S) & (ev.S > 0)
            S[e, cols[good]] = ev.S[good]
            mask[e, cols[good]] = True
        y0 = np.stack([np.concatenate([ev.y01, ev.y02]).astype(float) for ev in events])
        return cls(
            meta=meta,
            event_ids=[ev.event_id for ev in events],
            y0=y0,
            combos=combos,
            S=S,
            mask=mask,
            faults=[str(ev.fault.get("bus", "")) for ev in events],
            ocs=[str(ev.oc.get("name", "")) for ev in events],
            info=[{"oc": ev.oc, "fault": ev.fault} for ev in events],
            angles=[(ev.extra["y02_t"], ev.extra["y02_angles"]) if "y02_angles" in ev.extra
                    else None for ev in events],
        )


def switch_delay(meta: DatasetMeta) -> float:
    """tau = t_a - t_clear of a data set (s), rounded to the microsecond."""
    return round(meta.t_switch - meta.t_clear, 6)


def measured_names(names: list[str]) -> list[str]:
    """A model's inputs without the delay: the features a caller measures."""
    return list(names[:-1]) if names and names[-1] == DELAY_FEATURE else list(names)


def delay_table(tables: list[EventTable]) -> EventTable:
    """One delay-aware table from tables of the same plant, features and horizon whose
    switching times differ (see the module doc); the first table's meta is kept."""
    base = tables[0].meta
    free = {"created", "versions", "engine", "t_switch"}  # may differ between the data sets
    taus = [switch_delay(t.meta) for t in tables]
    for i, t in enumerate(tables):
        if t.delays is not None:
            raise ArtifactError("delay_table: the tables must be plain data sets")
        if t.meta.model_dump(exclude=free) != base.model_dump(exclude=free):
            raise ArtifactError(
                f"data set {i + 1}: made on another plant, DCs, features or horizon than the "
                f"first ({t.meta.case_name} vs {base.case_name}); only t_switch may differ")
        if taus[i] in taus[:i]:
            raise ArtifactError(f"data sets {taus.index(taus[i]) + 1} and {i + 1} have the same "
                                f"switching delay {taus[i]:g} s")
        if not np.array_equal(t.combos, tables[0].combos):
            raise ArtifactError(f"data set {i + 1}: other combinations than the first")
    pairs = list(zip(tables, taus, strict=True))
    delays = np.concatenate([np.full(t.n_events, tau) for t, tau in pairs])
    return EventTable(
        meta=base, event_ids=[f"{e}@tau{tau:g}" for t, tau in pairs for e in t.event_ids],
        y0=np.column_stack([np.concatenate([t.y0 for t in tables]), delays]),
        combos=tables[0].combos,
        S=np.concatenate([t.S for t in tables]), mask=np.concatenate([t.mask for t in tables]),
        faults=[f for t in tables for f in t.faults], ocs=[o for t in tables for o in t.ocs],
        info=[{**i, "tau": tau} for t, tau in pairs for i in t.info],
        angles=[a for t in tables for a in t.angles], delays=delays)


def load_table(paths: list[str | Path] | str | Path, min_ok: int = 2) -> EventTable:
    """The table of one data set, or the delay-aware table of several (:func:`delay_table`)."""
    if isinstance(paths, (str, Path)):
        paths = [paths]
    tables = [EventTable.from_dataset(p, min_ok) for p in paths]
    return tables[0] if len(tables) == 1 else delay_table(tables)
