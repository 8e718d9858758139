"""The supervisor, ROS-free: PMU samples in (one PmuBatch per plant step, or one PmuSample per
topic: any object with the message's fields), aligned frames out, each input that cannot be
taken dropped with its reason (tac.runtime.effects).

Two drivers, one object. In real time the node hands each message to :meth:`on_batch` /
:meth:`on_sample` at its arrival time and polls due frames on a timer (:meth:`poll`). Under
lockstep the node first turns each message into samples with :meth:`batch_samples` /
:meth:`sample_of` (the barrier counts every one), holds them until the plant's tick, then
:meth:`on_tick` pushes them in a fixed order at the tick's time and emits that tick's frames.
"""

from __future__ import annotations

from collections.abc import Mapping

from tac.pmu import PmuConfig
from tac.pmu import PmuSample as CoreSample
from tac.repair.supervisor import Frame, Supervisor
from tac.runtime import message_checks as checks
from tac.runtime import pmu_batch, topics
from tac.runtime.auth import KEY_PLANT, MessageVerifier, refusals
from tac.runtime.clock import clock_mismatch, stamp_s
from tac.runtime.effects import ClockMismatch, Dropped, Level, Log, Publish, Report

NOT_TAKEN = ("unknown", "malformed", "future", "duplicate")  #: Supervisor.push verdicts: dropped


class SupervisorApp:
    def __init__(self, sup: Supervisor, pmus: Mapping[str, PmuConfig], intake: str = "batch"
                 ) -> None:
        self.sup, self.pmus, self.intake = sup, dict(pmus), intake
        self.samples_in = 0  #: every sample that arrived, whatever became of it
        self.frames_sent = 0
        self.before_clock = 0  #: samples received before this node's first /clock
        self.batch_auth: MessageVerifier | None = None  #: the plant's key; None: insecure

    # -- intake: a message -> its samples (each malformed one dropped, said so) ---------------
    def batch_samples(self, msg, now: float | None = None, received: float | None = None
                      ) -> tuple[list[CoreSample], list]:
        """The batch's samples, or none (a broken layout; not signed by the plant, checked
        against the node's clock ``received``, or ``now``; ``now``, not under lockstep: a stamp
        on another time base, checked once: the plant stamps a batch and its samples on one
        clock); every entry dropped is said so."""
        self.samples_in += len(msg.pmu_ids)
        why = checks.pmu_batch(msg, now)
        if why is not None:
            return [], [Dropped(topics.PMU_BATCH, why)]
        at = now if received is None else received
        refused = refusals(self.batch_auth, KEY_PLANT, msg, at or 0.0, topics.PMU_BATCH)
        if refused is not None:
            return [], refused
        if now is not None:
            why = clock_mismatch(stamp_s(msg.header.stamp), now)
            if why is not None:
                return [], [ClockMismatch(topics.PMU_BATCH, why)]
        taken, why_not = pmu_batch.split(msg, self.pmus)
        return taken, [Dropped(topics.PMU_BATCH, why) for why in why_not]

    def sample_of(self, pmu: PmuConfig, msg, now: float | None = None
                  ) -> tuple[CoreSample | None, list]:
        """The core sample of a PmuSample on PMU ``pmu``'s topic, or None (dropped, said so):
        ids, lengths, values and stamp first; ``now`` (not under lockstep): its arrival time,
        against which the stamp's time base is checked."""
        self.samples_in += 1
        topic = topics.pmu(pmu.pmu_id)
        why = checks.pmu_sample(msg, pmu.pmu_id, pmu.bus, pmu.flows)
        if why is not None:
            return None, [Dropped(topic, why)]
        stamp = stamp_s(msg.header.stamp)
        if now is not None:
            why = clock_mismatch(stamp, now)
            if why is not None:
                return None, [ClockMismatch(topic, why)]
        return CoreSample(pmu_id=msg.header.frame_id, seq=msg.seq, bus=msg.bus, stamp=stamp,
                          frequency=msg.frequency_hz, rocof=msg.rocof_hz_s, vm=msg.voltage_pu,
                          va=msg.voltage_angle_rad, flow_ids=tuple(msg.flow_ids),
                          flows=list(msg.flow_mw), stat=msg.stat), []

    # -- real time -----------------------------------------------------------------------------
    def on_batch(self, msg, now: float) -> list:
        n = len(msg.pmu_ids)
        if now <= 0.0:
            return self._before_clock(n)
        samples, out = self.batch_samples(msg, now)
        for s in samples:
            out += self._push(s, now)
        return self._clock_came(now) + out

    def on_sample(self, pmu: PmuConfig, msg, now: float) -> list:
        if now <= 0.0:
            return self._before_clock(1)
        s, out = self.sample_of(pmu, msg, now)
        out = self._clock_came(now) + out
        return out if s is None else out + self._push(s, now)

    def _before_clock(self, n: int) -> list:
        """Before this node's first /clock (sim time reads 0 while the plant has stepped: a
        supervisor started into a running graph) samples are not taken, but counted and said
        once when the clock comes (not each reported as "ahead" of t = 0)."""
        self.samples_in += n
        self.before_clock += n
        return []

    def _clock_came(self, now: float) -> list:
        if not self.before_clock:
            return []
        n, self.before_clock = self.before_clock, 0
        return [Log(Level.OK, f"on the graph's clock from t={now:.3f}s: {n} PMU samples "
                              "received before it were not taken")]

    def _push(self, s: CoreSample, now: float) -> list:
        verdict = self.sup.push(s, now=now)
        if verdict in NOT_TAKEN:
            topic = topics.PMU_BATCH if self.intake == "batch" else topics.pmu(s.pmu_id)
            return [Dropped(topic, self.sup.last_reject or verdict)]
        return []

    def poll(self, now: float) -> list:
        """The frames due at ``now``."""
        frames: list[Frame] = self.sup.poll(now)
        self.frames_sent += len(frames)
        return [Publish(topics.FRAMES, f) for f in frames]

    # -- lockstep --------------------------------------------------------------------------------
    def on_tick(self, samples: list[CoreSample], t: float) -> list:
        """The samples held for a tick, pushed at its time in (stamp, PMU, seq) order (arrival
        order varies from run to run), then the frames due."""
        out: list = []
        for s in sorted(samples, key=lambda s: (s.stamp, s.pmu_id, s.seq)):
            out += self._push(s, t)
        return out + self.poll(t)

    def diagnostics(self) -> Report:
        return Report(Level.OK, "supervisor", {**self.sup.diagnostics(),
                                               "samples_in": self.samples_in})
