"""Forming y0 online, as the data set defines it (tac.data.dataset.DatasetMeta, and
tac.grid.features for y02):

* y01 = pre-fault steady-state active-power flows on the monitored tie-lines (MW), averaged over a
  window of frames that ends when the fault is applied;
* y02 = frequency deviation (Hz) of each generator bus with respect to the reference bus, the
  mean over the frames of the feature's span after clearing (t0, the protection signal):
  ``tac.grid.features.y02_from_reports``, the function data generation uses too.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from tac.errors import ConfigError
from tac.grid.features import FEATURES, FeatureDef, y02_from_reports

STAMP_TOL = 1e-6  #: s: a stamp this close to a span's end is on it (PMU stamps are in us, and a
# wall-time stamp, ~1.8e9 s, carries float64 rounding of ~2e-7 s)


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
    """Feed it frames (time, {channel: value}); ask it for y0 once the fault has cleared."""

    def __init__(self, tie_lines: list[str], gen_buses: list[int], reference_bus: int,
                 window_s: float = 1.0, f_nominal: float = 60.0,
                 features: FeatureDef = FEATURES) -> None:
        self.flow_ch = [channel_flow(t) for t in tie_lines]
        self.gen_ch = [channel_freq(b) for b in gen_buses]
        self.ref_ch = channel_freq(reference_bus)
        self.window_s = window_s
        self.f_nominal, self.features = f_nominal, features
        self._span: list[np.ndarray] = []  # [f_gen..., f_ref] of the span's frames
        self._span_seen = 0
        self._flows: deque[tuple[float, np.ndarray]] = deque()
        self.t_fault: float | None = None
        self.t_clear: float | None = None
        self._steady: np.ndarray | None = None
        self._n_window = 0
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
        """The steady-state flows: mean over the window before `t`, from the frames stamped
        there, also those that arrive after the protection signal (the supervisor's frames lag
        it by its lag time, more on a loaded machine)."""
        self.t_fault, self.t_clear, self.result = t, None, None
        self._window_mean()

    def _window_mean(self) -> None:
        t = self.t_fault
        rows = [v for (tt, v) in self._flows if t - self.window_s <= tt <= t + STAMP_TOL]
        if not rows:
            self._steady, self._n_window = None, 0
        else:
            self._steady, self._n_window = np.mean(rows, axis=0), len(rows)

    def fault_cleared(self, t: float) -> None:
        self.t_clear = t
        self._ready = self.features.ready_time(t, self.f_nominal)  # the span's last report
        self._span, self._span_seen = [], 0

    def span(self) -> tuple[float, float]:
        """(lo, hi]: the frame times y02 averages (needs the clearing instant)."""
        return self.features.span(self.t_clear, self.f_nominal)

    def add_frame(self, t: float, values: dict[str, float]) -> CapturedY0 | None:
        """Returns the captured y0 once the frames of y02's span have arrived (once)."""
        pre_fault = self.t_fault is None or (self.result is None and t <= self.t_fault + STAMP_TOL)
        if pre_fault:
            flows = np.array([values.get(c, np.nan) for c in self.flow_ch], float)
            if np.all(np.isfinite(flows)):
                self._flows.append((t, flows))
                while self._flows and self._flows[0][0] < t - self.window_s:
                    self._flows.popleft()
                if self.t_fault is not None:  # a frame of the window, late: the mean again
                    self._window_mean()
            return None
        if self.t_clear is None or self.result is not None or self._steady is None:
            return None  # no pre-fault frames: cannot form y01
        lo, hi = self.span()
        if lo + STAMP_TOL < t <= hi + STAMP_TOL:
            self._span_seen += 1
            f = np.array([values.get(c, np.nan) for c in [*self.gen_ch, self.ref_ch]], float)
            if np.all(np.isfinite(f)):
                self._span.append(f)
            else:
                self._incomplete = [c for c, v in zip(self.gen_ch, f, strict=False)
                                    if not np.isfinite(v)]
        if t < self._ready - STAMP_TOL or not self._span:
            return None  # the span goes on, or none of its frames was complete (no y02)
        f = np.array(self._span)
        dw = y02_from_reports(f[:, :-1], f[:, -1])
        self.result = CapturedY0(np.concatenate([self._steady, dw]), self.t_fault, self.t_clear,
                                 t, self._n_window, len(self._span))
        return self.result

    def why_no_y0(self) -> str:
        """Why no y0 has been captured for the current event (for the no-decision report)."""
        if self.t_fault is None:
            return "no fault applied (the protection signal was not heard)"
        if self.t_clear is None:
            return "the fault has not been cleared (no clearing event heard)"
        if self._steady is None:
            return (f"no pre-fault frame with every tie-line flow in the {self.window_s:g} s "
                    f"window before t={self.t_fault:.3f}s")
        lo, hi = self.span()
        missing = getattr(self, "_incomplete", None)
        if missing and not self._span:
            return (f"no complete frame in y02's span ({lo:.3f}, {hi:.3f}] s after clearing at "
                    f"{self.t_clear:.3f} s: missing {missing[:6]}")
        return (f"the frames of y02's span ({lo:.3f}, {hi:.3f}] s after clearing at "
                f"{self.t_clear:.3f} s have not all arrived ({self._span_seen} so far)")

    def rearm(self) -> None:
        """Back to steady state after an event (next fault starts a new capture)."""
        self.t_fault = self.t_clear = None
        self.result = None
        self._span, self._span_seen = [], 0
        self._flows.clear()
