"""Training on y0 as PMUs deliver it: draws of the PMU model (:class:`tac.grid.features.PmuNoise`,
the one `tac validate features` scores on) from the bus angles a data set keeps per event.

Per event the clean reports of the span are read once for every shift of the span (-J .. +J
reports, :func:`tac.grid.features.reports_from_angles`); a training batch then draws, per event,
a shift and the noise of every report (``PmuNoise.draw``), or keeps the event's clean y0 with
probability ``clean``. S does not change: the combinations are switched at ``t_switch``, after
the span, so the same event measured by another PMU chain has the same Total Actions.
"""

from __future__ import annotations

import numpy as np

from tac.errors import ConfigError
from tac.grid.features import FEATURES, PmuNoise, check_features, reports_from_angles

from .data import EventTable

DEFAULT_PMU_CONFIG = "pmu/impaired.yaml"  #: under the repository's config/


class PmuAugmenter:
    """Draws of raw y0 [b, F] for events of a table (see the module doc)."""

    def __init__(self, table: EventTable, noise: PmuNoise, clean: float = 0.25) -> None:
        if not 0.0 <= clean <= 1.0:
            raise ConfigError(f"augment clean fraction {clean}: must lie in [0, 1]")
        check_features(table.meta.features, "data set (augmentation)")
        if not table.angles or any(a is None for a in table.angles):
            missing = sum(a is None for a in table.angles) if table.angles else table.n_events
            raise ConfigError(
                f"augment pmu: {missing} of {table.n_events} events of the data set keep no bus "
                "angles after clearing (extra y02_t / y02_angles): regenerate it with this "
                "version (`tac data generate`), or train without --augment")
        self.noise, self.clean = noise, clean
        self.y0 = table.y0
        n01 = len(table.meta.tie_lines)
        self.y01 = table.y0[:, :n01]
        from tac.grid.case import load_case

        f0 = load_case(table.meta.case_name, check_network=False).spec.f_nominal
        shifts = noise.shifts
        self.reports = np.stack([  # [E, n_shifts, n_reports, n_g + 1]
            np.stack([reports_from_angles(FEATURES, t_clear, f0, t, a[:, :-1], a[:, -1],
                                          shift_reports=int(s)) for s in shifts])
            for (t, a), t_clear in zip(table.angles, table.t_clears, strict=True)])

    def sample(self, idx: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Raw y0 of events ``idx``: a PMU-model draw each, or clean with probability ``clean``."""
        idx = np.asarray(idx)
        s = rng.integers(0, self.reports.shape[1], len(idx))
        y = self.noise.draw(self.y01[idx], self.reports[idx, s], rng)
        if y.shape[1] < self.y0.shape[1]:  # columns past the measurements (the delay) as they are
            y = np.column_stack([y, self.y0[idx, y.shape[1]:]])
        keep = rng.random(len(idx)) < self.clean
        y[keep] = self.y0[idx[keep]]
        return y


def make_augmenter(kind: str, table: EventTable, clean: float) -> PmuAugmenter | None:
    """``none`` (no augmentation) or ``pmu`` (the PMU model of config/pmu/impaired.yaml)."""
    if kind == "none":
        return None
    if kind != "pmu":
        raise ConfigError(f"augment {kind!r}: use none or pmu")
    return PmuAugmenter(table, default_noise(), clean)


def default_noise() -> PmuNoise:
    """The PMU model's noise of config/pmu/impaired.yaml (as `tac validate features` uses)."""
    from tac.grid.case import config_dir

    return PmuNoise.from_pmu_config(config_dir() / DEFAULT_PMU_CONFIG)


def pmu_view(table: EventTable, seed: int) -> EventTable:
    """The table with every y0 one draw of the PMU model (no clean ones; seeded): what a model
    would be given online, for scoring."""
    aug = PmuAugmenter(table, default_noise(), 0.0)
    view = table.subset(np.arange(table.n_events))
    view.y0 = aug.sample(np.arange(table.n_events), np.random.default_rng(seed))
    return view
