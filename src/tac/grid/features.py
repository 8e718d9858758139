"""The surrogate's input features, one definition for data generation (both engines) and for
the online path (the coordinator, from the supervisor's frames).

y01: the pre-fault tie-line flows (MW, in ``case.tie_lines`` order).

y02 (definition ``pmu-window/1``, :data:`FEATURES`): per generator bus, the frequency a PMU
reports, minus the reference bus's, averaged over the reports of a short window right after
clearing (Hz, in ``case.gen_buses`` order). The PMU's frequency is a phase-difference estimate
over a window of ``window_cycles`` nominal cycles (the C37.118.1 P-class window, two cycles):
``f(t) = f0 + (theta(t) - theta(t - T)) / (2 pi T)`` (:func:`pmu_frequency`). Only reports whose
estimator window lies wholly after the breaker opened are used: the bus angles jump at fault
inception and at clearing, and a derivative across a jump is what made the old definition
(``busfreq-at-clearing/1``: the engines' BusFreq output at ``t_clear - CLEAR_EPS``) depend on
the integrator's step and method (44-58 % apart between ANDES and the batch engine).

Offline, an engine records the bus angles after clearing (:func:`angle_times` says when);
:func:`y02_from_angles` turns them into PMU reports and then into y02 with
:func:`y02_from_reports`, the function the coordinator calls on its frames.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tac.errors import ArtifactError, ConfigError
from tac.grid.engine import Engine

CLEAR_EPS = 1e-4  # "at clearing": the instant just before the breaker opens (MBC initial state)
LEGACY_FEATURES = "busfreq-at-clearing/1"  # data sets and models made before the tag existed


@dataclass(frozen=True)
class FeatureDef:
    """How y02 is read; ``tag`` is recorded in every data set and model."""

    name: str = "pmu-window"
    version: int = 1
    fps: int = 60  # PMU reporting rate (reports / s)
    window_cycles: float = 2.0  # the estimator's window, nominal cycles (P class)
    margin_s: float = 1 / 60  # one report more after clearing (a clearing instant seen early)
    span_s: float = 0.1  # the reports averaged: stamps in (t_clear + T + margin, ... + span]

    @property
    def tag(self) -> str:
        return f"{self.name}/{self.version}"

    def window_s(self, f_nominal: float) -> float:
        return self.window_cycles / f_nominal

    def span(self, t_clear: float, f_nominal: float) -> tuple[float, float]:
        """(lo, hi]: the stamps of the reports averaged. Every such report's estimator window
        starts after clearing, with a margin."""
        lo = t_clear + self.window_s(f_nominal) + self.margin_s
        return lo, lo + self.span_s

    def report_times(self, t_clear: float, f_nominal: float) -> np.ndarray:
        """The reporting instants (k / fps) in the span."""
        lo, hi = self.span(t_clear, f_nominal)
        k0, k1 = math.floor(lo * self.fps + 1e-6) + 1, math.floor(hi * self.fps + 1e-6)
        return np.arange(k0, max(k0, k1) + 1) / self.fps

    def ready_time(self, t_clear: float, f_nominal: float) -> float:
        """When the last report of the span is stamped (y02 exists from then on)."""
        return float(self.report_times(t_clear, f_nominal)[-1])


FEATURES = FeatureDef()


def check_features(tag: str, what: str, expected: str | None = None) -> None:
    """Refuse a data set or model whose y0 was defined otherwise than this build forms it."""
    expected = FEATURES.tag if expected is None else expected
    if tag != expected:
        raise ArtifactError(
            f"{what}: its features are {tag!r}, this build forms {expected!r} "
            f"(y02 = PMU frequency over a window after clearing, tac.grid.features); its inputs "
            f"would mean something else: regenerate the data and retrain "
            f"(reports/learn/regenerate_<case>.sh)")


def pmu_frequency(theta_now, theta_then, T: float, f0: float):
    """The PMU's frequency estimate (Hz) from the bus angle (rad) now and ``T`` s earlier (the
    difference taken modulo 2 pi: the angles may come wrapped)."""
    d = np.remainder(np.asarray(theta_now) - np.asarray(theta_then) + math.pi, 2 * math.pi)
    return f0 + (d - math.pi) / (2 * math.pi * T)


def angle_times(fd: FeatureDef, t_clear: float, f_nominal: float) -> np.ndarray:
    """The instants whose bus angles the reports of the span need (all after clearing)."""
    tr = fd.report_times(t_clear, f_nominal)
    return np.unique(np.round(np.concatenate([tr - fd.window_s(f_nominal), tr]), 9))


def y02_from_reports(f_gen, f_ref) -> np.ndarray:
    """y02 from the reports of the span: ``f_gen`` [n_reports, n_g], ``f_ref`` [n_reports] (Hz).

    Reports with a missing value (NaN) are left out; all-missing gives NaN (no y02)."""
    f_gen = np.atleast_2d(np.asarray(f_gen, float))
    d = f_gen - np.asarray(f_ref, float).reshape(-1, 1)
    full = np.isfinite(d).all(axis=1)
    return d[full].mean(axis=0) if full.any() else np.full(f_gen.shape[1], np.nan)


def reports_from_angles(fd: FeatureDef, t_clear: float, f_nominal: float, t, a_gen, a_ref,
                        shift_reports: int = 0) -> np.ndarray:
    """The PMU frequency reports of the span [n_reports, n_g + 1] (generator buses, then the
    reference bus; Hz) from bus angles recorded after clearing: ``t`` [n], ``a_gen`` [n, n_g],
    ``a_ref`` [n] (rad; linear interpolation between the recorded instants). ``shift_reports``
    moves the span by whole reports (a clearing instant seen one report early or late)."""
    t = np.asarray(t, float)
    a = np.unwrap(np.column_stack([np.asarray(a_gen, float), np.asarray(a_ref, float)]), axis=0)
    T = fd.window_s(f_nominal)
    tr = fd.report_times(t_clear, f_nominal) + shift_reports / fd.fps
    if tr[0] - T < t[0] - 1e-9 or tr[-1] > t[-1] + 1e-9:
        raise ValueError(f"angles recorded over [{t[0]:.4f}, {t[-1]:.4f}] s; the span needs "
                         f"[{tr[0] - T:.4f}, {tr[-1]:.4f}] s")
    at = np.column_stack([np.interp(tr, t, a[:, j]) for j in range(a.shape[1])])
    before = np.column_stack([np.interp(tr - T, t, a[:, j]) for j in range(a.shape[1])])
    return pmu_frequency(at, before, T, f_nominal)


def y02_from_angles(fd: FeatureDef, t_clear: float, f_nominal: float, t, a_gen, a_ref,
                    shift_reports: int = 0) -> np.ndarray:
    """y02 from bus angles recorded after clearing (see :func:`reports_from_angles`)."""
    f = reports_from_angles(fd, t_clear, f_nominal, t, a_gen, a_ref, shift_reports)
    return y02_from_reports(f[:, :-1], f[:, -1])


def record_until(fd: FeatureDef, t_clear: float, f_nominal: float, extra_reports: int = 1) -> float:
    """How long after clearing an engine records angles (the span, plus ``extra_reports`` for a
    span shifted late)."""
    return fd.ready_time(t_clear, f_nominal) + extra_reports / fd.fps


def check_timing(case, t_clear: float, t_switch: float, t_end: float,
                 fd: FeatureDef = FEATURES) -> None:
    """A combination can only be switched once y02 exists: t_switch after the span's end."""
    ready = record_until(fd, t_clear, case.spec.f_nominal, extra_reports=1)
    if not ready <= t_switch + 1e-9 < t_end:
        raise ConfigError(
            f"timing: need t_clear + {ready - t_clear:.4f} s (the features' span, "
            f"{fd.tag}, and one report) <= t_switch < t_end; got t_clear={t_clear}, "
            f"t_switch={t_switch}, t_end={t_end}")


def pre_fault_features(case, eng: Engine) -> np.ndarray:
    m = eng.measure()
    return np.array([m.line_p_mw[tl] for tl in case.tie_lines], float)


def clearing_features(case, m) -> np.ndarray:
    """The BusFreq frequency deviations at one instant (``busfreq-at-clearing/1``; the MBC's
    initial state reads them at ``t_clear - CLEAR_EPS``)."""
    ref = m.bus_freq_hz[case.reference_bus]
    return np.array([m.bus_freq_hz[b] - ref for b in case.gen_buses], float)


def record_angles(case, eng: Engine, fd: FeatureDef = FEATURES, extra_reports: int = 1):
    """Step ``eng`` (just cleared, at ``t_clear``) through the instants the span needs, reading
    the generator and reference bus angles: (t [n], a_gen [n, n_g], a_ref [n])."""
    f0 = case.spec.f_nominal
    t_c = eng.t
    t_end = record_until(fd, t_c, f0, extra_reports)
    # the report grid (k / fps) after clearing, plus the instants the windows need
    k0, k1 = math.floor(t_c * fd.fps + 1e-6) + 1, math.floor(t_end * fd.fps + 1e-6)
    times = np.unique(np.round(np.concatenate([np.arange(k0, k1 + 1) / fd.fps,
                                               angle_times(fd, t_c, f0)]), 9))
    times = times[times > t_c + 1e-9]
    rows = []
    for tt in times:
        eng.advance_to(float(tt))
        m = eng.measure()
        rows.append([m.bus_va[b] for b in case.gen_buses] + [m.bus_va[case.reference_bus]])
    a = np.asarray(rows, float)
    return times, a[:, :-1], a[:, -1]


def y02_of_engine(case, eng: Engine, fd: FeatureDef = FEATURES) -> np.ndarray:
    """y02 read from a steppable engine just after clearing (leaves it past the span)."""
    t_c = eng.t
    t, a_gen, a_ref = record_angles(case, eng, fd, extra_reports=0)
    return y02_from_angles(fd, t_c, case.spec.f_nominal, t, a_gen, a_ref)


@dataclass
class PmuNoise:
    """The PMU model of y0 (defaults: config/pmu/impaired.yaml's noise): Gaussian noise on every
    frequency report and on every pre-fault flow report (y01 averages ``prefault_reports``), and
    the span seen up to ``jitter_reports`` reports early or late (a clearing instant on the
    wrong report). `tac validate features` scores decisions on it; `tac train --augment pmu`
    trains on draws of it."""

    frequency_hz: float = 0.0005
    flow_mw: float = 0.5
    jitter_reports: int = 1
    prefault_reports: int = 60  # reports averaged for y01 (1 s at 60 fps)
    seed: int = 0

    @classmethod
    def from_pmu_config(cls, path, **kw) -> PmuNoise:
        from tac.config import read_yaml

        data = read_yaml(path, "PMU config") or {}
        noise = (data.get("defaults") or {}).get("noise") or {}
        return cls(frequency_hz=float(noise.get("frequency", 0.0)),
                   flow_mw=float(noise.get("p", 0.0)), **kw)

    @property
    def shifts(self) -> np.ndarray:
        return np.arange(-self.jitter_reports, self.jitter_reports + 1)

    def draw(self, y01, reports, rng: np.random.Generator) -> np.ndarray:
        """y0 = [y01, y02] from clean pre-fault flows ``y01`` [..., n_tl] and clean span reports
        ``reports`` [..., n_reports, n_g + 1] (generators, then the reference bus; Hz), each
        report and flow with its noise drawn (leading axes: events, vectorised)."""
        y01 = np.asarray(y01, float)
        f = np.asarray(reports, float)
        f = f + rng.normal(0.0, self.frequency_hz, f.shape)
        n01 = rng.normal(0.0, self.flow_mw / np.sqrt(self.prefault_reports), y01.shape)
        if f.ndim == 2:  # one event: reports with a missing value left out
            return np.concatenate([y01 + n01, y02_from_reports(f[:, :-1], f[:, -1])])
        d = f[..., :-1] - f[..., -1:]  # events (clean: no NaN)
        return np.concatenate([y01 + n01, d.mean(axis=-2)], axis=-1)

    def y0(self, fd: FeatureDef, t_clear: float, f_nominal: float, y01, angles,
           rng: np.random.Generator) -> tuple[np.ndarray, int]:
        """One draw of y0 from the angles recorded after clearing ``(t, a_gen, a_ref)``;
        returns (y0, the span's shift in reports)."""
        shift = int(rng.integers(-self.jitter_reports, self.jitter_reports + 1))
        f = reports_from_angles(fd, t_clear, f_nominal, *angles, shift_reports=shift)
        return self.draw(y01, f, rng), shift
