"""A TAC PMU sample <-> a C37.118.2 data block, and the stream map that ties them.

A :class:`StreamMap` names, per PMU of the case, its ID code, station name, the voltage phasor
channel and one analog channel per metered line flow (MW). The server builds one from the case's
PMU placement (:meth:`StreamMap.for_pmus`); the client reads one from a mapping file (YAML, the
same model) to tie a foreign stream's ID codes and channel names to the case's PMU ids.

Per PMU block: one phasor (positive-sequence voltage: ``vm * v_base_v``, angle rad), FREQ (Hz),
DFREQ (= the sample's ROCOF, Hz/s), one analog per flow (MW), no digital words.

STAT (out): TAC's bits are the standard's (PmuSample.STAT_*: 15 data error, 14 PMU error, 13 PMU
not in sync, 12 sorted by arrival) and are copied; bit 9 (data modified) is set when a value had
to be clipped to the 16-bit integer range; bits 8-6 (PMU time quality) are ``time_quality``, or
7 (> 10 ms / unknown) when the PMU has lost sync; a one-PMU frame's FRACSEC time quality is 0xF
(fault) when its PMU has lost sync. A PDC's concentrated frame marks a PMU absent from a slot
with bits 15-14 = 10 and every value missing.

STAT (in): the whole STAT word is the sample's stat (the supervisor reads bits 15-14, the data
error); PMU sync is lost (STAT_SYNC_LOST) when bit 13 is set, when the PMU time quality is 7, or
when the frame's FRACSEC time quality is 0xF. A block marked absent with every value missing is
no sample.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from tac.c37 import frames as fr
from tac.config import read_yaml
from tac.latency import parse_config
from tac.pmu import STAT_SYNC_LOST, PmuConfig, PmuSample

NumberFormat = Literal["float", "int16"]

PHASOR_NAME = "V1"  #: the positive-sequence voltage phasor's channel name in TAC's CFG


def flow_channel(flow_id: str) -> str:
    return f"P {flow_id}"[:16]


class PmuChannels(BaseModel):
    """One PMU of the case in a C37 stream."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    pmu_id: str = Field(min_length=1, description="the case's PMU id (pmu<bus>)")
    bus: int = Field(description="the bus it measures (PmuSample.bus)")
    idcode: int = Field(ge=1, le=65534, description="its C37.118 ID code in the stream")
    station: str = Field("", max_length=16, description="STN; empty: the PMU id")
    phasor: str = Field(PHASOR_NAME, description="channel name of the voltage phasor")
    flows: dict[str, str] = Field(default_factory=dict, description="line id -> analog channel "
                                  "name (MW); the lines this PMU meters")
    v_base_v: float = Field(1.0, gt=0, description="phasor magnitude per pu (1: the stream "
                            "carries pu; a real PMU's volts: kV_LL * 1000 / sqrt(3))")

    @property
    def station_name(self) -> str:
        return self.station or self.pmu_id[:16]


class StreamMap(BaseModel):
    """Every PMU of a stream, in block order (a concentrated stream's order)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    format: NumberFormat = Field("float", description="number format of phasors, FREQ/DFREQ and "
                                 "analogs: float, or int16 (16-bit integers with CFG scales)")
    freq_format: NumberFormat | None = Field(None, description="FREQ/DFREQ's own format; None: "
                                             "``format``")
    polar: bool = True
    fnom: Literal[50.0, 60.0] = 60.0
    pdc_idcode: int = Field(65000, ge=1, le=65534, description="ID code of the concentrated stream")
    time_quality: int = Field(0, ge=0, le=7, description="STAT bits 8-6 of a PMU in sync "
                              "(0: not used; 1: < 100 ns ... 6: < 10 ms)")
    v_max_pu: float = Field(2.0, gt=0, description="int16: the largest phasor magnitude, pu")
    flow_max_mw: float = Field(5000.0, gt=0, description="int16: the largest |flow|, MW")
    pmus: list[PmuChannels]

    @model_validator(mode="after")
    def _unique(self) -> StreamMap:
        for what, vals in (("pmu_id", [p.pmu_id for p in self.pmus]),
                           ("idcode", [p.idcode for p in self.pmus])):
            dup = sorted({str(v) for v in vals if vals.count(v) > 1})
            if dup:
                raise ValueError(f"{what} given twice: {dup}")
        if self.pdc_idcode in {p.idcode for p in self.pmus}:
            raise ValueError(f"pdc_idcode {self.pdc_idcode} is also a PMU's ID code")
        return self

    @classmethod
    def for_pmus(cls, pmus: Sequence[PmuConfig], **opts) -> StreamMap:
        """The map of a case's PMUs: ID code = bus number (or 1, 2, ... if a bus is out of the
        16-bit range or given twice)."""
        buses = [c.bus for c in pmus]
        use_bus = all(1 <= b <= 65534 for b in buses) and len(set(buses)) == len(buses) and \
            opts.get("pdc_idcode", 65000) not in buses
        return cls(pmus=[PmuChannels(pmu_id=c.pmu_id, bus=c.bus,
                                     idcode=c.bus if use_bus else i + 1,
                                     flows={f: flow_channel(f) for f in c.flows})
                         for i, c in enumerate(pmus)], **opts)

    @classmethod
    def load(cls, path: str | Path) -> StreamMap:
        return parse_config(cls, read_yaml(Path(path)), str(path))

    def by_id(self) -> dict[str, PmuChannels]:
        return {p.pmu_id: p for p in self.pmus}

    # -- the CFG ----------------------------------------------------------------------------
    def format_word(self) -> int:
        f = fr.FMT_POLAR if self.polar else 0
        if self.format == "float":
            f |= fr.FMT_PHASOR_FLOAT | fr.FMT_ANALOG_FLOAT
        if (self.freq_format or self.format) == "float":
            f |= fr.FMT_FREQ_FLOAT
        return f

    def station(self, ch: PmuChannels, cfgcnt: int = 0) -> fr.StationConfig:
        ph_scale = max(1, math.ceil(self.v_max_pu * ch.v_base_v / 65535 * 1e5))
        an_scale = min(0x7FFFFF, max(1, math.ceil(self.flow_max_mw / 32767 * 1e5)))
        return fr.StationConfig(
            name=ch.station_name, idcode=ch.idcode, format=self.format_word(),
            phasor_names=[ch.phasor], analog_names=list(ch.flows.values()),
            phunit=[ph_scale], anunit=[(1 << 24) | an_scale for _ in ch.flows],
            fnom=self.fnom, cfgcnt=cfgcnt)

    def config(self, fps: int, pmu_ids: Sequence[str] | None = None, idcode: int | None = None,
               cfgcnt: int = 0, time_base: int = 1_000_000) -> fr.ConfigFrame:
        """The CFG-2 of the concentrated stream (every PMU), or of the PMUs ``pmu_ids``."""
        chans = self.pmus if pmu_ids is None else [self.by_id()[p] for p in pmu_ids]
        if idcode is None:
            idcode = chans[0].idcode if len(chans) == 1 else self.pdc_idcode
        return fr.ConfigFrame(idcode, [self.station(c, cfgcnt) for c in chans], int(fps), time_base)


# -- STAT --------------------------------------------------------------------------------------

def stat_word(tac_stat: int, time_quality: int = 0, modified: bool = False) -> int:
    """The C37.118.2 STAT of a TAC sample's stat (module docstring)."""
    w = tac_stat & 0xF000
    tq = 7 if tac_stat & STAT_SYNC_LOST else time_quality
    w |= (tq & 0x7) << fr.STAT_TIME_QUALITY_SHIFT
    if modified:
        w |= fr.STAT_DATA_MODIFIED
    return w


def tac_stat(stat: int, frame_time_quality: int = fr.MTQ_LOCKED) -> int:
    """A sample's stat from a block's STAT and its frame's FRACSEC time quality."""
    tq = (stat & fr.STAT_TIME_QUALITY_MASK) >> fr.STAT_TIME_QUALITY_SHIFT
    if tq == 7 or frame_time_quality == fr.MTQ_FAULT:
        stat |= STAT_SYNC_LOST
    return stat & 0xFFFF


def absent_block(s: fr.StationConfig) -> fr.DataBlock:
    """What a PDC puts in a slot for a PMU that did not report: absent, every value missing."""
    nan = math.nan
    return fr.DataBlock(fr.STAT_ABSENT, [(nan, nan)] * len(s.phasor_names), nan, nan,
                        [nan] * len(s.analog_names), [0] * len(s.digital_names))


def is_absent(b: fr.DataBlock) -> bool:
    return (b.stat & fr.STAT_DATA_ERROR_MASK) == fr.STAT_ABSENT and math.isnan(b.freq) and \
        all(math.isnan(m) for m, _ in b.phasors) and all(math.isnan(a) for a in b.analogs)


# -- samples <-> blocks ------------------------------------------------------------------------

def block_of(sample: PmuSample, ch: PmuChannels, s: fr.StationConfig,
             time_quality: int = 0) -> fr.DataBlock:
    """A sample's block in station ``s`` (STAT's data-modified bit set if a value is clipped)."""
    flows = dict(zip(sample.flow_ids, np.asarray(sample.flows, dtype=float).tolist(), strict=True))
    b = fr.DataBlock(0, [(sample.vm * ch.v_base_v, sample.va)], sample.frequency, sample.rocof,
                     [flows.get(f, math.nan) for f in ch.flows], [0] * len(s.digital_names))
    clipped = s.format != fr.FMT_FLOAT and fr.block_clips(b, s)
    b.stat = stat_word(sample.stat, time_quality, clipped)
    return b


def sample_of(b: fr.DataBlock, s: fr.StationConfig, ch: PmuChannels, t: float, seq: int,
              frame_time_quality: int = fr.MTQ_LOCKED) -> PmuSample | None:
    """The TAC sample of block ``b`` (station ``s``'s channels, read through ``ch``'s names),
    measured at ``t`` (s); None for a block marked absent."""
    if is_absent(b):
        return None
    names = {n: i for i, n in enumerate(s.phasor_names)}
    if ch.phasor in names:
        m, a = b.phasors[names[ch.phasor]]
    else:
        m, a = math.nan, math.nan
    an = {n: i for i, n in enumerate(s.analog_names)}
    flows = [b.analogs[an[c]] if c in an else math.nan for c in ch.flows.values()]
    return PmuSample(pmu_id=ch.pmu_id, seq=seq, bus=ch.bus, stamp=t, frequency=b.freq,
                     rocof=b.rocof, vm=m / ch.v_base_v, va=a, flow_ids=tuple(ch.flows),
                     flows=np.asarray(flows, dtype=np.float64),
                     stat=tac_stat(b.stat, frame_time_quality))


def check_channels(ch: PmuChannels, s: fr.StationConfig) -> str | None:
    """Why station ``s`` of a CFG does not carry PMU ``ch``'s channels (None: it does)."""
    if ch.phasor not in s.phasor_names:
        return (f"ID code {s.idcode} ({s.name!r}): no phasor {ch.phasor!r} for PMU {ch.pmu_id} "
                f"(it has {s.phasor_names[:6]})")
    missing = [c for c in ch.flows.values() if c not in s.analog_names]
    if missing:
        return (f"ID code {s.idcode} ({s.name!r}): no analog {missing[:4]} for PMU {ch.pmu_id} "
                f"(it has {s.analog_names[:6]})")
    return None
