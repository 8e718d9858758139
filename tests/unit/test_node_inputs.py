"""The checks at the nodes' boundary (tac.runtime.message_checks, ROS-free: plain objects stand in for the
messages), the lockstep tick bounds, and the plant loop after a failed step (the failure is
raised once, by take; the run up to it is still there)."""

from __future__ import annotations

import math
from types import SimpleNamespace as NS

import pytest

from tac.runtime import message_checks as validate


def _stamp(sec=5, nanosec=0):
    return NS(sec=sec, nanosec=nanosec)


def _sample(**kw):
    base = dict(header=NS(frame_id="pmu6", stamp=_stamp()), bus=6, flow_ids=["6-7"],
                flow_mw=[100.0], frequency_hz=60.0, rocof_hz_s=0.0, voltage_pu=1.0,
                voltage_angle_rad=0.1)
    return NS(**{**base, **kw})


@pytest.mark.parametrize(("kw", "why"), [
    ({}, None),
    ({"frequency_hz": math.nan}, None),  # a missing value, repaired downstream
    ({"flow_ids": []}, "1 flows for 0 flow ids"),
    ({"flow_ids": [], "flow_mw": []}, None),
    ({"header": NS(frame_id="pmu7", stamp=_stamp())}, "on the topic of PMU 'pmu6'"),
    ({"bus": 7}, "measures bus 6"),
    ({"flow_ids": ["6-7", "6-7"], "flow_mw": [1.0, 2.0]}, "given twice"),
    ({"flow_ids": ["1-2"]}, "not metered"),
    ({"voltage_pu": math.inf}, "not a measurement"),
    ({"flow_mw": [1e308]}, "not a measurement"),
    ({"header": NS(frame_id="pmu6", stamp=_stamp(-1))}, "negative stamp"),
    ({"header": NS(frame_id="pmu6", stamp=_stamp(1, 10**9))}, "not below 1e9"),
])
def test_pmu_sample(kw, why):
    got = validate.pmu_sample(_sample(**kw), "pmu6", 6, ("6-7",))
    assert (got is None) if why is None else (why in got), got


def _frame(**kw):
    base = dict(header=NS(stamp=_stamp(3)), channel_names=["f[1]", "p[6-7]"],
                values=[60.0, math.nan], quality=[0, 255])
    return NS(**{**base, **kw})


@pytest.mark.parametrize(("kw", "why"), [
    ({}, None),
    ({"values": [60.0]}, "1 values for 2 channels"),
    ({"quality": [0]}, "1 quality flags"),
    ({"channel_names": ["f[1]", "f[1]"]}, "given twice"),
    ({"quality": [0, 7]}, "unknown quality flags [7]"),
    ({"quality": [0, 3]}, "NaN with quality 3"),
    ({"values": [-math.inf, 1.0], "quality": [0, 0]}, "not a measurement"),
    ({"header": NS(stamp=_stamp(50))}, None),  # a lagging clock: within a minute
    ({"header": NS(stamp=_stamp(500))}, "ahead of this node's clock"),
    ({"header": NS(stamp=_stamp(1_800_000_000))}, None),  # wall time: stamp_ok's to report
])
def test_pmu_frame(kw, why):
    got = validate.pmu_frame(_frame(**kw), now=5.0)
    assert (got is None) if why is None else (why in got), got


def _event(**kw):
    base = dict(header=NS(stamp=_stamp(2)), kind=0, event_id=1, bus=8, fault_time_s=2.0,
                clear_time_s=2.05)
    return NS(**{**base, **kw})


@pytest.mark.parametrize(("kw", "why"), [
    ({}, None),
    ({"kind": 2}, "unknown FaultEvent kind 2"),
    ({"event_id": 0}, "event id 0"),
    ({"bus": 99}, "bus 99 is not"),
    ({"fault_time_s": math.nan}, "not a sim time"),
    ({"clear_time_s": -1.0}, "not a sim time"),
    ({"clear_time_s": 2.0}, "not after"),
    ({"fault_time_s": 400.0, "clear_time_s": 400.05}, "ahead of this node's clock"),
    ({"clear_time_s": 400.0}, None),  # an APPLIED event announces its clearing time
    ({"kind": 1, "clear_time_s": 400.0}, "ahead of this node's clock"),
])
def test_fault_event(kw, why):
    got = validate.fault_event(_event(**kw), now=2.1, buses=range(1, 11))
    assert (got is None) if why is None else (why in got), got


def test_fault_events_move_forward_and_a_clearing_answers_its_fault():
    ev = validate.FaultEvents()
    assert ev.check(1, 3) is None  # a clearing before any fault: the coordinator's own check
    assert ev.check(0, 1) is None
    ev.take(0, 1)
    assert "copy" in ev.check(0, 1) and "fault 2" in ev.check(1, 2)
    assert ev.check(1, 1) is None
    ev.take(1, 1)
    assert "cleared again" in ev.check(1, 1)
    assert "older" in ev.check(0, 0) and ev.check(0, 2) is None


def _status(**kw):
    base = dict(header=NS(stamp=_stamp(4)), dc_id="dc6", applied_q=1.0, decision_id=3,
                p_osc_pu=0.0, p_ref_pu=0.0, command_latency_s=0.0)
    return NS(**{**base, **kw})


@pytest.mark.parametrize(("kw", "why"), [
    ({}, None),
    ({"dc_id": "dc7"}, "on the topic of 'dc6'"),
    ({"dc_id": "dc99"}, "unknown dc_id"),
    ({"applied_q": math.nan}, "not 0 or 1"),
    ({"decision_id": 2**64 - 1}, "cannot be one"),
    ({"command_latency_s": math.inf}, "not finite"),
    ({"header": NS(stamp=_stamp(0, 0))}, None),  # sent before sim time started
])
def test_dc_status(kw, why):
    got = validate.dc_status(_status(**kw), "dc6", ("dc6", "dc7"), now=4.5)
    assert (got is None) if why is None else (why in got), got


def test_in_order_per_sender():
    order = validate.InOrder()
    order.take("dc6", 2.0, now=2.5)
    assert "out of order" in order.check("dc6", 1.0)
    assert order.check("dc6", 2.0) is None and order.check("dc6", 0.0) is None
    assert order.check("dc7", 1.0) is None
    order.take("dc6", 50.0, now=3.0)  # ahead of the clock: the mark stops at the clock
    assert order.check("dc6", 3.1) is None and "out of order" in order.check("dc6", 2.9)


@pytest.mark.parametrize(("kw", "why"), [
    ({}, None),
    ({"bus": 99}, "bus 99"),
    ({"duration_s": math.nan}, "duration_s=nan"),
    ({"at_time_s": -1.0}, "at_time_s=-1.0"),
    ({"at_time_s": 200.0}, "horizon"),
    ({"impedance_pu": math.inf}, "impedance_pu=inf"),
    ({"impedance_pu": 1e300}, "not a fault impedance"),
])
def test_fault_request(kw, why):
    req = NS(**{**dict(bus=8, duration_s=0.0, at_time_s=0.0, impedance_pu=0.0), **kw})
    got = validate.fault_request(req, range(1, 11), horizon_s=120.0)
    assert (got is None) if why is None else (why in got), got


def test_lockstep_ticks_beyond_sim_time_or_far_ahead_are_refused():
    from tac.runtime.lockstep import Ack, Tick, TickGate

    gate = TickGate()
    t0 = Tick(1.0, 10, 0, seq=30, run_id=7)
    assert gate.check(t0) is None
    gate.offer(t0)
    assert gate.take(True) == t0
    assert "not a sim time" in gate.check(Tick(1e10, 0, 0, seq=31, run_id=7))
    assert "more than 60 s after" in gate.check(Tick(100.0, 0, 0, seq=31, run_id=7))
    assert "after tick 30" in gate.check(Tick(5.0, 0, 0, seq=29, run_id=7))
    assert gate.check(Tick(1.0 + 1 / 30, 12, 0, seq=31, run_id=7)) is None
    assert "not a sim time" in Ack("supervisor", 3e9, 1, 7).problem()


def test_plant_loop_result_after_a_failed_step():
    """A failed step is raised by take (the node reports it); the result of the run up to it
    and the loop's close must not raise it again (the node writes its result then)."""
    from tac.errors import SimulationError
    from tac.runtime.plant import PlantLoop

    class Runner:
        t, step_s, steps = 0.0, 0.1, 0

        def step(self):
            self.steps += 1
            if self.steps > 1:
                raise SimulationError("diverged")
            self.t += self.step_s
            return NS(t=self.t)

        def set_q(self, dc, q):
            return False

        def result(self, t0=None):
            return {"S": 1.0, "t": self.t}

    loop = PlantLoop(Runner(), ahead=True)
    loop.take()  # step 1; step 2 starts in the worker and fails
    with pytest.raises(SimulationError):
        loop.take()
    assert loop.result() == {"S": 1.0, "t": pytest.approx(0.1)}
    loop.close()
