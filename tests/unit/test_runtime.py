"""Online core: y0 capture on the protection signal, the DC roster, the agent's latency pipeline."""

from __future__ import annotations

import numpy as np
import pytest

from tac.latency import Latency
from tac.runtime import AgentCore, Command, DcRoster, FeatureCapture


def _frame(t, flow, f_gen, f_ref):
    return {"p[6-7]": flow, "p[4-16]": -flow, "f[10]": f_gen, "f[14]": f_ref}


def test_capture_averages_prefault_window_and_the_span_after_clearing():
    from tac.grid.features import FEATURES

    cap = FeatureCapture(["6-7", "4-16"], [10], reference_bus=14, window_s=0.5)
    for k in range(100):  # 0 .. 1.98 s at 50 fps; flow ramps so the window mean is checkable
        t = k * 0.02
        assert cap.add_frame(t, _frame(t, 100.0 + t, 60.0, 60.0)) is None
    cap.fault_applied(2.0)
    assert cap.add_frame(2.02, _frame(2.02, 0.0, 59.5, 59.9)) is None  # fault on: nothing yet
    cap.fault_cleared(2.05)
    assert cap.add_frame(2.04, _frame(2.04, 0.0, 59.4, 59.9)) is None  # before clearing
    lo, hi = FEATURES.span(2.05, 60.0)
    assert (lo, hi) == pytest.approx((2.05 + 1 / 30 + 1 / 60, 2.05 + 1 / 30 + 1 / 60 + 0.1))
    got, span = None, []
    for k in range(103, 115):  # 2.06 .. 2.28 s: the estimator windows of the first frames
        t = k * 0.02           # straddle clearing; those are left out
        f_gen = 60.0 + 0.01 * k
        got = cap.add_frame(t, _frame(t, 5.0, f_gen, 59.95))
        if lo + 1e-9 < t <= hi + 1e-9:
            span.append(f_gen - 59.95)
        if got is not None:
            break
        assert t < hi - 1e-9, t
    assert got is not None and got.frame_time == pytest.approx(2.2)
    window = [100.0 + k * 0.02 for k in range(100) if 1.5 <= k * 0.02 <= 2.0]
    assert got.y0[0] == pytest.approx(np.mean(window))
    assert got.y0[1] == pytest.approx(-np.mean(window))
    assert got.y0[2] == pytest.approx(np.mean(span)) and got.span_frames == len(span) == 5
    assert got.window_frames == len(window)
    assert cap.add_frame(2.3, _frame(2.3, 5.0, 60.1, 59.95)) is None  # only once


def test_capture_on_wall_time_stamps_takes_the_span_that_ends_on_a_report():
    """PMUs on GPS time stamp ~1.8e9 s: a report at the span's end is the trigger although the
    float64 sum of clearing time and span is off by rounding there (seen: no decision)."""
    from tac.grid.features import FEATURES

    t0 = 1797335958.508
    cap = FeatureCapture(["6-7"], [10], reference_bus=14, window_s=1.0)
    for k in range(5):
        cap.add_frame(t0 - 0.1 + k / 60, {"p[6-7]": 1.0, "f[10]": 60.0, "f[14]": 60.0})
    cap.fault_applied(t0)
    cap.fault_cleared(t0 + 0.05)
    stamps = FEATURES.report_times(t0 + 0.05, 60.0)
    got = [cap.add_frame(float(t), {"p[6-7]": 1.0, "f[10]": 60.2, "f[14]": 60.0}) for t in stamps]
    assert all(g is None for g in got[:-1]) and got[-1] is not None
    assert got[-1].span_frames == len(stamps) == 6 and got[-1].y0[1] == pytest.approx(0.2)


def test_capture_counts_pre_fault_frames_that_arrive_after_the_protection_signal():
    """The supervisor's frames lag the plant's fault event (its lag time, more under load): a
    frame stamped before the fault that arrives after it still belongs to y01's window (seen:
    no decision when the whole window arrived late)."""
    cap = FeatureCapture(["6-7"], [10], reference_bus=14, window_s=0.5)
    cap.fault_applied(2.0)  # before any frame of the window
    assert cap.add_frame(1.40, {"p[6-7]": 1e3, "f[10]": 60.0, "f[14]": 60.0}) is None  # before it
    for k in range(30):  # 1.42 .. 2.0 s, arriving now
        t = 1.42 + k * 0.02
        cap.add_frame(t, {"p[6-7]": 100.0 + t, "f[10]": 60.0, "f[14]": 60.0})
    window = [100.0 + 1.42 + k * 0.02 for k in range(30) if 1.5 <= 1.42 + k * 0.02 <= 2.0 + 1e-9]
    cap.add_frame(2.02, {"p[6-7]": 0.0, "f[10]": 59.5, "f[14]": 59.9})  # fault on: not in y01
    cap.fault_cleared(2.05)
    got = [cap.add_frame(k / 60, {"p[6-7]": 5.0, "f[10]": 60.2, "f[14]": 60.0})
           for k in range(124, 136)]
    (y,) = [g for g in got if g is not None]
    assert y.window_frames == len(window) and y.y0[0] == pytest.approx(np.mean(window))


def test_capture_leaves_incomplete_frames_out_and_says_why_when_none_is_complete():
    cap = FeatureCapture(["6-7"], [10], reference_bus=14, window_s=1.0)
    cap.add_frame(1.0, {"p[6-7]": 1.0, "f[10]": 60.0, "f[14]": 60.0})
    cap.fault_applied(2.0)
    cap.fault_cleared(2.05)
    assert cap.add_frame(2.15, {"p[6-7]": 1.0, "f[10]": float("nan"), "f[14]": 60.0}) is None
    got = cap.add_frame(2.2, {"p[6-7]": 1.0, "f[10]": 60.2, "f[14]": 60.0})  # the span's last
    assert got is not None and got.span_frames == 1 and got.y0[1] == pytest.approx(0.2)
    cap = FeatureCapture(["6-7"], [10], reference_bus=14, window_s=1.0)
    cap.add_frame(1.0, {"p[6-7]": 1.0, "f[10]": 60.0, "f[14]": 60.0})
    cap.fault_applied(2.0)
    cap.fault_cleared(2.05)
    assert cap.add_frame(2.15, {"p[6-7]": 1.0, "f[10]": float("nan"), "f[14]": 60.0}) is None
    assert cap.add_frame(2.3, {"p[6-7]": 1.0, "f[10]": 60.3, "f[14]": 60.0}) is None
    assert "no complete frame in y02's span" in cap.why_no_y0() and "f[10]" in cap.why_no_y0()


def _event_frames():
    """A fault at 2.0 s cleared at 2.05 s; frames at 60 fps from 0.5 s to 2.4 s (a ramp in the
    flows, a swing in the frequencies): the frames and the two signals, as (kind, t, values)."""
    frames = []
    for k in range(30, 145):
        t = k / 60
        frames.append(("frame", t, {"p[6-7]": 100.0 + 7 * t, "f[10]": 60.0 + 0.3 * np.sin(9 * t),
                                    "f[14]": 60.0 + 0.1 * np.cos(5 * t)}))
    return frames, ("applied", 2.0, None), ("cleared", 2.05, None)


def _capture_in(order):
    cap = FeatureCapture(["6-7"], [10], reference_bus=14, window_s=1.0)
    got = []
    for kind, t, values in order:
        if kind == "applied":
            cap.fault_applied(t)
        elif kind == "cleared":
            got.append(cap.fault_cleared(t))
        else:
            got.append(cap.add_frame(t, values))
    ys = [g for g in got if g is not None]
    assert len(ys) == 1, f"{len(ys)} captures"
    return ys[0]


def test_capture_decides_when_the_clearing_signal_comes_after_the_span():
    """A loaded machine: the plant's CLEARED event reaches the coordinator after the supervisor's
    frames of y02's span (seen under a 4x slowdown: no decision, '0 so far'). y0 is taken when
    the signal comes, the same y0 as in order."""
    frames, applied, cleared = _event_frames()
    in_order = [*[f for f in frames if f[1] <= 2.0], applied,
                *[f for f in frames if 2.0 < f[1] <= 2.05], cleared,
                *[f for f in frames if f[1] > 2.05]]
    late = [*[f for f in frames if f[1] <= 2.0], applied, *[f for f in frames if f[1] > 2.0],
            cleared]
    y_order, y_late = _capture_in(in_order), _capture_in(late)
    assert np.array_equal(y_order.y0, y_late.y0)
    assert y_late.span_frames == y_order.span_frames == 6
    assert y_late.frame_time == y_order.frame_time


def test_capture_gives_the_same_y0_in_any_arrival_order():
    """y0 is a function of the frames' stamps and values only, not of when the signals come
    among them: the APPLIED signal up to a second late, the CLEARED one anywhere after it (a
    replayed bag into a lone coordinator reproduces the live y0 exactly). The frames come in
    stamp order: one reliable writer, the supervisor, emits them so."""
    frames, applied, cleared = _event_frames()
    want = _capture_in([*[f for f in frames if f[1] <= 2.0], applied,
                        *[f for f in frames if 2.0 < f[1] <= 2.05], cleared,
                        *[f for f in frames if f[1] > 2.05]])
    rng = np.random.default_rng(7)
    for _ in range(50):
        order = list(frames)
        i = next(i for i, f in enumerate(order) if f[1] > 2.0 + rng.uniform(0, 1.0))
        order.insert(i, applied)
        j = rng.integers(i + 1, len(order) + 1)
        order.insert(j, cleared)
        got = _capture_in(order)
        assert np.array_equal(got.y0, want.y0), (got.y0, want.y0)


def test_roster_leaves_out_silent_and_out_of_service_dcs():
    r = DcRoster(["a", "b", "c"], timeout_s=1.0)
    r.heard("a", 10.0, True)
    r.heard("b", 10.0, False)
    assert not r.heard("zz", 10.0, True)
    assert r.available(10.5).tolist() == [True, False, False]
    assert r.available(11.5).tolist() == [False, False, False]
    assert r.excluded(10.5) == ["b", "c"]


def test_agent_applies_after_latency_and_drops_lost_commands():
    a = AgentCore("dc1", Latency.fixed(0.149))
    assert a.command(Command(1, 1.0, stamp=2.0), now=2.0)
    assert a.step(2.1) == [] and a.q == 0.0
    (applied,) = a.step(2.15)
    assert a.q == 1.0 and applied.latency == pytest.approx(0.149)
    lossy = AgentCore("dc2", Latency.fixed(0.0, loss=1.0))
    assert not lossy.command(Command(1, 1.0, 0.0), 0.0)
    assert lossy.lost == 1 and lossy.step(1.0) == []


def test_agent_out_of_service_forces_off_and_ignores_commands():
    a = AgentCore("dc1", Latency.fixed(0.0))
    a.command(Command(1, 1.0, 0.0), 0.0)
    a.step(0.0)
    a.set_in_service(False)
    assert a.q == 0.0
    assert not a.command(Command(2, 1.0, 1.0), 1.0)
    assert not AgentCore("x", Latency.fixed(0)).command(Command(1, 0.5, 0), 0)  # q must be 0/1


def test_roster_health_ok_warn_error_and_recovery():
    from tac.runtime.roster import ERROR, OK, WARN, health

    r = DcRoster(["a", "b", "c"], timeout_s=1.0)
    assert [h.level for h in health(r, 0.0)] == [WARN, WARN, WARN]  # not heard yet
    for d in "abc":
        r.heard(d, 1.0, in_service=d != "c", applied_q=1.0, decision_id=2)
    h = health(r, 1.5)
    assert [x.level for x in h] == [OK, OK, ERROR] and "q=1 (decision 2)" in h[0].message
    r.heard("a", 10.0, True)
    h = health(r, 10.0)
    assert h[1].level == ERROR and "silent since t=1.000s" in h[1].message  # lost (> 5 timeouts)
    h = health(r, 12.5)
    assert h[0].level == WARN and "silent since t=10.000s" in h[0].message
    r.heard("a", 12.6, True)
    assert health(r, 12.6)[0].level == OK  # back


def test_clock_mismatch_names_the_wrong_time_base():
    from tac.runtime.clock import clock_mismatch

    assert clock_mismatch(12.3, 12.5) is None and clock_mismatch(0.0, 1.7e9) is None
    why = clock_mismatch(12.3, 1.7e9)  # sim-time stamp, this node on wall time
    assert "use_sim_time true" in why and "wall time" in why
    assert "the sender runs on wall time" in clock_mismatch(1.7e9, 3.0)


def test_command_tracker_confirms_resends_and_flags_a_foreign_q():
    from tac.runtime.confirm import CommandTracker

    tr = CommandTracker(timeout_s=1.0, max_tries=3)
    tr.sent("a", 1, 1.0, t=2.0)
    tr.sent("b", 1, 0.0, t=2.0)
    assert tr.status("a", 0.0, 0, 2.1) is None  # still on its way (latency)
    assert tr.status("a", 1.0, 1, 2.2) is None and tr.commanded["a"].confirmed
    acts = tr.due(3.1)  # b never confirmed: resent (same decision)
    assert [(x.dc_id, x.resend, x.problem) for x in acts] == [("b", True, "")]
    act = tr.status("a", 0.0, 999, 3.5)  # someone else switched a off
    assert act.resend and "a applied q=0 (decision 999)" in act.problem
    assert "commanded q=1 (decision 1)" in act.problem
    assert tr.status("a", 0.0, 999, 3.6) is None  # said once
    tr.due(4.2)
    acts = {x.dc_id: x for x in tr.due(5.3)}
    assert acts["a"].resend  # a: its commanded q again
    assert not acts["b"].resend and "not confirmed after 3 sends" in acts["b"].problem
    assert tr.status("a", 1.0, 1, 5.4) is None and tr.commanded["a"].confirmed  # restored
    assert tr.due(9.0) == []  # b reported once
