"""The role applications' records as ROS messages (tac_msgs): one function per record type,
what the nodes' effect sinks publish (tac_ros.effects.publish_as)."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from rosgraph_msgs.msg import Clock

from tac_msgs.msg import (
    CoordinationDecision,
    DcStatus,
    FaultEvent,
    PlantEnergy,
    PmuFrame,
    PmuSample,
    SwitchCommand,
)
from tac_ros.convert import stamp_of_ns, to_stamp

if TYPE_CHECKING:  # the records' types only (a node imports no other role's application)
    from tac.coordinate.app import Decision, SignedCommand
    from tac.repair.supervisor import Frame
    from tac.runtime.agent import Status
    from tac.runtime.plant import PlantEvent
    from tac.runtime.plant_app import SimClock


def clock_msg(c: SimClock) -> Clock:
    return Clock(clock=to_stamp(c.t))


def event_msg(ev: PlantEvent) -> FaultEvent:
    m = FaultEvent(event_id=ev.event_id, kind=ev.kind, bus=ev.bus,
                   fault_time_s=ev.fault.t_fault, clear_time_s=ev.fault.t_clear)
    m.header.stamp, m.header.frame_id = to_stamp(ev.t), "grid"
    return m


def sample_msg(s) -> PmuSample:
    m = PmuSample(seq=s.seq, bus=s.bus, frequency_hz=s.frequency, rocof_hz_s=s.rocof,
                  voltage_pu=s.vm, voltage_angle_rad=s.va, flow_ids=list(s.flow_ids),
                  flow_mw=[float(v) for v in s.flows], stat=s.stat)
    m.header.stamp, m.header.frame_id = to_stamp(max(s.stamp, 0.0)), s.pmu_id
    return m


def energy_msg(e) -> PlantEnergy:
    m = PlantEnergy(energy=e.energy, energy_t0=e.energy_t0, ratio=e.ratio, t0_s=e.t0)
    m.header.stamp, m.header.frame_id = to_stamp(e.t), "grid"
    return m


def frame_msg(f: Frame) -> PmuFrame:
    m = PmuFrame(frame_index=f.index, channel_names=list(f.channels),
                 values=[float(v) for v in f.values], quality=[int(q) for q in f.quality],
                 repair_count=f.repair_count,
                 worst_latency_s=0.0 if math.isnan(f.worst_latency) else f.worst_latency)
    m.header.stamp, m.header.frame_id = to_stamp(f.time), "supervisor"
    return m


def status_msg(s: Status) -> DcStatus:
    m = DcStatus(dc_id=s.dc_id, applied_q=s.applied_q, in_service=s.in_service,
                 decision_id=s.decision_id, command_latency_s=s.command_latency_s)
    m.header.stamp, m.header.frame_id = stamp_of_ns(s.stamp_ns), s.dc_id
    return m


def command_msg(c: SignedCommand) -> SwitchCommand:
    m = SwitchCommand(decision_id=c.decision_id, dc_id=c.dc_id, q=c.q, key_id=c.key_id,
                      signature=c.signature)
    m.header.stamp, m.header.frame_id = stamp_of_ns(c.stamp_ns), "coordinator"
    return m


def decision_msg(d: Decision) -> CoordinationDecision:
    m = CoordinationDecision(
        decision_id=d.decision_id, event_id=d.event_id, dc_ids=d.dc_ids, q=d.q,
        ta_chosen=d.ta_chosen, ta_all_off=d.ta_all_off, excluded_dc_ids=d.excluded_dc_ids,
        inference_time_s=d.inference_time_s, model_id=d.model_id,
        switch_delay_s=d.switch_delay_s, ta_candidates=d.ta_candidates,
        candidates=d.candidates, partial_channels=d.partial_channels, key_id=d.key_id,
        signature=d.signature)
    m.header.stamp, m.header.frame_id = stamp_of_ns(d.stamp_ns), "coordinator"
    return m
