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
SKEW_DEADBAND = 1  #: deskew: an offset of this many reports or fewer is not corrected
SKEW_CONFIDENCE = 2.0  #: deskew: the best offset's evidence must be this many times the next
# best's (an offset with a tie, e.g. a jump lost to a dropped report, is not corrected)
MIN_STEP_PU = 2e-4  #: deskew: a voltage jump smaller than this (pu) is no evidence of a clock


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
                 extend: int = 0, stuck: bool = False,
                 proxies: dict[int, int] | None = None) -> None:
        self.flow_ch = [channel_flow(t) for t in tie_lines]
        self.gen_ch = [channel_freq(b) for b in gen_buses]
        self.ref_ch = channel_freq(reference_bus)
        #: deskew's evidence: the voltage magnitude of each frequency channel's bus (same PMU)
        self.vm_ch = [f"vm[{b}]" for b in [*gen_buses, reference_bus]]
        self.window_s = window_s
        self.f_nominal, self.features = f_nominal, features
        self.measured, self.deskew, self.extend = measured, deskew, extend
        self.stuck = stuck
        #: proxy: per frequency channel ([gens..., ref]) the channel of the nearest other PMU
        #: bus (:func:`frequency_proxies`), or None
        prox = proxies or {}
        self.proxy_ch = [channel_freq(prox[b]) if b in prox else None
                         for b in [*gen_buses, reference_bus]]
        self.stuck_channels: tuple[str, ...] = ()  #: stuck: the last capture's
        self.skews: np.ndarray | None = None  #: deskew: per frequency channel, reports
        self.fill = None if fill is None else np.asarray(fill, float)
        if self.fill is not None and self.fill.shape != (len(self.flow_ch) + len(self.gen_ch),):
            raise ConfigError(f"capture fill: {self.fill.shape[0]} values for "
                              f"{len(self.flow_ch) + len(self.gen_ch)} features")
        self._times: list[float] = []  # the frames kept, by stamp (bisect: any arrival order)
        # (flows, [f_gen..., f_ref], measured flows, measured f, measured vm): the values and
        # which of them were measured (quality OK or late accepted; all finite ones when no
        # quality is given); the buses' voltage magnitudes (NaN unless measured) for deskew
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
        vm = self._measured(values, quality, self.vm_ch) if self.deskew else None
        pf = self._measured(values, quality, self.proxy_ch) if any(self.proxy_ch) else None
        k = bisect.bisect_right(self._times, t)
        self._times.insert(k, t)
        self._rows.insert(k, (flows, f, mfl, mf, vm, pf))
        self._trim()
        return self._complete() if t >= self._ready - STAMP_TOL else None

    @staticmethod
    def _measured(values, quality, chans) -> np.ndarray:
        """The measured values of ``chans`` (NaN where not measured, or no such channel)."""
        return np.array([values.get(c, np.nan) if c is not None and (
            quality is None or quality.get(c, MISSING) in MEASURED) else np.nan
            for c in chans], float)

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
        if (self.measured or self.fill is not None or self.deskew or self.extend
                or self.stuck or any(self.proxy_ch)):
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
        else:
            f, mf = f.copy(), mf.copy()
        stuck = self._stuck_columns(mf) if self.stuck else np.zeros(mf.shape[1], bool)
        mf[:, stuck] = False  # a stuck PMU's values are no measurement
        self.stuck_channels = tuple(c for c, s in zip([*self.gen_ch, self.ref_ch], stuck,
                                                      strict=True) if s)
        proxied = self._proxied(f, mf, stuck)
        d = f[:, :-1] - f[:, -1:]  # per report, generator minus reference
        md = mf[:, :-1] & mf[:, -1:]  # both measured
        y0, part, unmeas, filled = [], [], [], []
        no_value = stuck[:-1] | (stuck[-1] & ~proxied[-1])  # stuck: not even repaired
        for xs, ms, chans, off in ((fl, mfl, self.flow_ch, 0),
                                   (d, md, self.gen_ch, len(self.flow_ch))):
            fin = np.isfinite(xs)
            if off:
                fin &= ~(no_value & ~proxied[:-1])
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
                got = self._extended(y, ms, f, mf, stuck)
                if got is None:
                    return None
            y0.append(y)
        y0 = np.concatenate(y0)
        # a generator read through a proxy (its own, or the reference's) was not measured
        for j, ch in enumerate(self.gen_ch):
            if (proxied[j] or proxied[-1]) and ch not in part:
                part.append(ch)
        return (y0, len(win), int(np.all(np.isfinite(f), axis=1).sum()), tuple(part),
                tuple(unmeas), tuple(filled))

    def _span_report_times(self) -> list[float]:
        return [float(t) for t in self.features.report_times(self.t_clear, self.f_nominal)]

    def _stuck_columns(self, mf) -> np.ndarray:
        """Frequency channels whose measured values from the fault's inception to the span's
        end are one value, bit for bit, over four reports or more: a PMU repeating its last
        report (a frozen data concentrator or device). A bus frequency that lives through a
        fault never repeats itself exactly."""
        lo = bisect.bisect_right(self._times, self.t_fault + STAMP_TOL)
        hi = bisect.bisect_right(self._times, self.span()[1] + STAMP_TOL)
        rows = self._rows[lo:hi]
        out = np.zeros(mf.shape[1], bool)
        if not rows:
            return out
        f = np.array([r[1] for r in rows])
        m = np.array([r[3] for r in rows])
        for j in range(f.shape[1]):
            v = f[m[:, j], j]
            out[j] = v.size >= 4 and bool(np.all(v == v[0]))
        return out

    def _proxied(self, f, mf, stuck) -> np.ndarray:
        """A frequency channel without any measured report in the span takes its proxy's
        measured reports at the same instants (the nearest other PMU bus: after clearing,
        buses one line apart swing together). ``f`` / ``mf`` are updated; returns which
        channels were."""
        out = np.zeros(mf.shape[1], bool)
        if not any(self.proxy_ch):
            return out
        times = self._span_report_times() if self.deskew else \
            [t for t in self._times if self.span()[0] + STAMP_TOL < t <= self.span()[1]
             + STAMP_TOL]
        need = [j for j in range(mf.shape[1]) if self.proxy_ch[j] and not mf[:, j].any()]
        if not need or len(times) != f.shape[0]:
            return out
        pf = np.full((len(times), mf.shape[1]), np.nan)
        for i, t in enumerate(times):
            p = bisect.bisect_left(self._times, t - STAMP_TOL)
            if p < len(self._times) and abs(self._times[p] - t) <= STAMP_TOL:
                pf[i] = self._rows[p][5]
        for j in need:
            col = pf[:, j]
            ok = np.isfinite(col)
            if ok.sum() >= 2 and not np.all(col[ok] == col[ok][0]):  # (a stuck proxy: no)
                f[ok, j], mf[ok, j] = col[ok], True
                out[j] = True
        return out

    def _extended(self, y, md, f, mf, stuck):
        """A generator whose span has no report measured with the reference's: its measured
        reports minus the reference's measured mean, from the span, else from up to
        ``extend`` reports after it (waited for: None until they are in). ``y`` is updated."""
        lo, hi = self.span()
        if stuck[-1]:
            return y  # a stuck reference: its reports after the span are stuck too
        need = [j for j in range(len(self.gen_ch)) if not md[:, j].any() and not stuck[j]]
        if not need:
            return y
        after = None
        for j in need:
            g = f[mf[:, j], j]
            r = f[mf[:, -1], -1]
            if g.size == 0 or r.size == 0:  # nothing in the span: the reports after it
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
        """Each frequency channel's clock offset, in reports, from its PMU's voltage magnitude.
        A fault's inception and its clearing are each one instant at every bus, and the
        network's voltages jump at them (algebraically, unlike the frequencies, whose response
        spreads out from the fault with the machines' inertia): a PMU whose two jumps show at
        stamps ``o`` reports off the fault's (the first report after each signal's time) has a
        clock off by ``o`` (a skewed PMU; C37.118's time quality says the same). Per channel
        and candidate offset the evidence is the smaller of the two jumps there (both must be
        there, so a lone dynamic step is no clock), on the report grid with dropped reports
        interpolated; an offset is corrected only if it beats every other by SKEW_CONFIDENCE
        and exceeds SKEW_DEADBAND (reports/impairments: no false offset on unskewed PMUs)."""
        fps = self.features.fps
        kf = math.floor(self.t_fault * fps + 1e-6) + 1  # the reports the jumps first show in
        kc = math.floor(self.t_clear * fps + 1e-6) + 1
        K = round(MAX_SKEW_S * fps)
        n = len(self.vm_ch)
        out = np.zeros(n, dtype=int)
        a = bisect.bisect_left(self._times, (kf - K - 4) / fps - STAMP_TOL)
        b = bisect.bisect_right(self._times, (kc + K + 4) / fps + STAMP_TOL)
        if b - a < 4:
            return out
        kt = np.round(np.asarray(self._times[a:b]) * fps).astype(int)
        vm = np.array([r[4] for r in self._rows[a:b]])
        newest = int(kt[-1])
        offs = np.arange(-K, min(K, newest - kc) + 1)  # the offsets whose jumps are in
        grid = np.arange(kf - K - 1, kc + K + 1)
        for j in range(n):
            m = np.isfinite(vm[:, j])
            if m.sum() < 4:
                continue
            v = np.interp(grid, kt[m], vm[m, j], left=np.nan, right=np.nan)
            jump = np.abs(np.diff(v))  # jump[i]: from report grid[i] to grid[i + 1]
            at_f, at_c = jump[kf + offs - grid[0] - 1], jump[kc + offs - grid[0] - 1]
            ev = np.fmin(at_f, at_c)
            if not np.isfinite(ev).any():
                continue
            ev = np.where(np.isfinite(ev), ev, -np.inf)
            i = int(np.argmax(ev))
            rest = np.delete(ev, i)
            if ev[i] < MIN_STEP_PU or (rest.size and ev[i] < SKEW_CONFIDENCE * rest.max()):
                continue
            o = int(offs[i])
            out[j] = o if abs(o) > SKEW_DEADBAND else 0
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
#: the steps a capture is made of (a kind is ``frames``, or steps joined by ``+``, in this order)
STEPS = ("measured", "stuck", "proxy", "extend", "fill", "deskew")
CAPTURES = ("measured+stuck+proxy+extend+fill+deskew", "frames", "measured", "measured+extend",
            "measured+extend+fill", "measured+extend+fill+deskew",
            "measured+stuck+extend+fill+deskew")  #: measured side by side; the first is the
# coordinator's default (reports/impairments)
DEFAULT_CAPTURE = CAPTURES[0]
EXTEND_REPORTS = 12  #: ``extend``: a generator without a measured report in the span takes up
# to this many reports after it (0.2 s at 60 fps; a loss burst is 10 on average)


def capture_steps(kind: str) -> tuple[str, ...]:
    """``kind``'s steps (``frames``: none); a clear error for an unknown or misordered one."""
    if kind == "frames":
        return ()
    steps = tuple(kind.split("+"))
    bad = [x for x in steps if x not in STEPS]
    if bad or not steps or steps[0] != "measured" or len(set(steps)) != len(steps) or \
            list(steps) != sorted(steps, key=STEPS.index):
        raise ConfigError(f"capture {kind!r}: 'frames', or 'measured' then any of "
                          f"{', '.join(STEPS[1:])} joined by '+', in that order"
                          + (f" (unknown: {', '.join(bad)})" if bad else ""))
    return steps


def frequency_proxies(case) -> dict[int, int]:
    """Per PMU bus, the nearest other PMU bus (fewest branches; the case's PMU order breaks a
    tie): the ``proxy`` step reads a frequency channel without any measured report in y02's
    span from there (reports/impairments: 0.6-2 mHz from the reference's own y02 terms)."""
    net = case.network
    adj: dict[int, set[int]] = {}
    for a, b in net["line_pairs"]:
        adj.setdefault(a, set()).add(b)
        adj.setdefault(b, set()).add(a)
    order = list(dict.fromkeys(p.bus for p in case.pmus))
    rank = {b: i for i, b in enumerate(order)}
    out = {}
    for b0 in order:
        seen, ring = {b0}, [b0]
        while ring and b0 not in out:
            nxt = sorted({v for u in ring for v in adj.get(u, ()) if v not in seen})
            seen.update(nxt)
            hit = [v for v in nxt if v in rank]
            if hit:
                out[b0] = min(hit, key=rank.__getitem__)
            ring = nxt
    return out


def capture_for(model, case, kind: str = DEFAULT_CAPTURE, window_s: float = 1.0) -> FeatureCapture:
    """The capture ``kind`` for ``model``'s features on ``case``'s PMUs (CAPTURES are measured
    side by side by `tac validate impairments`, reports/impairments/): ``frames`` every value
    of the span's complete frames, repaired ones included (the capture before issue 27);
    ``measured`` each channel over its measured values only; ``+stuck`` a frequency channel
    that repeats one value through the fault is no measurement; ``+proxy`` a frequency channel
    without a measured report in the span is read at the nearest other PMU bus; ``+extend`` a
    generator with none in the span takes its measured reports after it (EXTEND_REPORTS at
    most, the decision waits for them); ``+fill`` the thin-data guard (a channel with no value
    at all takes the model's training mean, and the decision says so); ``+deskew`` each
    frequency channel read at its PMU clock's offset, found from the voltage jumps at the
    fault's inception and clearing."""
    steps = capture_steps(kind)
    tie, gens = parse_feature_names(model.y0_names)
    fill = np.asarray(model.scaler.mean, float)[: len(tie) + len(gens)]
    return FeatureCapture(tie, gens, case.reference_bus, window_s, case.spec.f_nominal,
                          measured=bool(steps), fill=fill if "fill" in steps else None,
                          deskew="deskew" in steps,
                          extend=EXTEND_REPORTS if "extend" in steps else 0,
                          stuck="stuck" in steps,
                          proxies=frequency_proxies(case) if "proxy" in steps else None)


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
