"""IEEE C37.118.2-2011 frames: encode and decode, with the CRC-CCITT checked both ways.

Every frame starts with SYNC (0xAA, then frame type << 4 | version), FRAMESIZE (bytes, CHK
included), IDCODE, SOC (s since 1970) and FRACSEC (bits 31-24 the message time quality, bits
23-0 the fraction of a second counted in TIME_BASE units of the configuration) and ends with
CHK, the CRC-CCITT (polynomial 0x1021, initial 0xFFFF, no reflection, no final xor) of every byte
before it.

Values are held in engineering units; the CFG's FORMAT word says how they travel:

* phasors: float (two IEEE 754 singles) or 16-bit integer, polar (magnitude, angle) or
  rectangular (real, imaginary). A 16-bit integer magnitude is unsigned, scaled by PHUNIT
  (10^-5 V or A per bit); the angle is signed, rad * 10^4; a rectangular part is signed, scaled
  by PHUNIT. Float phasors ignore PHUNIT.
* FREQ: 16-bit integer, the deviation from FNOM in mHz; float, the actual frequency in Hz.
  DFREQ (ROCOF): 16-bit integer, Hz/s * 100; float, Hz/s.
* analogs: float, or a signed 16-bit integer times ANUNIT's signed 24-bit scale * 10^-5 (the
  standard leaves this scale user defined; this is the convention here and in TAC's CFG).
* a missing value (NaN) travels as NaN in float and as -32768 (0x8000), which no in-range value
  encodes, in 16-bit integer; it decodes back to NaN.

Malformed input raises a :class:`C37Error` subclass whose message is the reason; nothing else.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass, field

from tac.errors import TacError

# -- errors ------------------------------------------------------------------------------------


class C37Error(TacError):
    """A frame that cannot be taken; ``str(exc)`` is the reason, :attr:`kind` its class."""

    kind = "malformed"


class SyncError(C37Error):
    kind = "sync"


class CrcError(C37Error):
    kind = "crc"


class TruncatedFrame(C37Error):
    kind = "truncated"


class FrameSizeError(C37Error):
    kind = "framesize"


class ConfigMismatch(C37Error):
    """A data frame that does not fit the configuration in force (size, ID code)."""

    kind = "config_mismatch"


class ConfigChanged(C37Error):
    """A configuration frame other than the one in force, mid-stream (CFGCNT or layout)."""

    kind = "config_changed"


class DataRateMismatch(C37Error):
    kind = "data_rate"


class NoConfig(C37Error):
    """A data frame before any configuration: it cannot be read."""

    kind = "no_config"


class UnknownFrame(C37Error):
    kind = "unknown_frame"


# -- constants ---------------------------------------------------------------------------------

SYNC_BYTE = 0xAA
TYPE_DATA, TYPE_HEADER, TYPE_CFG1, TYPE_CFG2, TYPE_CMD, TYPE_CFG3 = 0, 1, 2, 3, 4, 5
TYPE_NAMES = {0: "data", 1: "header", 2: "CFG-1", 3: "CFG-2", 4: "command", 5: "CFG-3"}
VERSION_2005, VERSION_2011 = 1, 2

CMD_DATA_OFF, CMD_DATA_ON, CMD_SEND_HDR, CMD_SEND_CFG1, CMD_SEND_CFG2, CMD_SEND_CFG3 = 1, 2, 3, 4, 5, 6
CMD_EXTENDED = 8
COMMAND_NAMES = {1: "data off", 2: "data on", 3: "send header", 4: "send CFG-1", 5: "send CFG-2",
                 6: "send CFG-3", 8: "extended frame"}

# FORMAT word bits
FMT_POLAR, FMT_PHASOR_FLOAT, FMT_ANALOG_FLOAT, FMT_FREQ_FLOAT = 0x1, 0x2, 0x4, 0x8
FMT_FLOAT = FMT_POLAR | FMT_PHASOR_FLOAT | FMT_ANALOG_FLOAT | FMT_FREQ_FLOAT

# STAT word bits (C37.118.2-2011 table 7)
STAT_DATA_ERROR_MASK = 0xC000  # 00 good, 01 PMU error, 10 test mode / absent data, 11 PMU error
STAT_PMU_ERROR_BIT = 0x4000
STAT_ABSENT = 0x8000  # bits 15-14 = 10: test mode or absent data inserted by a PDC
STAT_PMU_NOT_SYNC = 0x2000
STAT_SORT_BY_ARRIVAL = 0x1000
STAT_TRIGGER = 0x0800
STAT_CONFIG_CHANGE = 0x0400
STAT_DATA_MODIFIED = 0x0200
STAT_TIME_QUALITY_SHIFT = 6  # bits 8-6: PMU time quality (0 not used, 1 < 100 ns ... 7 > 10 ms)
STAT_TIME_QUALITY_MASK = 0x01C0
STAT_UNLOCKED_MASK = 0x0030
STAT_TRIGGER_REASON_MASK = 0x000F

# FRACSEC's message time quality (bits 27-24): 0 locked to UTC ... 0xF fault, time unreliable
MTQ_LOCKED, MTQ_FAULT = 0x0, 0xF

INT_MISSING = -32768  #: a missing value (NaN) in 16-bit integer format
HEADER_SIZE = 14  # SYNC .. FRACSEC
MIN_FRAME = HEADER_SIZE + 2
MAX_FRAME = 65535


def crc_ccitt(data: bytes | bytearray | memoryview, crc: int = 0xFFFF) -> int:
    """CRC-CCITT as C37.118.2 defines it (poly 0x1021, init 0xFFFF): ``b"123456789"`` -> 0x29B1."""
    for b in bytes(data):
        crc ^= b << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) & 0xFFFF if crc & 0x8000 else (crc << 1) & 0xFFFF
    return crc


def _table() -> list[int]:
    out = []
    for i in range(256):
        c = i << 8
        for _ in range(8):
            c = ((c << 1) ^ 0x1021) & 0xFFFF if c & 0x8000 else (c << 1) & 0xFFFF
        out.append(c)
    return out


_CRC_TABLE = _table()


def crc16(data: bytes | bytearray | memoryview) -> int:
    """:func:`crc_ccitt`, table driven (the one the codec uses; the bitwise one checks it)."""
    crc, t = 0xFFFF, _CRC_TABLE
    for b in bytes(data):
        crc = ((crc << 8) & 0xFFFF) ^ t[(crc >> 8) ^ b]
    return crc


# -- frames ------------------------------------------------------------------------------------


@dataclass
class Stamp:
    """SOC, the FRACSEC count (0 .. time_base - 1) and the message time quality (4 bits) plus
    the leap-second flags (bits 30-28 of FRACSEC, as a 3-bit number)."""

    soc: int = 0
    fraction: int = 0
    time_quality: int = MTQ_LOCKED
    leap: int = 0

    def fracsec(self) -> int:
        return ((self.leap & 0x7) << 28) | ((self.time_quality & 0xF) << 24) | (self.fraction & 0xFFFFFF)

    @classmethod
    def of_fracsec(cls, soc: int, fracsec: int) -> Stamp:
        return cls(soc, fracsec & 0xFFFFFF, (fracsec >> 24) & 0xF, (fracsec >> 28) & 0x7)

    def seconds(self, time_base: int) -> float:
        return self.soc + self.fraction / time_base

    @classmethod
    def at(cls, t: float, time_base: int, time_quality: int = MTQ_LOCKED) -> Stamp:
        """The stamp of time ``t`` (s since 1970, >= 0), the fraction rounded to the time base."""
        soc = math.floor(t)
        frac = round((t - soc) * time_base)
        if frac >= time_base:
            soc, frac = soc + 1, frac - time_base
        return cls(int(soc), int(frac), time_quality)


@dataclass
class StationConfig:
    """One PMU's block of a CFG-1/CFG-2 frame."""

    name: str
    idcode: int
    format: int = FMT_FLOAT
    phasor_names: list[str] = field(default_factory=list)
    analog_names: list[str] = field(default_factory=list)
    digital_names: list[list[str]] = field(default_factory=list)  # 16 names per digital word
    phunit: list[int] = field(default_factory=list)  # (type << 24) | scale (10^-5 V or A per bit)
    anunit: list[int] = field(default_factory=list)  # (type << 24) | signed 24-bit scale
    digunit: list[int] = field(default_factory=list)  # (normal status mask << 16) | valid mask
    fnom: float = 60.0
    cfgcnt: int = 0

    @property
    def polar(self) -> bool:
        return bool(self.format & FMT_POLAR)

    def block_size(self) -> int:
        ph = 8 if self.format & FMT_PHASOR_FLOAT else 4
        an = 4 if self.format & FMT_ANALOG_FLOAT else 2
        fr = 4 if self.format & FMT_FREQ_FLOAT else 2
        return 2 + ph * len(self.phasor_names) + 2 * fr + an * len(self.analog_names) + \
            2 * len(self.digital_names)

    def layout(self) -> tuple:
        """What a data frame's reading depends on (a change of it is a configuration change)."""
        return (self.idcode, self.format, len(self.phasor_names), len(self.analog_names),
                len(self.digital_names), tuple(self.phunit), tuple(self.anunit), self.fnom,
                self.cfgcnt)


@dataclass
class ConfigFrame:
    """CFG-1 or CFG-2 (``version`` 2 in :attr:`cfg_type` means CFG-2). ``data_rate``: frames
    per second when > 0, seconds per frame when < 0."""

    idcode: int
    stations: list[StationConfig]
    data_rate: int
    time_base: int = 1_000_000
    stamp: Stamp = field(default_factory=Stamp)
    cfg_type: int = TYPE_CFG2
    version: int = VERSION_2011

    @property
    def fps(self) -> float:
        return float(self.data_rate) if self.data_rate > 0 else -1.0 / self.data_rate if \
            self.data_rate < 0 else 0.0

    def data_size(self) -> int:
        return HEADER_SIZE + sum(s.block_size() for s in self.stations) + 2

    def layout(self) -> tuple:
        return (self.idcode, self.time_base, self.data_rate, tuple(s.layout() for s in self.stations))


@dataclass
class DataBlock:
    """One PMU's values in a data frame, in engineering units: phasors as ``(magnitude, angle
    rad)``, ``freq`` the actual frequency (Hz), ``rocof`` Hz/s, analogs, digital words."""

    stat: int = 0
    phasors: list[tuple[float, float]] = field(default_factory=list)
    freq: float = math.nan
    rocof: float = math.nan
    analogs: list[float] = field(default_factory=list)
    digitals: list[int] = field(default_factory=list)


@dataclass
class DataFrame:
    idcode: int
    stamp: Stamp
    blocks: list[DataBlock]
    version: int = VERSION_2011


@dataclass
class HeaderFrame:
    idcode: int
    text: str
    stamp: Stamp = field(default_factory=Stamp)
    version: int = VERSION_2011


@dataclass
class CommandFrame:
    idcode: int
    command: int
    stamp: Stamp = field(default_factory=Stamp)
    extframe: bytes = b""
    version: int = VERSION_2011

    @property
    def name(self) -> str:
        return COMMAND_NAMES.get(self.command, f"command {self.command}")


Frame = ConfigFrame | DataFrame | HeaderFrame | CommandFrame

# -- encoding ----------------------------------------------------------------------------------


def _wrap(ftype: int, version: int, idcode: int, stamp: Stamp, body: bytes) -> bytes:
    size = HEADER_SIZE + len(body) + 2
    if size > MAX_FRAME:
        raise FrameSizeError(f"a {TYPE_NAMES[ftype]} frame of {size} bytes exceeds 65535")
    head = struct.pack("!BBHHII", SYNC_BYTE, (ftype << 4) | version, size, idcode, stamp.soc,
                       stamp.fracsec())
    out = head + body
    return out + struct.pack("!H", crc16(out))


def _name(s: str) -> bytes:
    raw = s.encode("ascii", "replace")[:16]
    return raw.ljust(16, b" ")


def encode_config(cfg: ConfigFrame) -> bytes:
    parts = [struct.pack("!IH", cfg.time_base & 0xFFFFFF, len(cfg.stations))]
    for s in cfg.stations:
        if len(s.phunit) != len(s.phasor_names) or len(s.anunit) != len(s.analog_names) or \
                len(s.digunit) != len(s.digital_names):
            raise C37Error(f"station {s.name!r}: a unit per channel is needed")
        parts.append(_name(s.name))
        parts.append(struct.pack("!HHHHH", s.idcode, s.format, len(s.phasor_names),
                                 len(s.analog_names), len(s.digital_names)))
        names = list(s.phasor_names) + list(s.analog_names)
        for word in s.digital_names:
            names += (list(word) + [""] * 16)[:16]
        parts += [_name(n) for n in names]
        parts += [struct.pack("!I", u & 0xFFFFFFFF) for u in s.phunit]
        parts += [struct.pack("!I", u & 0xFFFFFFFF) for u in s.anunit]
        parts += [struct.pack("!I", u & 0xFFFFFFFF) for u in s.digunit]
        parts.append(struct.pack("!HH", 1 if s.fnom == 50.0 else 0, s.cfgcnt & 0xFFFF))
    parts.append(struct.pack("!h", cfg.data_rate))
    return _wrap(cfg.cfg_type, cfg.version, cfg.idcode, cfg.stamp, b"".join(parts))


def phunit_scale(unit: int) -> float:
    """Engineering units per bit of a 16-bit integer phasor (10^-5 V or A per count)."""
    return (unit & 0xFFFFFF) * 1e-5


def anunit_scale(unit: int) -> float:
    """Engineering units per bit of a 16-bit integer analog (signed 24-bit scale * 10^-5)."""
    raw = unit & 0xFFFFFF
    if raw & 0x800000:
        raw -= 0x1000000
    return raw * 1e-5


def _i16(v: float, what: str, lo: int = -32767, hi: int = 32767) -> tuple[int, bool]:
    """``v`` rounded into [lo, hi]; NaN -> INT_MISSING; also whether it was clipped."""
    if math.isnan(v):
        return INT_MISSING, False
    r = round(v) if math.isfinite(v) else (hi if v > 0 else lo)
    if r < lo or r > hi:
        return (lo if r < lo else hi), True
    return int(r), False


def encode_block(b: DataBlock, s: StationConfig) -> tuple[bytes, bool]:
    """A block's bytes and whether any value had to be clipped to the 16-bit range (the
    caller sets STAT's data-modified bit before encoding: see :func:`block_clips`)."""
    out = bytearray(struct.pack("!H", b.stat & 0xFFFF))
    clipped = False
    if len(b.phasors) != len(s.phasor_names) or len(b.analogs) != len(s.analog_names) or \
            len(b.digitals) != len(s.digital_names):
        raise ConfigMismatch(
            f"station {s.name!r}: block has {len(b.phasors)} phasors, {len(b.analogs)} analogs, "
            f"{len(b.digitals)} digitals; CFG says {len(s.phasor_names)}, "
            f"{len(s.analog_names)}, {len(s.digital_names)}")
    fmt = s.format
    for (mag, ang), unit in zip(b.phasors, s.phunit, strict=True):
        if fmt & FMT_POLAR:
            if fmt & FMT_PHASOR_FLOAT:
                out += struct.pack("!ff", mag, ang)
            else:
                sc = phunit_scale(unit) or 1.0
                m, c1 = _i16(mag / sc, "magnitude", 0, 65535)
                a, c2 = _i16(ang * 1e4, "angle", -31416, 31416)
                if m == INT_MISSING:
                    m = 0xFFFF  # unsigned magnitude: its top value stands for missing
                    a = INT_MISSING
                clipped |= c1 or c2
                out += struct.pack("!Hh", m, a)
        else:
            re_, im = (mag * math.cos(ang), mag * math.sin(ang))
            if fmt & FMT_PHASOR_FLOAT:
                out += struct.pack("!ff", re_, im)
            else:
                sc = phunit_scale(unit) or 1.0
                r, c1 = _i16(re_ / sc, "real")
                i, c2 = _i16(im / sc, "imaginary")
                clipped |= c1 or c2
                out += struct.pack("!hh", r, i)
    if fmt & FMT_FREQ_FLOAT:
        out += struct.pack("!ff", b.freq, b.rocof)
    else:
        f, c1 = _i16((b.freq - s.fnom) * 1000.0, "freq")
        d, c2 = _i16(b.rocof * 100.0, "dfreq")
        clipped |= c1 or c2
        out += struct.pack("!hh", f, d)
    for v, unit in zip(b.analogs, s.anunit, strict=True):
        if fmt & FMT_ANALOG_FLOAT:
            out += struct.pack("!f", v)
        else:
            sc = anunit_scale(unit) or 1.0
            a, c = _i16(v / sc, "analog")
            clipped |= c
            out += struct.pack("!h", a)
    for d in b.digitals:
        out += struct.pack("!H", d & 0xFFFF)
    return bytes(out), clipped


def block_clips(b: DataBlock, s: StationConfig) -> bool:
    """Whether ``b`` has a value outside the 16-bit range of ``s``'s format."""
    return encode_block(b, s)[1]


def encode_data(frame: DataFrame, cfg: ConfigFrame) -> bytes:
    if len(frame.blocks) != len(cfg.stations):
        raise ConfigMismatch(f"{len(frame.blocks)} blocks for {len(cfg.stations)} PMUs in the CFG")
    body = b"".join(encode_block(b, s)[0] for b, s in zip(frame.blocks, cfg.stations, strict=True))
    return _wrap(TYPE_DATA, frame.version, frame.idcode, frame.stamp, body)


def encode_header(h: HeaderFrame) -> bytes:
    return _wrap(TYPE_HEADER, h.version, h.idcode, h.stamp, h.text.encode("ascii", "replace"))


def encode_command(c: CommandFrame) -> bytes:
    return _wrap(TYPE_CMD, c.version, c.idcode, c.stamp, struct.pack("!H", c.command) + c.extframe)


def encode(frame: Frame, cfg: ConfigFrame | None = None) -> bytes:
    if isinstance(frame, ConfigFrame):
        return encode_config(frame)
    if isinstance(frame, DataFrame):
        if cfg is None:
            raise NoConfig("a data frame is encoded with its configuration")
        return encode_data(frame, cfg)
    if isinstance(frame, HeaderFrame):
        return encode_header(frame)
    return encode_command(frame)


# -- decoding ----------------------------------------------------------------------------------


def frame_type(buf: bytes | bytearray | memoryview) -> int:
    return (buf[1] >> 4) & 0x7


def check_frame(buf: bytes | bytearray | memoryview) -> tuple[int, int, int, Stamp]:
    """Sync, size and CRC of one whole frame; ``(type, version, idcode, stamp)``."""
    if len(buf) < 4:
        raise TruncatedFrame(f"{len(buf)} bytes: shorter than SYNC + FRAMESIZE")
    if buf[0] != SYNC_BYTE:
        raise SyncError(f"sync byte 0x{buf[0]:02X}, not 0xAA")
    ftype, version = frame_type(buf), buf[1] & 0xF
    if buf[1] & 0x80 or ftype not in TYPE_NAMES:
        raise SyncError(f"sync word 0xAA{buf[1]:02X}: no frame type {ftype}")
    if version not in (VERSION_2005, VERSION_2011):
        raise SyncError(f"sync word 0xAA{buf[1]:02X}: version {version} is not 1 (2005) or 2 (2011)")
    size = int.from_bytes(buf[2:4], "big")
    if size < MIN_FRAME:
        raise FrameSizeError(f"FRAMESIZE {size} is below the {MIN_FRAME} bytes of an empty frame")
    if len(buf) < size:
        raise TruncatedFrame(f"{TYPE_NAMES[ftype]} frame truncated: {len(buf)} of {size} bytes")
    if len(buf) > size:
        raise FrameSizeError(f"{len(buf)} bytes for FRAMESIZE {size}")
    got, want = int.from_bytes(buf[size - 2:size], "big"), crc16(buf[:size - 2])
    if got != want:
        raise CrcError(f"{TYPE_NAMES[ftype]} frame CRC 0x{got:04X}, computed 0x{want:04X}")
    idcode, soc, fracsec = struct.unpack_from("!HII", buf, 4)
    return ftype, version, idcode, Stamp.of_fracsec(soc, fracsec)


class _Cursor:
    def __init__(self, buf, at: int, end: int, what: str) -> None:
        self.buf, self.at, self.end, self.what = buf, at, end, what

    def take(self, fmt: str):
        n = struct.calcsize(fmt)
        if self.at + n > self.end:
            raise TruncatedFrame(f"{self.what}: ends inside its body (needs {self.at + n - self.end} "
                                 f"more bytes)")
        v = struct.unpack_from(fmt, self.buf, self.at)
        self.at += n
        return v

    def name(self) -> str:
        (raw,) = self.take("16s")
        return raw.decode("ascii", "replace").rstrip(" \x00")


def decode_config(buf, ftype: int, version: int, idcode: int, stamp: Stamp) -> ConfigFrame:
    if ftype == TYPE_CFG3:
        raise UnknownFrame("CFG-3 frames are not read (ask for CFG-2)")
    end = len(buf) - 2
    c = _Cursor(buf, HEADER_SIZE, end, TYPE_NAMES[ftype])
    tb, n = c.take("!IH")
    time_base = tb & 0xFFFFFF
    if time_base == 0:
        raise C37Error(f"{TYPE_NAMES[ftype]}: TIME_BASE 0")
    stations = []
    for k in range(n):
        name = c.name()
        sid, fmt, phn, ann, dgn = c.take("!HHHHH")
        if fmt & 0xFFF0:
            raise C37Error(f"{TYPE_NAMES[ftype]} PMU {k} ({name!r}): FORMAT 0x{fmt:04X} has "
                           f"reserved bits set")
        phn_names = [c.name() for _ in range(phn)]
        an_names = [c.name() for _ in range(ann)]
        dg_names = [[c.name() for _ in range(16)] for _ in range(dgn)]
        phunit = [c.take("!I")[0] for _ in range(phn)]
        anunit = [c.take("!I")[0] for _ in range(ann)]
        digunit = [c.take("!I")[0] for _ in range(dgn)]
        fnom_w, cfgcnt = c.take("!HH")
        stations.append(StationConfig(name, sid, fmt, phn_names, an_names, dg_names, phunit,
                                      anunit, digunit, 50.0 if fnom_w & 1 else 60.0, cfgcnt))
    (rate,) = c.take("!h")
    if c.at != end:
        raise FrameSizeError(f"{TYPE_NAMES[ftype]}: {end - c.at} bytes after DATA_RATE")
    return ConfigFrame(idcode, stations, rate, time_base, stamp, ftype, version)


def _f16(v: int) -> float:
    return math.nan if v == INT_MISSING else float(v)


def decode_block(c: _Cursor, s: StationConfig) -> DataBlock:
    (stat,) = c.take("!H")
    fmt = s.format
    phasors = []
    for unit in s.phunit:
        if fmt & FMT_PHASOR_FLOAT:
            a, b = c.take("!ff")
            phasors.append((a, b) if fmt & FMT_POLAR else (math.hypot(a, b), math.atan2(b, a)))
        elif fmt & FMT_POLAR:
            m, a = c.take("!Hh")
            sc = phunit_scale(unit) or 1.0
            if a == INT_MISSING:
                phasors.append((math.nan, math.nan))
            else:
                phasors.append((m * sc, a * 1e-4))
        else:
            r, i = c.take("!hh")
            sc = phunit_scale(unit) or 1.0
            re_, im = _f16(r) * sc, _f16(i) * sc
            phasors.append((math.hypot(re_, im), math.atan2(im, re_)))
    if fmt & FMT_FREQ_FLOAT:
        f, d = c.take("!ff")
    else:
        fi, di = c.take("!hh")
        f, d = s.fnom + _f16(fi) / 1000.0, _f16(di) / 100.0
    analogs = []
    for unit in s.anunit:
        if fmt & FMT_ANALOG_FLOAT:
            analogs.append(c.take("!f")[0])
        else:
            analogs.append(_f16(c.take("!h")[0]) * (anunit_scale(unit) or 1.0))
    digitals = [c.take("!H")[0] for _ in s.digunit]
    return DataBlock(stat, phasors, f, d, analogs, digitals)


def decode_data(buf, version: int, idcode: int, stamp: Stamp, cfg: ConfigFrame | None) -> DataFrame:
    if cfg is None:
        raise NoConfig(f"data frame of ID code {idcode} before any configuration frame")
    if idcode != cfg.idcode:
        raise ConfigMismatch(f"data frame of ID code {idcode}, the configuration is of {cfg.idcode}")
    want = cfg.data_size()
    if len(buf) != want:
        raise ConfigMismatch(f"data frame of {len(buf)} bytes, the configuration (CFGCNT "
                             f"{[s.cfgcnt for s in cfg.stations][:4]}) makes it {want}")
    c = _Cursor(buf, HEADER_SIZE, len(buf) - 2, "data frame")
    return DataFrame(idcode, stamp, [decode_block(c, s) for s in cfg.stations], version)


def decode(buf: bytes | bytearray | memoryview, cfg: ConfigFrame | None = None) -> Frame:
    """One whole frame (``buf`` is exactly FRAMESIZE bytes); ``cfg`` reads a data frame."""
    buf = bytes(buf)
    ftype, version, idcode, stamp = check_frame(buf)
    if ftype == TYPE_DATA:
        return decode_data(buf, version, idcode, stamp, cfg)
    if ftype in (TYPE_CFG1, TYPE_CFG2, TYPE_CFG3):
        return decode_config(buf, ftype, version, idcode, stamp)
    if ftype == TYPE_HEADER:
        return HeaderFrame(idcode, buf[HEADER_SIZE:-2].decode("ascii", "replace"), stamp, version)
    if len(buf) < MIN_FRAME + 2:
        raise TruncatedFrame("command frame without its CMD word")
    (cmd,) = struct.unpack_from("!H", buf, HEADER_SIZE)
    return CommandFrame(idcode, cmd, stamp, buf[HEADER_SIZE + 2:-2], version)
