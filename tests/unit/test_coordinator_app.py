"""The decision path without rclpy (tac.coordinate.app.CoordinatorApp): frames -> capture ->
decide -> signed commands -> confirmations, on the shipped Kundur model, driven in real time
and as lockstep drives it. Messages are plain objects with the message's fields."""

from __future__ import annotations

import math
from types import SimpleNamespace as NS

import numpy as np
import pytest

from tac.coordinate import Coordinator
from tac.coordinate.app import CoordinatorApp, Decision, SignedCommand
from tac.grid import load_case
from tac.latency import Latency, parse_config
from tac.learn import load_model
from tac.runtime import DcRoster
from tac.runtime.auth import CommandVerifier, Signer, verify_decision
from tac.runtime.capture import DEFAULT_CAPTURE, capture_for
from tac.runtime.effects import After, Dropped, Level, Log, Publish, Report, Reports
from tac.runtime.switch_delay import SwitchDelay
from tac_ros.workspace import repo_root

FPS = 60


def stamp(t: float) -> NS:
    ns = int(round(t * 1e9))
    return NS(sec=ns // 10**9, nanosec=ns % 10**9)


@pytest.fixture(scope="module")
def kundur():
    case = load_case("kundur")
    model = load_model(repo_root() / "models" / "kundur" / "default", case_hash=case.hash)
    return case, model, Coordinator(model, threads=1)


def make_app(kundur, *, lockstep=False, compute="0.0", signer=None, capture=DEFAULT_CAPTURE):
    case, model, coord = kundur
    return CoordinatorApp(
        coord, capture_for(model, case, capture),
        DcRoster(model.dc_ids, 5.0), set(case.network["buses"]),  # (heard at 0.4 s)
        signer=signer or Signer.generate(), compute_latency=parse_config(Latency, float(compute), source="test"),
        switch_delay=SwitchDelay.parse("measured"), lockstep=lockstep, case_id=case.case_id)


def status(dc, t, q=0.0, decision_id=0, in_service=True):
    return NS(dc_id=dc, applied_q=q, in_service=in_service, decision_id=decision_id,
              command_latency_s=0.0, p_osc_pu=0.0, p_ref_pu=0.0, header=NS(stamp=stamp(t)))


def frame(app, t):
    names = app.capture.channels
    values = [100.0 + 5 * t for _ in app.capture.flow_ch]
    values += [60.0 + 0.02 * math.sin(7 * t + i) for i in range(len(names) - len(values))]
    return NS(channel_names=names, values=values, quality=[0] * len(names),
              header=NS(stamp=stamp(t)))


def event(kind, t_fault=2.0, t_clear=2.05, event_id=1, bus=8, at=None):
    return NS(kind=kind, event_id=event_id, bus=bus, fault_time_s=t_fault,
              clear_time_s=t_clear, header=NS(stamp=stamp(at if at is not None else
                                                         (t_fault if kind == 0 else t_clear))))


def publishes(effects, kind):
    return [e.record for e in effects if isinstance(e, Publish) and isinstance(e.record, kind)]


def run_event(app, *, span_late_by=0.0):
    """Every DC heard, frames at 60 fps from 0.5 s, a fault at 2.0 s cleared at 2.05 s; the
    span's frames handled ``span_late_by`` s late. All effects, in order."""
    out = []
    for dc in app.dc_ids:
        out += app.on_status(dc, status(dc, 0.4), 0.4)
    k = int(0.5 * FPS)
    while k / FPS <= 2.0 + 1e-9:
        out += app.on_frame(frame(app, k / FPS), k / FPS)
        k += 1
    out += app.on_event(event(0), 2.0)
    out += app.on_event(event(1), 2.05)
    while k / FPS <= 2.4 and not publishes(out, Decision):
        t = k / FPS
        out += app.on_frame(frame(app, t), t + span_late_by)
        k += 1
    return out


def test_a_fault_gets_signed_commands_then_the_decision(kundur):
    signer = Signer.generate()
    app = make_app(kundur, signer=signer)
    out = run_event(app)
    cmds, (dec,) = publishes(out, SignedCommand), publishes(out, Decision)
    assert [c.dc_id for c in cmds] == app.dc_ids and len(cmds) == len(app.dc_ids)
    # the commands first (the critical path), the decision last
    kinds = [type(e.record) for e in out if isinstance(e, Publish)]
    assert kinds == [SignedCommand] * len(cmds) + [Decision]
    assert dec.decision_id == 1 and dec.event_id == 1 and dec.excluded_dc_ids == []
    assert [c.q for c in cmds] == dec.q and set(dec.q) <= {0.0, 1.0}
    assert math.isfinite(dec.ta_chosen) and dec.ta_chosen <= dec.ta_all_off + 1e-12
    verifier = CommandVerifier(signer.public_key, window_s=2.0)
    for c in cmds:
        assert verifier.check(c.dc_id, c.decision_id, c.q, c.stamp_ns, c.key_id, c.signature,
                              c.stamp_ns) is None
    assert verify_decision(signer.public_key, dec.key_id, dec.signature, dec.decision_id,
                           dec.event_id, dec.dc_ids, dec.q, dec.stamp_ns) is None
    assert not [e for e in out if isinstance(e, Log) and e.level >= Level.WARN]


def test_the_same_y0_whatever_the_order_of_clearing_and_frames(kundur):
    """The CLEARED event handled after the span's frames (a starved coordinator): the same
    decision, with the same estimated Total Action."""
    a, b = make_app(kundur), make_app(kundur)
    (d_order,) = publishes(run_event(a), Decision)
    out = []
    for dc in b.dc_ids:
        out += b.on_status(dc, status(dc, 0.4), 0.4)
    ks = range(int(0.5 * FPS), int(2.4 * FPS) + 1)
    for k in ks:
        if k / FPS <= 2.0 + 1e-9:
            out += b.on_frame(frame(b, k / FPS), k / FPS)
    out += b.on_event(event(0), 2.0)
    for k in ks:
        if k / FPS > 2.0 + 1e-9:
            out += b.on_frame(frame(b, k / FPS), 2.4)
    assert not publishes(out, Decision)
    out += b.on_event(event(1), 2.4)
    (d_late,) = publishes(out, Decision)
    assert d_late.q == d_order.q and d_late.ta_chosen == d_order.ta_chosen


def test_no_frames_by_the_deadline_is_an_error_and_the_decision_comes_late(kundur):
    app = make_app(kundur)
    out = []
    for dc in app.dc_ids:
        out += app.on_status(dc, status(dc, 0.4), 0.4)
    for k in range(int(0.5 * FPS), int(2.0 * FPS) + 1):
        out += app.on_frame(frame(app, k / FPS), k / FPS)
    out += app.on_event(event(0), 2.0)
    cleared = app.on_event(event(1), 2.05)
    (deadline,) = [e for e in cleared if isinstance(e, After)]
    assert deadline.delay_s == 1.0
    said = deadline.then(3.05)
    assert any(isinstance(e, Log) and e.level == Level.ERROR and "no decision 1 s after "
               "clearing" in e.text and "taken when they come" in e.text for e in said)
    assert any(isinstance(e, Report) and e.level == Level.ERROR for e in said)
    late = []
    for k in range(int(2.0 * FPS) + 1, int(2.4 * FPS) + 1):  # the frames come at 3.5 s
        late += app.on_frame(frame(app, k / FPS), 3.5)
    assert len(publishes(late, Decision)) == 1
    warn = [e for e in late if isinstance(e, Log) and e.level == Level.WARN]
    assert warn and "taken late: 1.450 s after clearing" in warn[0].text
    assert deadline.then(3.6) == []  # decided: the deadline says nothing


def test_a_silent_or_out_of_service_dc_is_left_out(kundur):
    app = make_app(kundur)
    out = []
    first, *rest = app.dc_ids
    out += app.on_status(first, status(first, 0.4, in_service=False), 0.4)
    for dc in rest:
        out += app.on_status(dc, status(dc, 0.4), 0.4)
    k = int(0.5 * FPS)
    while k / FPS <= 2.0 + 1e-9:
        out += app.on_frame(frame(app, k / FPS), k / FPS)
        k += 1
    out += app.on_event(event(0), 2.0) + app.on_event(event(1), 2.05)
    while not publishes(out, Decision):
        out += app.on_frame(frame(app, k / FPS), k / FPS)
        k += 1
    (dec,) = publishes(out, Decision)
    assert dec.excluded_dc_ids == [first]
    assert dict(zip(dec.dc_ids, dec.q, strict=True))[first] == 0.0


def test_an_unconfirmed_command_is_resent_in_real_time_not_under_lockstep(kundur):
    for lockstep in (False, True):
        app = make_app(kundur, lockstep=lockstep)
        cmds = publishes(run_event(app), SignedCommand)
        due = app.health(2.15 + 1.05)  # no DC confirmed within the tracker's 1 s
        resent = publishes(due, SignedCommand)
        if lockstep:
            assert resent == []
        else:
            assert [c.dc_id for c in resent] == [c.dc_id for c in cmds]
            assert all(c.decision_id == 1 and c.stamp_ns > cmds[0].stamp_ns for c in resent)
        assert isinstance(due[-1], Reports) and len(due[-1].statuses) == len(app.dc_ids)


def test_a_confirming_status_stops_the_resends(kundur):
    app = make_app(kundur)
    cmds = publishes(run_event(app), SignedCommand)
    for c in cmds:
        app.on_status(c.dc_id, status(c.dc_id, 2.2, q=c.q, decision_id=1), 2.2)
    assert publishes(app.health(3.5), SignedCommand) == []


def test_compute_latency_a_timer_in_real_time_a_later_stamp_under_lockstep(kundur):
    rt = make_app(kundur, compute="0.2")
    out = run_event(rt)
    assert publishes(out, Decision) == []
    (timer,) = [e for e in out if isinstance(e, After) and e.delay_s == pytest.approx(0.2)]
    sent = timer.then(2.35)
    assert {c.stamp_ns for c in publishes(sent, SignedCommand)} == {2_350_000_000}
    ls = make_app(kundur, compute="0.2", lockstep=True)
    out = run_event(ls)
    (dec,) = publishes(out, Decision)
    t_decided = dec.stamp_ns * 1e-9 - 0.2
    assert 2.05 < t_decided < 2.4 and not [e for e in out if isinstance(e, After)
                                            and e.delay_s == pytest.approx(0.2)]


@pytest.mark.parametrize(("msg", "reason"), [
    (lambda app: NS(**{**vars(frame(app, 1.0)), "values": [1.0]}), "values for"),
    (lambda app: NS(**{**vars(frame(app, 1.0)), "values": [np.inf] * len(app.capture.channels)}),
     "inf"),
])
def test_a_malformed_frame_is_dropped_with_its_reason(kundur, msg, reason):
    app = make_app(kundur)
    (e,) = app.on_frame(msg(app), 1.0)
    assert isinstance(e, Dropped) and e.topic == "supervisor/frames" and reason in e.reason


def test_a_clearing_without_its_fault_and_a_replayed_event_are_dropped(kundur):
    app = make_app(kundur)
    (e,) = app.on_event(event(1), 2.05)
    assert isinstance(e, Dropped) and "clearing without a fault applied" in e.reason
    app.on_event(event(0), 2.0)
    (e,) = app.on_event(event(0), 2.01)
    assert isinstance(e, Dropped) and e.topic == "grid/events"


def test_a_decision_on_partial_y0_says_so_and_names_the_channels(kundur):
    """A generator-bus PMU dead for the whole event (its frequency MISSING in every frame): the
    default capture decides with the model's training mean for it (the thin-data guard), WARN
    in the log and on /diagnostics naming the channel, and the record carries it; the capture
    of every value (frames) never completes: no decision."""
    dead = None

    def frame_dead(app, t):
        nonlocal dead
        f = frame(app, t)
        dead = dead or next(c for c in f.channel_names if c.startswith("f[")
                            and c != app.capture.ref_ch)
        k = f.channel_names.index(dead)
        f.values[k], f.quality[k] = math.nan, 255  # QUALITY_MISSING
        return f
    for capture, decides in ((DEFAULT_CAPTURE, True), ("frames", False)):
        app = make_app(kundur, capture=capture)
        out = []
        for dc in app.dc_ids:
            out += app.on_status(dc, status(dc, 0.4), 0.4)
        for k in range(int(0.5 * FPS), int(2.6 * FPS)):
            t = k / FPS
            if abs(t - 2.0) < 0.5 / FPS:
                out += app.on_frame(frame_dead(app, t), t)
                out += app.on_event(event(0), 2.0)
                continue
            if abs(t - 2.05) < 0.5 / FPS:  # the clearing, on a frame's stamp
                out += app.on_event(event(1), 2.05)
            out += app.on_frame(frame_dead(app, t), t)
        decisions = publishes(out, Decision)
        assert bool(decisions) is decides, capture
        if not decides:
            continue
        (dec,) = decisions
        assert dead in dec.partial_channels
        warn = [e for e in out if isinstance(e, Report) and e.level == Level.WARN]
        assert warn and "partial y0" in warn[0].text and dead in warn[0].text
        assert dead in warn[0].values["filled"]
        assert any(isinstance(e, Log) and e.level == Level.WARN and dead in e.text for e in out)


def test_unsigned_or_foreign_statuses_events_and_frames_change_nothing(kundur):
    """With the senders' keys (tac.runtime.auth), what is not theirs is refused: the roster,
    the capture and the decision stay as the genuine messages left them."""
    from tac.runtime.auth import DC_STATUS, FAULT_EVENT, PMU_FRAME, MessageVerifier
    from tac.runtime.effects import Refused

    app = make_app(kundur)
    agents = {dc: Signer.generate() for dc in app.dc_ids}
    plant, sup = Signer.generate(), Signer.generate()
    app.status_auth = MessageVerifier(DC_STATUS, {d: s.public_key for d, s in agents.items()})
    app.event_auth = MessageVerifier(FAULT_EVENT, {"plant": plant.public_key})
    app.frame_auth = MessageVerifier(PMU_FRAME, {"supervisor": sup.public_key})
    dc = app.dc_ids[0]
    forged = status(dc, 0.4, in_service=False)
    forged.header.frame_id, forged.dc_id, forged.key_id, forged.signature = dc, dc, "", b""
    out = app.on_status(dc, forged, 0.4)
    assert [type(e) for e in out] == [Refused] and "unsigned" in out[0].reason
    assert app.roster.state[dc].last_heard is None  # not heard: the forged status is nothing
    ev = event(1)
    ev.header.frame_id, ev.key_id, ev.signature = "grid", agents[dc].key_id, bytes(64)
    out = app.on_event(ev, 2.05)
    assert [type(e) for e in out] == [Refused] and "wrong key id" in out[0].reason
    f = frame(app, 1.0)
    f.header.frame_id, f.frame_index, f.repair_count, f.worst_latency_s = "supervisor", 1, 0, 0.0
    f.key_id, f.signature = sup.key_id, bytes(64)
    out = app.on_frame(f, 1.0)
    assert [type(e) for e in out] == [Refused] and "bad signature" in out[0].reason
    assert app.capture.why_no_y0() and app.decisions_sent == 0
