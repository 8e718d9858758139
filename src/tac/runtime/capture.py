"""Forming y0 online, as the data set defines it (tac.data.dataset.DatasetMeta, and
tac.grid.features for y02):

* y01 = pre-fault steady-state active-power flows on the monitored tie-lines (MW), averaged over a
  window of frames that ends when the fault is applied;
* y02 = frequency deviation (Hz) of each generator bus with respect to the reference bus, the
  mean over the frames of the feature's span after clearing (t0, the protection signal):
  ``tac.grid.features.y02_from_reports``, the function data generation uses too.

Frames carry each value's quality (the supervisor's flags, tac.repair.quality). With
``measured=True`` (issue 27) a channel's average uses only its measured values (OK, late
accepted): y01's flow k over the window frames where it was measured, y02's generator j over
the span's reports where it and the reference were both measured; repaired values count only
where a channel has no measured one (it is then named in ``CapturedY0.unmeasured_channels``).
With ``deskew`` a frequency channel whose step at the fault's inception shows at another stamp
than the fault's is read at its clock's offset (:meth:`_skews`). With ``fill`` (the thin-data
guard) a channel without any value at all (a PMU dead since
before the window) takes ``fill``'s value for it instead of holding the decision forever; it
is named in ``CapturedY0.filled_channels``. Whatever was not wholly measured is in
``CapturedY0.partial_channels``: the coordinator must say so (WARN, decision record).
"""

from __future__ import annotations

import bisect
import math
import re
import warnings
from dataclasses import dataclass

import numpy as np

from tac.errors import ArtifactError, ConfigError
from tac.grid.features import FEATURES, FeatureDef, y02_from_reports
from tac.repair.quality import Quality

MEASURED = (int(Quality.OK), int(Quality.LATE_ACCEPTED))  #: qualities of a measured value
MISSING = int(Quality.MISSING)

STAMP_TOL = 1e-6  #: s: a stamp this close to a span's end is on it (PMU stamps are in us, and a
# wall-time stamp, ~1.8e9 s, carries float64 rounding of ~2e-7 s)
SIGNAL_SLACK_S = 2.0  #: s of frames kept beyond y01's window before any fault: the APPLIED
# signal may arrive that much behind the frames stamped after it and still find its window
MAX_KEPT_S = 60.0  #: s of frames kept at most while a fault is on (its clearing not heard)
MAX_SKEW_S = 0.25  #: deskew: a PMU clock off by up to this much is found and corrected
SKEW_DEADBAND = 1  #: deskew: an offset of this many reports or fewer is not corrected (on
# unskewed WECC-179 PMUs the step shows off on some channels: reports/impairments/wecc179)
MIN_STEP_HZ = 0.005  #: deskew: a frequency excursion at fault inception smaller than this is
# no evidence of the PMU's clock (its offset is left at 0)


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
    #: y0's channels (``p[<line>]``, ``f[<bus>]``) formed with some repaired value, or none
    #: measured, or filled (no value at all): a decision on them must say so
    partial_channels: tuple[str, ...] = ()
    unmeasured_channels: tuple[str, ...] = ()  #: no measured value: repaired values only
    filled_channels: tuple[str, ...] = ()  #: no value at all: the capture's ``fill``

    @property
    def partial(self) -> bool:
        return bool(self.partial_channels)


class FeatureCapture:
    """Feed it frames (time, {channel: value}) and the protection signal (fault applied,
    cleared); it gives y0 once, as soon as everything y0 needs has arrived, in whatever order it
    arrived: a frame late behind the event, or an event late behind the frames (a loaded
    machine delivers the plant's events and the supervisor's frames on separate topics, and
    either may be the later). y0 is a function of the frames' stamps and values only, never of
    their arrival order, so a replayed bag gives the live decision's y0 exactly."""

    def __init__(self, tie_lines: list[str], gen_buses: list[int], reference_bus: int,
                 window_s: float = 1.0, f_nominal: float = 60.0,
                 features: FeatureDef = FEATURES, measured: bool = False,
                 fill: np.ndarray | None = None, deskew: bool = False,
                 extend: int = 0) -> None:
        self.flow_ch = [channel_flow(t) for t in tie_lines]
        self.gen_ch = [channel_freq(b) for b in gen_buses]
        self.ref_ch = channel_freq(reference_bus)
        self.window_s = window_s
        self.f_nominal, self.features = f_nominal, features
        self.measured, self.deskew, self.extend = measured, deskew, extend
        self.skews: np.ndarray | None = None  #: deskew: per frequency channel, reports
        self.fill = None if fill is None else np.asarray(fill, float)
        if self.fill is not None and self.fill.shape != (len(self.flow_ch) + len(self.gen_ch),):
            raise ConfigError(f"capture fill: {self.fill.shape[0]} values for "
                              f"{len(self.flow_ch) + len(self.gen_ch)} features")
        self._times: list[float] = []  # the frames kept, by stamp (bisect: any arrival order)
        # (flows, [f_gen..., f_ref], measured flows, measured f): the values and which of them
        # were measured (quality OK or late accepted; all finite ones when no quality is given)
        self._rows: list[tuple[np.ndarray, ...]] = []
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

    def add_frame(self, t: float, values: dict[str, float],
                  quality: dict[str, int] | None = None) -> CapturedY0 | None:
        """Returns the captured y0 once everything it needs has arrived (once). ``quality``:
        each channel's flag (tac.repair.quality; None: every finite value counts as measured)."""
        if self.result is not None:
            return None  # decided: the next fault starts a new capture (rearm)
        flows = np.array([values.get(c, np.nan) for c in self.flow_ch], float)
        f = np.array([values.get(c, np.nan) for c in [*self.gen_ch, self.ref_ch]], float)
        if quality is None:
            mfl, mf = np.isfinite(flows), np.isfinite(f)
        else:
            mfl = np.array([quality.get(c, MISSING) in MEASURED for c in self.flow_ch])
            mf = np.array([quality.get(c, MISSING) in MEASURED
                           for c in [*self.gen_ch, self.ref_ch]])
            mfl &= np.isfinite(flows)
            mf &= np.isfinite(f)
        k = bisect.bisect_right(self._times, t)
        self._times.insert(k, t)
        self._rows.insert(k, (flows, f, mfl, mf))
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

    def _window_rows(self) -> list[tuple[np.ndarray, ...]]:
        lo = bisect.bisect_left(self._times, self.t_fault - self.window_s)
        hi = bisect.bisect_right(self._times, self.t_fault + STAMP_TOL)
        return self._rows[lo:hi]

    def _window(self) -> list[np.ndarray]:
        """The pre-fault flows of y01's window (frames with every flow)."""
        return [r[0] for r in self._window_rows() if np.all(np.isfinite(r[0]))]

    def _span_full(self) -> list[tuple[np.ndarray, ...]]:
        lo, hi = self.span()
        a = bisect.bisect_right(self._times, lo + STAMP_TOL)
        b = bisect.bisect_right(self._times, hi + STAMP_TOL)
        return self._rows[a:b]

    def _span_rows(self) -> list[np.ndarray]:
        return [r[1] for r in self._span_full()]

    def _complete(self) -> CapturedY0 | None:
        """y0, if the fault, its clearing, a window frame and the span (a frame at or after its
        last report: the supervisor emits in stamp order) are all in; else None."""
        if (self.result is not None or self.t_fault is None or self.t_clear is None
                or not self._times or self._times[-1] < self._ready - STAMP_TOL):
            return None
        t_last = self._times[bisect.bisect_right(self._times, self.span()[1] + STAMP_TOL) - 1]
        if self.measured or self.fill is not None or self.deskew or self.extend:
            got = self._by_channel()
            if got is None:
                return None
            y0, n_win, n_span, part, unmeas, filled = got
            self.result = CapturedY0(y0, self.t_fault, self.t_clear, t_last, n_win, n_span,
                                     part, unmeas, filled)
            return self.result
        window = self._window()
        span = [f for f in self._span_rows() if np.all(np.isfinite(f))]
        if not window or not span:
            return None  # no y01, or none of the span's frames was complete (no y02)
        f = np.array(span)
        dw = y02_from_reports(f[:, :-1], f[:, -1])
        used = [r for r in self._window_rows() if np.all(np.isfinite(r[0]))]
        sp = [r for r in self._span_full() if np.all(np.isfinite(r[1]))]
        part = [c for c, m in zip(self.flow_ch, np.all([r[2] for r in used], axis=0),
                                  strict=True) if not m]
        mf = np.all([r[3] for r in sp], axis=0)
        part += [c for c, m in zip(self.gen_ch, mf[:-1] & mf[-1], strict=True) if not m]
        self.result = CapturedY0(np.concatenate([np.mean(window, axis=0), dw]), self.t_fault,
                                 self.t_clear, t_last, len(window), len(span), tuple(part))
        return self.result

    def _by_channel(self):
        """y0 channel by channel (``measured`` and / or ``fill``): each flow over the window
        frames that have it, each generator over the span's reports that have it and the
        reference; measured values only where there are any (``measured``); ``fill`` for a
        channel without any value. None while a channel has no value and nothing fills it."""
        win, span = self._window_rows(), self._span_full()
        if not win or not span:
            return None
        fl = np.array([r[0] for r in win])
        mfl = np.array([r[2] for r in win])
        f = np.array([r[1] for r in span])
        mf = np.array([r[3] for r in span])
        if self.deskew:
            got = self._deskewed()
            if got is None:
                return None  # a late clock's span is not all in yet
            f, mf = got
        d = f[:, :-1] - f[:, -1:]  # per report, generator minus reference
        md = mf[:, :-1] & mf[:, -1:]  # both measured
        y0, part, unmeas, filled = [], [], [], []
        for xs, ms, chans, off in ((fl, mfl, self.flow_ch, 0),
                                   (d, md, self.gen_ch, len(self.flow_ch))):
            fin = np.isfinite(xs)
            # measured values where a channel has any, else every value it has (repaired)
            use = np.where(ms.any(axis=0), ms, fin) if self.measured else fin
            n = use.sum(axis=0)
            # sums over the rows used (zeros elsewhere): bit for bit np.mean where all are used
            y = np.sum(np.where(use, xs, 0.0), axis=0) / np.maximum(n, 1)
            for k, ch in enumerate(chans):
                if n[k] == 0:
                    if self.fill is None:
                        return None  # this channel has no value yet, and nothing fills it
                    y[k] = self.fill[off + k]
                    filled.append(ch)
                if not ms[:, k].all():
                    part.append(ch)
                if not ms[:, k].any():
                    unmeas.append(ch)
            if off and self.extend:
                got = self._extended(y, ms, f, mf)
                if got is None:
                    return None
            y0.append(y)
        y0 = np.concatenate(y0)
        return (y0, len(win), int(np.all(np.isfinite(f), axis=1).sum()), tuple(part),
                tuple(unmeas), tuple(filled))

    def _extended(self, y, md, f, mf):
        """A generator whose span has no report measured with the reference's: its measured
        reports minus the reference's measured mean, from the span, else from up to
        ``extend`` reports after it (waited for: None until they are in). ``y`` is updated."""
        lo, hi = self.span()
        need = [j for j in range(len(self.gen_ch)) if not md[:, j].any()]
        if not need:
            return y
        after = None
        for j in need:
            g = f[mf[:, j], j]
            r = f[mf[:, -1], -1]
            if g.size == 0:  # nothing in the span: the reports after it
                if after is None:
                    if self._times[-1] < hi + self.extend / self.features.fps - STAMP_TOL:
                        return None
                    a = bisect.bisect_right(self._times, hi + STAMP_TOL)
                    b = bisect.bisect_right(self._times, hi + self.extend / self.features.fps
                                            + STAMP_TOL)
                    after = self._rows[a:b]
                rows = [row for row in after if row[3][j]]
                g = np.array([row[1][j] for row in rows])
                rr = np.array([row[1][-1] for row in rows if row[3][-1]])
                r = rr if rr.size else r
            if g.size and r.size:
                y[j] = g.mean() - r.mean()
        return y

    def _skews(self) -> np.ndarray:
        """Each frequency channel's clock offset, in reports: the fault's inception is one
        instant at every bus, so a channel whose frequency steps away from its pre-fault level
        at another stamp than the fault's (the first report after the APPLIED signal's time)
        is off by the difference (a skewed PMU clock; C37.118's time quality says the same)."""
        fps = self.features.fps
        t_f = self.t_fault
        times = self._times
        a = bisect.bisect_left(times, t_f - MAX_SKEW_S - 0.5)
        b = bisect.bisect_left(times, t_f - MAX_SKEW_S)
        c = bisect.bisect_right(times, t_f + MAX_SKEW_S + STAMP_TOL)
        n = len(self.gen_ch) + 1
        out = np.zeros(n, dtype=int)
        if b <= a or c <= b:
            return out
        pre = np.array([np.where(r[3], r[1], np.nan) for r in self._rows[a:b]])
        win = np.array([np.where(r[3], r[1], np.nan) for r in self._rows[b:c]])
        with warnings.catch_warnings():  # a channel never measured before: NaN, no offset
            warnings.simplefilter("ignore", RuntimeWarning)
            level = np.nanmedian(pre, axis=0)
        e = np.abs(win - level)
        t_exp = (math.floor(t_f * fps + 1e-6) + 1) / fps
        tw = np.asarray(times[b:c])
        for j in range(n):
            ej = e[:, j]
            if not np.isfinite(ej).any() or np.nanmax(ej) < MIN_STEP_HZ:
                continue
            first = int(np.flatnonzero(ej >= 0.25 * np.nanmax(ej))[0])
            k = int(round((tw[first] - t_exp) * fps))
            out[j] = k if abs(k) > SKEW_DEADBAND else 0
        return out

    def _deskewed(self) -> tuple[np.ndarray, np.ndarray] | None:
        """The span's reports per frequency channel, each read at its own clock's offset:
        (values, measured) [n_reports, n_g + 1]; None until the latest clock's span is in."""
        sk = self._skews()
        self.skews = sk
        fps = self.features.fps
        tr = self.features.report_times(self.t_clear, self.f_nominal)
        if self._times[-1] < tr[-1] + max(0, int(sk.max())) / fps - STAMP_TOL:
            return None
        f = np.full((len(tr), len(sk)), np.nan)
        mf = np.zeros((len(tr), len(sk)), dtype=bool)
        for j, k in enumerate(sk):
            for i, t in enumerate(tr + k / fps):
                p = bisect.bisect_left(self._times, t - STAMP_TOL)
                if p < len(self._times) and abs(self._times[p] - t) <= STAMP_TOL:
                    f[i, j], mf[i, j] = self._rows[p][1][j], self._rows[p][3][j]
        return f, mf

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


# -- the captures a coordinator (or the offline chain) can run ------------------------------
CAPTURES = ("measured+extend+fill", "frames", "measured", "measured+extend",
            "measured+extend+fill+deskew")  #: the first is the coordinator's default
DEFAULT_CAPTURE = CAPTURES[0]
EXTEND_REPORTS = 12  #: ``extend``: a generator without a measured report in the span takes up
# to this many reports after it (0.2 s at 60 fps; a loss burst is 10 on average)


def capture_for(model, reference_bus: int, f_nominal: float, kind: str = DEFAULT_CAPTURE,
                window_s: float = 1.0) -> FeatureCapture:
    """The capture ``kind`` for ``model``'s features (one of CAPTURES, measured side by side by
    `tac validate impairments`, reports/impairments/): ``frames`` every value of the span's
    complete frames, repaired ones included (the capture before issue 27); ``measured`` each
    channel over its measured values only; ``+extend`` a generator with none in the span takes
    its measured reports after it (EXTEND_REPORTS at most, the decision waits for them);
    ``+fill`` the thin-data guard (a channel with no value at all takes the model's training
    mean, and the decision says so); ``+deskew`` each frequency channel read at its clock's
    offset, found from the fault's inception (not the default: it finds false offsets on some
    unskewed PMUs)."""
    if kind not in CAPTURES:
        raise ConfigError(f"capture {kind!r}: not one of {', '.join(CAPTURES)}")
    tie, gens = parse_feature_names(model.y0_names)
    fill = np.asarray(model.scaler.mean, float)[: len(tie) + len(gens)]
    return FeatureCapture(tie, gens, reference_bus, window_s, f_nominal,
                          measured=kind != "frames", fill=fill if "fill" in kind else None,
                          deskew="deskew" in kind,
                          extend=EXTEND_REPORTS if "extend" in kind else 0)


APPLIED_EVENT, CLEARED_EVENT = 0, 1  #: FaultEvent.KIND_APPLIED / KIND_CLEARED


def first_y0(capture: FeatureCapture, inputs) -> CapturedY0 | None:
    """Feed ``capture``, in order, what a coordinator gets: ``("event", kind, t)`` (a fault
    applied at its fault time, or cleared at its clearing time) and ``("frame", t, values,
    quality)`` (name -> value, name -> flag); the first y0 it completes, or None. The
    coordinator's capture, offline: `tac validate impairments` and a recorded bag's frames
    (tests/ros/test_closed_loop.py) go through it."""
    got = None
    for item in inputs:
        if item[0] == "event":
            _, kind, t = item
            r = capture.fault_applied(t) if kind == APPLIED_EVENT else capture.fault_cleared(t)
        else:
            _, t, values, quality = item
            r = capture.add_frame(t, values, quality)
        if r is not None and got is None:
            got = r
    return got
