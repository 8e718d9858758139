"""The C37 nodes' role applications, ROS-free (tac.runtime.effects; the nodes in tac_c37 wire
them to rclpy and to the TCP server / client of tac.c37.tcp).

:class:`ServeApp` (``c37_server``): a PmuBatch in (any object with the message's fields), its
layout checked, the plant's signature checked (tac.runtime.auth), its samples encoded: the
concentrated stream's frames and each PMU's own, to send, and the drops and refusals to say.
:class:`ReadApp` (``c37_client``): a stream's CFG checked against the mapping, its data frames
turned into the case's PMU samples, its malformed frames counted and reported at most once per
kind every :data:`REPORT_EVERY_S` (a flood of bad frames is not a log flood).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

from tac.c37 import frames as fr
from tac.c37.mapping import StreamMap
from tac.c37.stream import Decoder, Encoder
from tac.errors import ConfigError
from tac.runtime import message_checks as checks
from tac.runtime import pmu_batch, topics
from tac.runtime.auth import KEY_PLANT, MessageVerifier, refusals
from tac.runtime.clock import stamp_s
from tac.runtime.effects import Dropped, Level, Log, Report

REPORT_EVERY_S = 5.0  #: wall s: a kind of malformed frame is reported at most this often


def checked_map(smap: StreamMap, pmus: Mapping, source: str) -> StreamMap:
    """The map, its PMUs checked against the case's (id, bus, flows): a clear error naming the
    file and the PMU otherwise."""
    for ch in smap.pmus:
        c = pmus.get(ch.pmu_id)
        if c is None:
            raise ConfigError(f"{source}: PMU {ch.pmu_id!r} is not a PMU of the case "
                              f"({sorted(pmus)[:8]} ...)")
        if ch.bus != c.bus:
            raise ConfigError(f"{source}: PMU {ch.pmu_id} bus {ch.bus}, the case has {c.bus}")
        extra = [f for f in ch.flows if f not in c.flows]
        if extra:
            raise ConfigError(f"{source}: PMU {ch.pmu_id} flows {extra} are not metered there "
                              f"(it meters {c.flows})")
    return smap


@dataclass
class Served:
    """What one batch gives the servers: the concentrated stream's frames, each PMU's own."""

    concentrated: list[bytes] = field(default_factory=list)
    per_pmu: list[tuple[str, object]] = field(default_factory=list)  # (pmu id, its sample)


class ServeApp:
    def __init__(self, pmus: Mapping, enc: Encoder, verifier: MessageVerifier | None) -> None:
        self.pmus, self.enc, self.verifier = dict(pmus), enc, verifier
        self.batches = self.samples = self.frames = 0

    def on_batch(self, msg, now: float) -> tuple[Served, list]:
        """(what to send, effects): a malformed batch or entry dropped, a batch not the plant's
        refused; the rest encoded."""
        out = Served()
        why = checks.pmu_batch(msg, now)
        if why is not None:
            return out, [Dropped(topics.PMU_BATCH, why)]
        refused = refusals(self.verifier, KEY_PLANT, msg, now, topics.PMU_BATCH)
        if refused is not None:
            return out, refused
        self.batches += 1
        taken, why_not = pmu_batch.split(msg, self.pmus)
        fx = [Dropped(topics.PMU_BATCH, why) for why in why_not]
        self.samples += len(taken)
        out.concentrated = list(self.enc.concentrate(taken, stamp_s(msg.header.stamp)))
        self.frames += len(out.concentrated)
        out.per_pmu = [(s.pmu_id, s) for s in taken]
        return out, fx

    def single(self, sample) -> bytes | None:
        """A PMU's own data frame of ``sample`` (its stream's CFG), or None."""
        return self.enc.single(sample)


@dataclass
class _Held:
    reported_at: float
    count: int = 0


class ReadApp:
    def __init__(self, smap: StreamMap, dec: Decoder, where: str) -> None:
        self.map, self.dec, self.where = smap, dec, where
        self.batches = self.samples = 0
        self.malformed: dict[str, int] = {}
        self._held: dict[str, _Held] = {}

    def on_config(self, cfg: fr.ConfigFrame) -> list:
        """A CFG from the server: said; ID codes the mapping lacks (WARN) and mapped channels
        the stream lacks (ERROR) named."""
        problems, unmapped = self.dec.check_config(cfg)
        out: list = [Log(Level.OK, f"{self.where}: CFG-2 of ID code {cfg.idcode}, "
                                   f"{len(cfg.stations)} PMUs at {cfg.fps:g} fps")]
        if unmapped:
            text = f"{self.where}: ID codes not in the mapping, skipped: {unmapped[:8]}"
            out += [Log(Level.WARN, text), Report(Level.WARN, text, {"unmapped": len(unmapped)})]
        if problems:
            text = f"{self.where}: the stream lacks mapped channels: {'; '.join(problems[:4])}"
            out += [Log(Level.ERROR, text),
                    Report(Level.ERROR, text, {"problems": len(problems)})]
        return out

    def on_data(self, frame: fr.DataFrame, cfg: fr.ConfigFrame) -> list:
        """The case's PMU samples of a data frame (absent and unmapped blocks left out)."""
        samples = self.dec.samples(frame, cfg)
        if samples:
            self.batches += 1
            self.samples += len(samples)
        return samples

    def on_error(self, e: fr.C37Error, now: float) -> list:
        """A malformed frame (bad CRC, sync, truncated, a CFG that changed, a data rate not the
        case's): counted; a drop on /diagnostics with its reason, each kind at most once every
        REPORT_EVERY_S (``now``: wall s), the next report saying how many were held."""
        self.malformed[e.kind] = self.malformed.get(e.kind, 0) + 1
        h = self._held.get(e.kind)
        if h is not None and now - h.reported_at < REPORT_EVERY_S:
            h.count += 1
            return []
        held = h.count if h is not None else 0
        self._held[e.kind] = _Held(now)
        reason = f"{e.kind}: {e}" + (f" ({held} more since the last report)" if held else "")
        return [Dropped(self.where, reason)]

    def values(self) -> dict:
        return {"batches": self.batches, "samples": self.samples,
                "malformed_total": sum(self.malformed.values()),
                **{f"malformed.{k}": n for k, n in sorted(self.malformed.items())}}
