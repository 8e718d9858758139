"""Every tac_msgs type survives a publish/subscribe round trip through DDS, field for field."""

from __future__ import annotations

import pytest

pytestmark = pytest.mark.ros


def _samples():
    from tac_msgs.msg import (
        CoordinationDecision,
        DcStatus,
        FaultEvent,
        LockstepAck,
        LockstepTick,
        PmuBatch,
        PmuFrame,
        PmuSample,
        SwitchCommand,
    )

    def stamp(m, frame="pmu_14"):
        m.header.stamp.sec, m.header.stamp.nanosec, m.header.frame_id = 12, 345_000_000, frame
        return m

    s = stamp(PmuSample(seq=7, bus=14, frequency_hz=59.98, rocof_hz_s=-0.02, voltage_pu=1.01,
                        voltage_angle_rad=-0.3, flow_ids=["6-7", "4-16"], flow_mw=[410.5, -22.0],
                        stat=PmuSample.STAT_SYNC_LOST))
    f = stamp(PmuFrame(frame_index=3, channel_names=["f[14]", "p[6-7]"], values=[60.0, 410.5],
                       quality=[PmuFrame.QUALITY_OK, PmuFrame.QUALITY_REPAIRED_MINIMAL_ERROR],
                       repair_count=1, worst_latency_s=0.04), "frame")
    e = stamp(FaultEvent(event_id=2, kind=FaultEvent.KIND_CLEARED, bus=157, fault_time_s=2.0,
                         clear_time_s=2.05), "grid")
    c = stamp(SwitchCommand(decision_id=9, dc_id="dc63", q=1.0, key_id="0123456789abcdef",
                            signature=bytes(range(64))), "coordinator")
    d = stamp(DcStatus(dc_id="dc63", applied_q=1.0, in_service=True, decision_id=9,
                       p_osc_pu=0.01, p_ref_pu=0.8, command_latency_s=0.149), "dc63")
    k = stamp(CoordinationDecision(decision_id=9, event_id=2, dc_ids=["dc63", "dc79"], q=[1.0, 0.0],
                                   ta_chosen=0.33, ta_all_off=1.24, ta_candidates=[1.24, 0.5, 0.33, 0.4],
                                   candidates=[0, 0, 1, 0, 0, 1, 1, 1], excluded_dc_ids=["dc140"],
                                   inference_time_s=0.0004, model_id="wecc179-v1",
                                   key_id="0123456789abcdef", signature=bytes(range(64, 128))),
              "coordinator")
    lt = stamp(LockstepTick(run_id=2**63 + 5, seq=61, t_s=2.0333333333333337, samples_total=1234,
                            events_total=2), "grid")
    la = stamp(LockstepAck(role=LockstepAck.ROLE_AGENT, dc_id="dc63", run_id=2**63 + 5, tick_seq=61,
                           t_s=2.0333333333333337, commands_received=1, applied_decision_id=1,
                           next_due_s=float("inf")), "agent:dc63")
    b = stamp(PmuBatch(pmu_ids=["pmu14", "pmu6"], stamp_sec=[12, 12],
                       stamp_nanosec=[345_000_000, 328_333_333], seq=[7, 2**63 + 1],
                       bus=[14, 6], frequency_hz=[59.98, 60.01], rocof_hz_s=[-0.02, 0.0],
                       voltage_pu=[1.01, 0.99], voltage_angle_rad=[-0.3, 0.1],
                       stat=[PmuSample.STAT_SYNC_LOST, 0], flow_count=[2, 0],
                       flow_ids=["6-7", "4-16"], flow_mw=[410.5, -22.0]), "grid")
    return [s, f, e, c, d, k, lt, la, b]


def _fields(msg) -> dict:
    out = {}
    for name in msg.get_fields_and_field_types():
        v = getattr(msg, name)
        out[name] = _fields(v) if hasattr(v, "get_fields_and_field_types") else (
            list(v) if not isinstance(v, str | int | float | bool) else v)
    return out


@pytest.mark.parametrize("index", range(9), ids=["PmuSample", "PmuFrame", "FaultEvent",
                                                  "SwitchCommand", "DcStatus", "CoordinationDecision",
                                                  "LockstepTick", "LockstepAck", "PmuBatch"])
def test_round_trip(ros, index):
    msg = _samples()[index]
    node = ros.node("roundtrip")
    got = []
    topic = f"/test/{type(msg).__name__}"
    node.create_subscription(type(msg), topic, got.append, 10)
    pub = node.create_publisher(type(msg), topic, 10)
    assert ros.spin_until(lambda: pub.get_subscription_count() > 0, 5.0)
    ros.spin_until(lambda: bool(got) or pub.publish(msg) or False, 5.0)
    assert got, f"no {type(msg).__name__} received"
    assert _fields(got[0]) == _fields(msg)
    assert got[0] is not msg


def test_services_exist():
    from tac_msgs.srv import InjectFault, SetInService

    assert InjectFault.Request(bus=157).bus == 157
    assert SetInService.Response(success=True).success
