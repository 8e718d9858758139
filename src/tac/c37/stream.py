"""C37.118.2 streams: bytes -> frames (reassembly, resync, configuration in force) and TAC
samples <-> data frames (a concentrated stream, as a PDC sends it, or one PMU per stream).

    enc = Encoder(StreamMap.for_pmus(pmus), fps=60)
    enc.config()                       # CFG-2 bytes of the concentrated stream
    for data in enc.concentrate(samples, now): send(data)   # one frame per complete slot
    enc.single(sample)                 # one PMU's data frame (its own stream)

    rd = FrameReader(expected_fps=60)
    for item in rd.feed(chunk):        # frames, or C37Error (the reason) for what is dropped
        ...
    dec = Decoder(StreamMap.load(path), fps=60)
    samples, errors = dec.samples(data_frame, cfg)
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from tac.c37 import frames as fr
from tac.c37.mapping import StreamMap, absent_block, block_of, check_channels, sample_of
from tac.pmu import STAT_SYNC_LOST, PmuSample


class FrameReader:
    """Reassembles frames from a byte stream and keeps the configuration in force.

    Dropped input comes out as a :class:`~tac.c37.frames.C37Error` (never raised): bytes
    before a sync word (:class:`SyncError`, once per run of garbage), a bad CRC, a frame cut
    short by the next one (:class:`TruncatedFrame`, found by the next frame's valid start inside
    it), a configuration other than the one in force (:class:`ConfigChanged`: CFGCNT or layout;
    the old one stays), one whose data rate is not ``expected_fps`` (:class:`DataRateMismatch`:
    refused), a data frame that does not fit the configuration or comes before one."""

    def __init__(self, expected_fps: float | None = None, accept_new_config: bool = False) -> None:
        self.buf = bytearray()
        self.cfg: fr.ConfigFrame | None = None
        self.expected_fps = expected_fps
        self.accept_new_config = accept_new_config
        self._resync = False
        self.frames = 0
        self.errors: dict[str, int] = {}

    def _err(self, e: fr.C37Error, out: list) -> None:
        self.errors[e.kind] = self.errors.get(e.kind, 0) + 1
        out.append(e)

    def feed(self, data: bytes) -> list:
        self.buf += data
        out: list = []
        buf = self.buf
        while buf:
            i = buf.find(fr.SYNC_BYTE)
            if i < 0:
                i = len(buf)
            if i > 0:
                if not self._resync:
                    self._err(fr.SyncError(f"{i} bytes without a sync word skipped"), out)
                self._resync = True
                del buf[:i]
                continue
            if len(buf) < 4:
                break
            b1 = buf[1]
            if b1 & 0x80 or (b1 >> 4) & 0x7 not in fr.TYPE_NAMES or \
                    b1 & 0xF not in (fr.VERSION_2005, fr.VERSION_2011):
                if not self._resync:
                    self._err(fr.SyncError(f"sync word 0xAA{b1:02X}: not a C37.118.2 frame type "
                                           f"and version"), out)
                self._resync = True
                del buf[:1]
                continue
            size = int.from_bytes(buf[2:4], "big")
            if size < fr.MIN_FRAME:
                if not self._resync:
                    self._err(fr.FrameSizeError(f"FRAMESIZE {size} is below {fr.MIN_FRAME}"), out)
                self._resync = True
                del buf[:1]
                continue
            if len(buf) < size:
                break
            raw = bytes(buf[:size])
            if fr.crc16(raw[:-2]) != int.from_bytes(raw[-2:], "big"):
                p = self._next_start(1, size)
                if p is not None:
                    e: fr.C37Error = fr.TruncatedFrame(
                        f"{fr.TYPE_NAMES[(b1 >> 4) & 7]} frame cut short: the next frame starts "
                        f"at byte {p} of its {size}")
                    del buf[:p]
                else:
                    e = fr.CrcError(f"{fr.TYPE_NAMES[(b1 >> 4) & 7]} frame: CRC 0x"
                                    f"{int.from_bytes(raw[-2:], 'big'):04X}, computed 0x"
                                    f"{fr.crc16(raw[:-2]):04X}")
                    del buf[:size]
                if not self._resync:
                    self._err(e, out)
                continue
            del buf[:size]
            self._resync = False
            self._take(raw, out)
        return out

    def _next_start(self, lo: int, hi: int) -> int | None:
        """The first offset in [lo, hi) where a whole frame with a good CRC starts."""
        buf = self.buf
        p = buf.find(fr.SYNC_BYTE, lo, hi)
        while 0 <= p < hi:
            if p + 4 <= len(buf):
                size = int.from_bytes(buf[p + 2:p + 4], "big")
                if size >= fr.MIN_FRAME and p + size <= len(buf) and \
                        fr.crc16(buf[p:p + size - 2]) == int.from_bytes(buf[p + size - 2:p + size],
                                                                     "big"):
                    return p
            p = buf.find(fr.SYNC_BYTE, p + 1, hi)
        return None

    def _take(self, raw: bytes, out: list) -> None:
        try:
            f = fr.decode(raw, self.cfg)
        except fr.C37Error as e:
            self._err(e, out)
            return
        if isinstance(f, fr.ConfigFrame):
            why = self._config(f)
            if why is not None:
                self._err(why, out)
                return
        self.frames += 1
        out.append(f)

    def _config(self, cfg: fr.ConfigFrame) -> fr.C37Error | None:
        if self.expected_fps is not None and cfg.fps != self.expected_fps:
            return fr.DataRateMismatch(
                f"CFG-{cfg.cfg_type - 1} of ID code {cfg.idcode}: DATA_RATE {cfg.data_rate} "
                f"({cfg.fps:g} fps), the case's PMUs report at {self.expected_fps:g} fps: refused")
        if self.cfg is not None and cfg.layout() != self.cfg.layout() and not self.accept_new_config:
            old = [s.cfgcnt for s in self.cfg.stations][:4]
            new = [s.cfgcnt for s in cfg.stations][:4]
            return fr.ConfigChanged(
                f"configuration of ID code {cfg.idcode} changed mid-stream (CFGCNT {old} -> "
                f"{new}, {len(self.cfg.stations)} -> {len(cfg.stations)} PMUs): refused, the "
                f"one in force is kept; reconnect to take the new one")
        if cfg.cfg_type == fr.TYPE_CFG2 or self.cfg is None:
            self.cfg = cfg
        return None

    def close(self) -> fr.C37Error | None:
        """At the end of the stream: the bytes of a frame left incomplete, if any."""
        if not self.buf:
            return None
        n = len(self.buf)
        self.buf.clear()
        e = fr.TruncatedFrame(f"stream ended {n} bytes into a frame")
        self.errors[e.kind] = self.errors.get(e.kind, 0) + 1
        return e


class Encoder:
    """TAC samples -> data frames. Stamps: SOC/FRACSEC of ``sample.stamp + soc_offset_s``."""

    def __init__(self, smap: StreamMap, fps: int, wait_s: float = 0.1, soc_offset_s: float = 0.0,
                 time_base: int = 1_000_000, cfgcnt: int = 0) -> None:
        self.map, self.fps, self.wait_s = smap, fps, wait_s
        self.soc_offset_s, self.time_base = soc_offset_s, time_base
        self.cfg = smap.config(fps, time_base=time_base, cfgcnt=cfgcnt)
        self.index = {p.pmu_id: i for i, p in enumerate(smap.pmus)}
        self.pmu_cfgs = {p.pmu_id: smap.config(fps, [p.pmu_id], time_base=time_base, cfgcnt=cfgcnt)
                         for p in smap.pmus}
        self._slots: dict[int, list] = {}
        self._done_before = -(2**62)  #: slots below this have been sent
        self.late = 0  #: samples of a slot already sent (dropped)
        self.unknown = 0  #: samples of a PMU not in the map (dropped)
        self.absent = 0  #: PMU blocks sent absent (the PMU had not reported by the deadline)

    def config(self, pmu_id: str | None = None) -> bytes:
        return fr.encode_config(self.cfg if pmu_id is None else self.pmu_cfgs[pmu_id])

    def header(self, text: str = "", pmu_id: str | None = None) -> bytes:
        cfg = self.cfg if pmu_id is None else self.pmu_cfgs[pmu_id]
        names = ", ".join(f"{s.name}={s.idcode}" for s in cfg.stations[:64])
        return fr.encode_header(fr.HeaderFrame(cfg.idcode, text or (
            f"TAC simulated plant: {len(cfg.stations)} PMUs at {self.fps} fps ({names})")))

    def stamp(self, t: float, time_quality: int = fr.MTQ_LOCKED) -> fr.Stamp:
        return fr.Stamp.at(max(t + self.soc_offset_s, 0.0), self.time_base, time_quality)

    def single(self, s: PmuSample) -> bytes | None:
        """Sample ``s`` as a data frame of its PMU's own stream (None: not in the map)."""
        cfg = self.pmu_cfgs.get(s.pmu_id)
        if cfg is None:
            self.unknown += 1
            return None
        ch = self.map.pmus[self.index[s.pmu_id]]
        b = block_of(s, ch, cfg.stations[0], self.map.time_quality)
        mtq = fr.MTQ_FAULT if s.stat & STAT_SYNC_LOST else fr.MTQ_LOCKED
        return fr.encode_data(fr.DataFrame(cfg.idcode, self.stamp(s.stamp, mtq), [b]), cfg)

    def slot(self, t: float) -> int:
        return round(t * self.fps)

    def concentrate(self, samples: Sequence[PmuSample], now: float) -> list[bytes]:
        """Add samples; the frames of every slot complete, or whose deadline (slot time +
        ``wait_s``) is at or before ``now``, in slot order (absent PMUs marked so)."""
        n = len(self.map.pmus)
        for s in samples:
            i = self.index.get(s.pmu_id)
            if i is None:
                self.unknown += 1
                continue
            k = self.slot(s.stamp)
            if k < self._done_before:
                self.late += 1
                continue
            row = self._slots.setdefault(k, [None] * (n + 1))
            if row[i] is None:
                row[n] = (row[n] or 0) + 1
            row[i] = s
        out = []
        for k in sorted(self._slots):
            row = self._slots[k]
            if row[n] < n and k / self.fps + self.wait_s > now + 1e-9:
                break  # a later complete slot waits for this one: frames go out in order
            del self._slots[k]
            self._done_before = k + 1
            out.append(self._frame(k, row))
        return out

    def flush(self) -> list[bytes]:
        """Every slot held, as it is (at shutdown)."""
        out = [self._frame(k, self._slots[k]) for k in sorted(self._slots)]
        if self._slots:
            self._done_before = max(self._slots) + 1
        self._slots.clear()
        return out

    def _frame(self, k: int, row: list) -> bytes:
        blocks = []
        for ch, st, s in zip(self.map.pmus, self.cfg.stations, row, strict=False):
            if s is None:
                self.absent += 1
                blocks.append(absent_block(st))
            else:
                blocks.append(block_of(s, ch, st, self.map.time_quality))
        return fr.encode_data(fr.DataFrame(self.cfg.idcode, self.stamp(k / self.fps), blocks),
                              self.cfg)


class Decoder:
    """Data frames -> TAC samples through a :class:`StreamMap` (ID code -> PMU id, channel
    names). ``seq`` is the report's slot, ``round(t * fps)``: gaps show drops, as TAC's do."""

    def __init__(self, smap: StreamMap, fps: float, soc_offset_s: float = 0.0) -> None:
        self.map, self.fps, self.soc_offset_s = smap, fps, soc_offset_s
        self.by_code = {p.idcode: p for p in smap.pmus}
        self._checked: dict[int, tuple] = {}

    def check_config(self, cfg: fr.ConfigFrame) -> tuple[list[str], list[str]]:
        """``(problems, unmapped)``: the map's PMUs this CFG lacks or carries without their
        channels, and the CFG's ID codes the map does not name (their blocks are skipped)."""
        problems, unmapped = [], []
        codes = {s.idcode for s in cfg.stations}
        for s in cfg.stations:
            ch = self.by_code.get(s.idcode)
            if ch is None:
                unmapped.append(f"{s.idcode} ({s.name})")
                continue
            why = check_channels(ch, s)
            if why is not None:
                problems.append(why)
        problems += [f"PMU {p.pmu_id} (ID code {p.idcode}) is not in the stream's CFG"
                     for p in self.map.pmus if p.idcode not in codes]
        return problems, unmapped

    def samples(self, f: fr.DataFrame, cfg: fr.ConfigFrame) -> list[PmuSample]:
        t = f.stamp.seconds(cfg.time_base) - self.soc_offset_s
        seq = max(0, round(t * self.fps))
        out = []
        for b, s in zip(f.blocks, cfg.stations, strict=True):
            ch = self.by_code.get(s.idcode)
            if ch is None:
                continue
            smp = sample_of(b, s, ch, t, seq, f.stamp.time_quality)
            if smp is not None:
                out.append(smp)
        return out


def values_equal(a: float, b: float, tol: float) -> bool:
    return (math.isnan(a) and math.isnan(b)) or abs(a - b) <= tol
