"""Forming y0 online, as the data set defines it (tac.data.dataset.DatasetMeta):

* y01 = pre-fault steady-state active-power flows on the monitored tie-lines (MW), averaged over a
  window of frames that ends when the fault is applied;
* y02 = frequency deviation (Hz) of each generator bus with respect to the reference bus in the
  first frame at or after fault clearing (the protection signal, t0).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from tac.errors import ConfigError


def channel_freq(bus: int) -> str:
    return f"f[{bus}]"


def channel_flow(line: str) -> str:
    return f"p[{line}]"


@dataclass
class CapturedY0:
    y0: np.ndarray
    t_fault: float
    t_clear: float
    frame_time: float  # time of the frame that gave y02
    window_frames: int


class FeatureCapture:
    """Feed it frames (time, {channel: value}); ask it for y0 once the fault has cleared."""

    def __init__(self, tie_lines: list[str], gen_buses: list[int], reference_bus: int,
                 window_s: float = 1.0) -> None:
        self.flow_ch = [channel_flow(t) for t in tie_lines]
        self.gen_ch = [channel_freq(b) for b in gen_buses]
        self.ref_ch = channel_freq(reference_bus)
        self.window_s = window_s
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
        """Freeze the steady-state flows: mean over the window before `t`."""
        self.t_fault, self.t_clear, self.result = t, None, None
        rows = [v for (tt, v) in self._flows if t - self.window_s <= tt <= t]
        if not rows:
            self._steady, self._n_window = None, 0
        else:
            self._steady, self._n_window = np.mean(rows, axis=0), len(rows)

    def fault_cleared(self, t: float) -> None:
        self.t_clear = t

    def add_frame(self, t: float, values: dict[str, float]) -> CapturedY0 | None:
        """Returns the captured y0 the first time a frame at/after clearing arrives."""
        if self.t_fault is None:
            flows = np.array([values.get(c, np.nan) for c in self.flow_ch], float)
            if np.all(np.isfinite(flows)):
                self._flows.append((t, flows))
                while self._flows and self._flows[0][0] < t - self.window_s:
                    self._flows.popleft()
            return None
        if self.t_clear is None or self.result is not None or t < self.t_clear - 1e-9:
            return None
        if self._steady is None:
            return None  # no pre-fault frames: cannot form y01
        ref = values.get(self.ref_ch, np.nan)
        dw = np.array([values.get(c, np.nan) - ref for c in self.gen_ch], float)
        if not np.all(np.isfinite(dw)):
            self._incomplete = [c for c, v in zip(self.gen_ch, dw, strict=True) if not np.isfinite(v)]
            return None  # wait for a complete frame
        self.result = CapturedY0(np.concatenate([self._steady, dw]), self.t_fault, self.t_clear,
                                 t, self._n_window)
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
        missing = getattr(self, "_incomplete", None)
        if missing:
            return f"no complete frame since clearing: missing {missing[:6]}"
        return f"no frame at or after clearing (t={self.t_clear:.3f}s) arrived"

    def rearm(self) -> None:
        """Back to steady state after an event (next fault starts a new capture)."""
        self.t_fault = self.t_clear = None
        self.result = None
        self._flows.clear()
