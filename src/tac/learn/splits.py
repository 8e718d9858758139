"""Event-wise data splits: held-out faults, held-out OCs, the corridor test, grouped K-fold.

A split spec is a short string, used by `tac train` and `tac evaluate` and stored in the model:

- ``none``                 train on every event (no test events)
- ``faults:28,27,6``       test = events at these fault buses, train = the others
- ``ocs:OC3,OC10``         test = events of these operating conditions, train = the others
- ``faults:28,6;ocs:OC3``  train = events whose fault AND OC are both outside the lists,
                           test = every other event (unseen fault, unseen OC, or both)
- ``corridor``             the paper's corridor test: train on faults 13 and 7, test on 28, 27, 6
                           (events at other buses unused); ``corridor:13,7/28,27,6`` spells it out
- ``random:0.2``           a seeded random 20 % of the events as test
- ``events:id1,id2``       explicit test event ids
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tac.errors import ConfigError

from .data import EventTable

CORRIDOR_TRAIN = ("13", "7")
CORRIDOR_TEST = ("28", "27", "6")


@dataclass
class Split:
    spec: str
    train: np.ndarray  # event indices
    test: np.ndarray

    def describe(self, table: EventTable) -> str:
        tf = sorted({table.faults[i] for i in self.train})
        sf = sorted({table.faults[i] for i in self.test})
        to = sorted({table.ocs[i] for i in self.train})
        so = sorted({table.ocs[i] for i in self.test})
        return (
            f"split {self.spec!r}: train {len(self.train)} events (faults {tf}, {len(to)} OCs), "
            f"test {len(self.test)} events (faults {sf}, OCs {so if len(so) <= 8 else len(so)})"
        )


def _items(text: str) -> list[str]:
    return [s.strip() for s in text.split(",") if s.strip()]


def make_split(table: EventTable, spec: str, seed: int = 0) -> Split:
    """Apply a split spec (see module doc) to the events of `table`."""
    spec = (spec or "none").strip()
    faults = np.asarray(table.faults)
    ocs = np.asarray(table.ocs)
    idx = np.arange(table.n_events)
    if spec == "none":
        return Split(spec, idx, idx[:0])
    if spec.startswith("corridor"):
        tr, te = CORRIDOR_TRAIN, CORRIDOR_TEST
        if ":" in spec:
            try:
                a, b = spec.split(":", 1)[1].split("/")
                tr, te = tuple(_items(a)), tuple(_items(b))
            except ValueError as exc:
                raise ConfigError(
                    f"split {spec!r}: expected corridor:<train buses>/<test buses>"
                ) from exc
        train, test = idx[np.isin(faults, tr)], idx[np.isin(faults, te)]
        if not len(train) or not len(test):
            raise ConfigError(
                f"split {spec!r}: needs events at fault buses {list(tr)} (train) and {list(te)} (test); "
                f"dataset has faults {sorted(set(table.faults))}"
            )
        return Split(spec, train, test)
    if spec.startswith("random:"):
        try:
            frac = float(spec.split(":", 1)[1])
        except ValueError as exc:
            raise ConfigError(f"split {spec!r}: expected random:<fraction>") from exc
        if not 0 < frac < 1:
            raise ConfigError(f"split {spec!r}: fraction must be in (0, 1)")
        perm = np.random.default_rng(seed).permutation(table.n_events)
        n_test = max(1, int(round(frac * table.n_events)))
        return Split(spec, np.sort(perm[n_test:]), np.sort(perm[:n_test]))
    if spec.startswith("events:"):
        want = set(_items(spec.split(":", 1)[1]))
        is_test = np.isin(np.asarray(table.event_ids), list(want))
        return _check(spec, idx[~is_test], idx[is_test])
    held_f: list[str] = []
    held_o: list[str] = []
    for part in spec.split(";"):
        key, _, val = part.partition(":")
        key = key.strip()
        if key == "faults":
            held_f += _items(val)
        elif key == "ocs":
            held_o += _items(val)
        else:
            raise ConfigError(
                f"split {spec!r}: unknown part {part!r} (use none, faults:..., ocs:..., corridor, "
                "random:<frac>, events:...)"
            )
    in_f = np.isin(faults, held_f)
    in_o = np.isin(ocs, held_o)
    unknown = [f for f in held_f if f not in set(table.faults)] + [
        o for o in held_o if o not in set(table.ocs)
    ]
    if unknown:
        raise ConfigError(
            f"split {spec!r}: {unknown} not in the dataset (faults "
            f"{sorted(set(table.faults))}, OCs {sorted(set(table.ocs))})"
        )
    train = idx[~in_f & ~in_o]
    test = idx[in_f | in_o]
    return _check(spec, train, test)


def _check(spec: str, train: np.ndarray, test: np.ndarray) -> Split:
    if not len(train):
        raise ConfigError(f"split {spec!r} leaves no training event")
    return Split(spec, train, test)


def group_kfold(
    groups: list[str] | np.ndarray, k: int, seed: int = 0
) -> list[tuple[np.ndarray, np.ndarray]]:
    """K folds of positions 0..n-1 such that each group (fault, OC or event) lies in one fold."""
    groups = np.asarray(groups)
    uniq = np.unique(groups)
    if len(uniq) < 2:
        raise ConfigError(f"cross-validation needs at least 2 groups, got {len(uniq)}")
    k = min(k, len(uniq))
    perm = np.random.default_rng(seed).permutation(len(uniq))
    fold_of = {uniq[g]: i % k for i, g in enumerate(perm)}
    f = np.array([fold_of[g] for g in groups])
    pos = np.arange(len(groups))
    return [(pos[f != i], pos[f == i]) for i in range(k)]
