"""Forming y0 online, as the data set defines it (tac.data.dataset.DatasetMeta, and
tac.grid.features for y02):

* y01 = pre-fault steady-state active-power flows on the monitored tie-lines (MW), averaged over a
  window of frames that ends when the fault is applied;
* y02 = frequency deviation (Hz) of each generator bus with respect to the reference bus, the
  mean over the frames of the feature's span after clearing (t0, the protection signal):
  ``tac.grid.features.y02_from_reports``, the function data generation uses too.
"""

from __future__ import annotations

import bisect
import math
import re
from dataclasses import dataclass

import numpy as np

from tac.errors import ArtifactError, ConfigError
from tac.grid.features import FEATURES, FeatureDef, y02_from_reports

STAMP_TOL = 1e-6  #: s: a stamp this close to a span's end is on it (PMU stamps are in us, and a
# wall-time stamp, ~1.8e9 s, carries float64 rounding of ~2e-7 s)
SIGNAL_SLACK_S = 2.0  #: s of frames kept beyond y01's window before any fault: the APPLIED
# signal may arrive that much behind the frames stamped after it and still find its window
MAX_KEPT_S = 60.0  #: s of frames kept at most while a fault is on (its clearing not heard)


# the surrogate's feature names <-> what the online side must measure
_FLOW = re.compile(r"^p_tl\[(.+)\]$")
_DW = re.compile(r"^dw_sg\[(\d+)\]$")


def parse_feature_names(names: list[str]) -> tuple[list[str], list[int]]:
    """["p_tl[6-7]", ..., "dw_sg[10]", ...] -> (tie_lines, gen_buses), order kept."""
    tie, gens = [], []
    for n in names:
        if m := _FLOW.match(n):
            if gens:
                raise ArtifactError(f"feature {n!r} after the dw_sg features: y0 = [p_tl, dw_sg]")
            tie.append(m.group(1))
        elif m := _DW.match(n):
            gens.append(int(m.group(1)))
        else:
            raise ArtifactError(f"unknown feature name {n!r} (expected p_tl[<line>] or dw_sg[<bus>])")
    return tie, gens


def channel_freq(bus: int) -> str:
    return f"f[{bus}]"


def channel_flow(line: str) -> str:
    return f"p[{line}]"


@dataclass
class CapturedY0:
    y0: np.ndarray
    t_fault: float
    t_clear: float
    frame_time: float  # time of the last frame of y02's span
    window_frames: int  # pre-fault frames averaged for y01
    span_frames: int = 0  # complete frames averaged for y02


class FeatureCapture:
    """Feed it frames (time, {channel: value}) and the protection signal (fault applied,
    cleared); it gives y0 once, as soon as everything y0 needs has arrived, in whatever order it
    arrived: a frame late behind the event, or an event late behind the frames (a loaded
    machine delivers the plant's events and the supervisor's frames on separate topics, and
    either may be the later). y0 is a function of the frames' stamps and values only, never of
    their arrival order, so a replayed bag gives the live decision's y0 exactly."""

    def __init__(self, tie_lines: list[str], gen_buses: list[int], reference_bus: int,
                 window_s: float = 1.0, f_nominal: float = 60.0,
                 features: FeatureDef = FEATURES) -> None:
        self.flow_ch = [channel_flow(t) for t in tie_lines]
        self.gen_ch = [channel_freq(b) for b in gen_buses]
        self.ref_ch = channel_freq(reference_bus)
        self.window_s = window_s
        self.f_nominal, self.features = f_nominal, features
        self._times: list[float] = []  # the frames kept, by stamp (bisect: any arrival order)
        self._rows: list[tuple[np.ndarray, np.ndarray]] = []  # (flows, [f_gen..., f_ref])
        self.t_fault: float | None = None
        self.t_clear: float | None = None
        self._ready = math.inf
        self.result: CapturedY0 | None = None

    @property
    def channels(self) -> list[str]:
        return [*self.flow_ch, *self.gen_ch, self.ref_ch]

    def check_channels(self, available: list[str]) -> None:
        missing = [c for c in self.channels if c not in set(available)]
        if missing:
            raise ConfigError(f"frames lack channels the model needs: {missing[:6]}"
                              f"{' ...' if len(missing) > 6 else ''}")

    def fault_applied(self, t: float) -> None:
        """The fault's instant: y01 is the mean of the flows stamped in the window before it,
        also of frames that arrive after this signal (the supervisor's frames lag it by its
        lag time, more on a loaded machine)."""
        self.t_fault, self.t_clear, self.result, self._ready = t, None, None, math.inf
        self._trim()

    def fault_cleared(self, t: float) -> CapturedY0 | None:
        """The clearing instant (t0). Returns y0 if the frames of y02's span are already in
        (the signal came late behind them), else None: :meth:`add_frame` gives it later."""
        self.t_clear = t
        self._ready = self.features.ready_time(t, self.f_nominal)  # the span's last report
        return self._complete()

    def span(self) -> tuple[float, float]:
        """(lo, hi]: the frame times y02 averages (needs the clearing instant)."""
        return self.features.span(self.t_clear, self.f_nominal)

    def add_frame(self, t: float, values: dict[str, float]) -> CapturedY0 | None:
        """Returns the captured y0 once everything it needs has arrived (once)."""
        if self.result is not None:
            return None  # decided: the next fault starts a new capture (rearm)
        flows = np.array([values.get(c, np.nan) for c in self.flow_ch], float)
        f = np.array([values.get(c, np.nan) for c in [*self.gen_ch, self.ref_ch]], float)
        k = bisect.bisect_right(self._times, t)
        self._times.insert(k, t)
        self._rows.insert(k, (flows, f))
        self._trim()
        return self._complete() if t >= self._ready - STAMP_TOL else None

    def _trim(self) -> None:
        """Keep what a capture can still need: from the y01 window of the fault on, or (no fault
        yet) the last window plus the slack an APPLIED signal may come late by."""
        if not self._times:
            return
        newest = self._times[-1]
        if self.t_fault is not None:  # (bounded: a clearing never heard must not grow it)
            keep = max(self.t_fault - self.window_s - STAMP_TOL, newest - MAX_KEPT_S)
        else:
            keep = newest - self.window_s - SIGNAL_SLACK_S
        k = bisect.bisect_left(self._times, keep)
        if k:
            del self._times[:k], self._rows[:k]

    def _window(self) -> list[np.ndarray]:
        """The pre-fault flows of y01's window (frames with every flow)."""
        lo = bisect.bisect_left(self._times, self.t_fault - self.window_s)
        hi = bisect.bisect_right(self._times, self.t_fault + STAMP_TOL)
        return [fl for fl, _ in self._rows[lo:hi] if np.all(np.isfinite(fl))]

    def _span_rows(self) -> list[np.ndarray]:
        lo, hi = self.span()
        a = bisect.bisect_right(self._times, lo + STAMP_TOL)
        b = bisect.bisect_right(self._times, hi + STAMP_TOL)
        return [f for _, f in self._rows[a:b]]

    def _complete(self) -> CapturedY0 | None:
        """y0, if the fault, its clearing, a window frame and the span (a frame at or after its
        last report: the supervisor emits in stamp order) are all in; else None."""
        if (self.result is not None or self.t_fault is None or self.t_clear is None
                or not self._times or self._times[-1] < self._ready - STAMP_TOL):
            return None
        window = self._window()
        span = [f for f in self._span_rows() if np.all(np.isfinite(f))]
        if not window or not span:
            return None  # no y01, or none of the span's frames was complete (no y02)
        f = np.array(span)
        dw = y02_from_reports(f[:, :-1], f[:, -1])
        t_last = self._times[bisect.bisect_right(self._times, self.span()[1] + STAMP_TOL) - 1]
        self.result = CapturedY0(np.concatenate([np.mean(window, axis=0), dw]), self.t_fault,
                                 self.t_clear, t_last, len(window), len(span))
        return self.result

    def why_no_y0(self) -> str:
        """Why no y0 has been captured for the current event (for the no-decision report)."""
        if self.t_fault is None:
            return "no fault applied (the protection signal was not heard)"
        if self.t_clear is None:
            return "the fault has not been cleared (no clearing event heard)"
        if not self._window():
            return (f"no pre-fault frame with every tie-line flow in the {self.window_s:g} s "
                    f"window before t={self.t_fault:.3f}s")
        lo, hi = self.span()
        rows = self._span_rows()
        complete = [f for f in rows if np.all(np.isfinite(f))]
        if rows and not complete and self._times[-1] >= self._ready - STAMP_TOL:
            missing = sorted({c for f in rows for c, v in zip(self.gen_ch, f, strict=False)
                              if not np.isfinite(v)})
            return (f"no complete frame in y02's span ({lo:.3f}, {hi:.3f}] s after clearing at "
                    f"{self.t_clear:.3f} s: missing {missing[:6]}")
        newest = f"; newest frame t={self._times[-1]:.3f}s" if self._times else "; no frame yet"
        return (f"the frames of y02's span ({lo:.3f}, {hi:.3f}] s after clearing at "
                f"{self.t_clear:.3f} s have not all arrived ({len(rows)} so far{newest})")

    def rearm(self) -> None:
        """Back to steady state after an event (next fault starts a new capture)."""
        self.t_fault = self.t_clear = None
        self.result = None
        self._ready = math.inf
        self._times.clear()
        self._rows.clear()
