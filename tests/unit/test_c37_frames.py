"""IEEE C37.118.2 codec (tac.c37): every frame type round-trips, the CRC's known vectors, TAC
samples <-> blocks within the number format, and each bad input a typed error with its reason."""

from __future__ import annotations

import math
import struct

import numpy as np
import pytest

from tac.c37 import frames as fr
from tac.c37.mapping import StreamMap, block_of, sample_of, stat_word, tac_stat
from tac.c37.stream import Decoder, Encoder, FrameReader
from tac.pmu import (
    STAT_DATA_INVALID,
    STAT_SORT_BY_ARRIVAL,
    STAT_SYNC_LOST,
    PmuConfig,
    PmuSample,
)

# -- CRC ---------------------------------------------------------------------------------------


@pytest.mark.parametrize("data, crc", [
    (b"123456789", 0x29B1),  # CRC-16/CCITT-FALSE check value
    (b"", 0xFFFF),
    (b"A", 0xB915),
])
def test_crc_known_vectors(data, crc):
    assert fr.crc_ccitt(data) == crc
    assert fr.crc16(data) == crc


def test_crc_table_matches_bitwise_on_random_bytes():
    rng = np.random.default_rng(0)
    for n in (1, 7, 64, 1000):
        b = rng.integers(0, 256, n, dtype=np.uint8).tobytes()
        assert fr.crc16(b) == fr.crc_ccitt(b)


# -- frames round-trip -------------------------------------------------------------------------

def _pmus(n=3, flows=2):
    return [PmuConfig(pmu_id=f"pmu{b}", bus=b, flows=[f"{b}-{b + 100 + j}" for j in range(flows)])
            for b in range(1, n + 1)]


def _sample(c: PmuConfig, t=1.25, stat=0, f=60.0123, r=-0.37):
    return PmuSample(pmu_id=c.pmu_id, seq=round(t * 60), bus=c.bus, stamp=t, frequency=f,
                     rocof=r, vm=1.0234, va=-0.4321, flow_ids=tuple(c.flows),
                     flows=np.array([123.456 * (j + 1) for j in range(len(c.flows))]), stat=stat)


@pytest.mark.parametrize("fmt", ["float", "int16"])
@pytest.mark.parametrize("polar", [True, False])
def test_config_roundtrip(fmt, polar):
    smap = StreamMap.for_pmus(_pmus(), format=fmt, polar=polar)
    cfg = smap.config(60, cfgcnt=7)
    raw = fr.encode_config(cfg)
    assert raw[:2] == b"\xaa\x32" and int.from_bytes(raw[2:4], "big") == len(raw)
    back = fr.decode(raw)
    assert isinstance(back, fr.ConfigFrame)
    assert back.layout() == cfg.layout()
    assert [s.name for s in back.stations] == ["pmu1", "pmu2", "pmu3"]
    assert back.stations[1].analog_names == ["P 2-102", "P 2-103"]
    assert back.stations[0].phasor_names == ["V1"] and back.data_rate == 60
    assert back.stations[0].cfgcnt == 7 and back.stations[0].fnom == 60.0
    # CFG-1 carries the same fields, another type
    c1 = fr.ConfigFrame(cfg.idcode, cfg.stations, 60, cfg.time_base, cfg_type=fr.TYPE_CFG1)
    assert fr.decode(fr.encode_config(c1)).cfg_type == fr.TYPE_CFG1


def test_config_50hz_digitals_negative_rate():
    s = fr.StationConfig("ST", 9, 0, ["VA"], ["A1"], [[f"D{i}" for i in range(16)]], [915527],
                         [(1 << 24) | 100], [0x0000FFFF], 50.0, 3)
    cfg = fr.ConfigFrame(9, [s], -5, 1000)
    back = fr.decode(fr.encode_config(cfg))
    assert back.stations[0].fnom == 50.0 and back.data_rate == -5 and back.fps == 0.2
    assert back.stations[0].digital_names[0][15] == "D15"
    assert back.stations[0].digunit == [0xFFFF]


@pytest.mark.parametrize("fmt", ["float", "int16"])
@pytest.mark.parametrize("polar", [True, False])
def test_data_roundtrip_within_number_format(fmt, polar):
    pmus = _pmus()
    smap = StreamMap.for_pmus(pmus, format=fmt, polar=polar)
    enc = Encoder(smap, fps=60)
    samples = [_sample(c, stat=[0, STAT_DATA_INVALID, STAT_SYNC_LOST][i])
               for i, c in enumerate(pmus)]
    out = enc.concentrate(samples, now=1.25)
    assert len(out) == 1
    f = fr.decode(out[0], enc.cfg)
    assert isinstance(f, fr.DataFrame) and len(f.blocks) == 3
    assert f.stamp.soc == 1 and f.stamp.fraction == 250_000
    got = Decoder(smap, fps=60).samples(f, enc.cfg)
    st = enc.cfg.stations[0]
    if fmt == "float":
        tol = {"f": 1e-5, "r": 1e-6, "vm": 1e-6, "va": 1e-6, "p": 1e-4}
    else:
        tol = {"f": 0.0005, "r": 0.005, "vm": fr.phunit_scale(st.phunit[0]),
               "va": 0.5e-4 + (1e-4 if not polar else 0), "p": fr.anunit_scale(st.anunit[0])}
    for s, g in zip(samples, got, strict=True):
        assert g.pmu_id == s.pmu_id and g.bus == s.bus and g.seq == 75
        assert abs(g.stamp - 1.25) < 1e-6
        assert abs(g.frequency - s.frequency) <= tol["f"]
        assert abs(g.rocof - s.rocof) <= tol["r"]
        assert abs(g.vm - s.vm) <= tol["vm"]
        assert abs(g.va - s.va) <= tol["va"]
        np.testing.assert_allclose(g.flows, s.flows, atol=tol["p"])
        assert g.flow_ids == s.flow_ids
        assert g.stat & 0xF000 == s.stat & 0xF000
    # one PMU per stream: FRACSEC says the PMU lost sync
    one = fr.decode(enc.single(samples[2]), enc.pmu_cfgs["pmu3"])
    assert one.idcode == 3 and one.stamp.time_quality == fr.MTQ_FAULT
    assert Decoder(smap, 60).samples(one, enc.pmu_cfgs["pmu3"])[0].stat & STAT_SYNC_LOST


def test_int16_freq_is_deviation_in_mhz_and_nan_travels():
    s = fr.StationConfig("X", 1, 0, ["V"], ["A"], [], [100], [(1 << 24) | 1000], [], 60.0)
    cfg = fr.ConfigFrame(1, [s], 60)
    b = fr.DataBlock(0, [(math.nan, math.nan)], 59.875, 1.5, [math.nan], [])
    raw = fr.encode_data(fr.DataFrame(1, fr.Stamp(5, 0), [b]), cfg)
    freq, dfreq = struct.unpack_from("!hh", raw, fr.HEADER_SIZE + 2 + 4)
    assert freq == -125 and dfreq == 150  # mHz from FNOM; Hz/s * 100
    back = fr.decode(raw, cfg).blocks[0]
    assert back.freq == pytest.approx(59.875) and back.rocof == pytest.approx(1.5)
    assert math.isnan(back.phasors[0][0]) and math.isnan(back.analogs[0])


def test_clipped_value_sets_data_modified():
    pmus = _pmus(1, 1)
    smap = StreamMap.for_pmus(pmus, format="int16", flow_max_mw=100.0)
    enc = Encoder(smap, fps=60)
    s = _sample(pmus[0])
    s.flows = np.array([1e4])
    f = fr.decode(enc.single(s), enc.pmu_cfgs["pmu1"])
    assert f.blocks[0].stat & fr.STAT_DATA_MODIFIED


def test_header_and_command_roundtrip():
    h = fr.HeaderFrame(77, "TAC plant, 3 PMUs", fr.Stamp(100, 5, 0))
    raw = fr.encode_header(h)
    assert raw[1] == 0x12 and fr.decode(raw) == h
    for cmd in (fr.CMD_DATA_OFF, fr.CMD_DATA_ON, fr.CMD_SEND_HDR, fr.CMD_SEND_CFG1,
                fr.CMD_SEND_CFG2):
        c = fr.CommandFrame(77, cmd, fr.Stamp(1, 2, 3))
        raw = fr.encode_command(c)
        assert raw[1] == 0x42 and len(raw) == 18
        assert fr.decode(raw) == c


def test_stamp_fracsec_time_quality_bits():
    st = fr.Stamp(10, 123456, time_quality=0xB, leap=0b101)
    assert st.fracsec() == (0b101 << 28) | (0xB << 24) | 123456
    assert fr.Stamp.of_fracsec(10, st.fracsec()) == st
    assert fr.Stamp.at(2.9999999999, 1_000_000) == fr.Stamp(3, 0)


def test_stat_mapping_both_ways():
    w = stat_word(STAT_SYNC_LOST | STAT_SORT_BY_ARRIVAL, time_quality=2, modified=True)
    assert w & fr.STAT_PMU_NOT_SYNC and w & fr.STAT_SORT_BY_ARRIVAL and w & fr.STAT_DATA_MODIFIED
    assert (w & fr.STAT_TIME_QUALITY_MASK) >> 6 == 7  # lost sync: unknown time quality
    assert (stat_word(0, 2) & fr.STAT_TIME_QUALITY_MASK) >> 6 == 2
    assert tac_stat(0x8000) == STAT_DATA_INVALID
    assert tac_stat(7 << 6) & STAT_SYNC_LOST
    assert tac_stat(0, fr.MTQ_FAULT) & STAT_SYNC_LOST
    assert tac_stat(1 << 6) == 1 << 6


def test_concentrator_marks_absent_pmus_and_decoder_skips_them():
    pmus = _pmus()
    smap = StreamMap.for_pmus(pmus)
    enc = Encoder(smap, fps=60, wait_s=0.05)
    assert enc.concentrate([_sample(pmus[0], t=1.0)], now=1.0) == []
    out = enc.concentrate([_sample(pmus[1], t=1.0)], now=1.06)
    assert len(out) == 1 and enc.absent == 1
    f = fr.decode(out[0], enc.cfg)
    assert f.blocks[2].stat & fr.STAT_DATA_ERROR_MASK == fr.STAT_ABSENT
    got = Decoder(smap, 60).samples(f, enc.cfg)
    assert [s.pmu_id for s in got] == ["pmu1", "pmu2"]
    # a sample of a slot already sent is late, dropped
    assert enc.concentrate([_sample(pmus[2], t=1.0)], now=1.1) == [] and enc.late == 1


def test_block_sample_helpers_missing_channel_is_nan():
    pmus = _pmus(1, 2)
    smap = StreamMap.for_pmus(pmus)
    st = smap.station(smap.pmus[0])
    s = _sample(pmus[0])
    s.flow_ids, s.flows = s.flow_ids[:1], s.flows[:1]
    b = block_of(s, smap.pmus[0], st)
    assert math.isnan(b.analogs[1])
    back = sample_of(b, st, smap.pmus[0], 1.0, 60)
    assert back.flow_ids == tuple(pmus[0].flows) and math.isnan(back.flows[1])


# -- bad input ---------------------------------------------------------------------------------

def _cfg_and_data():
    pmus = _pmus()
    enc = Encoder(StreamMap.for_pmus(pmus), fps=60)
    data = enc.concentrate([_sample(c) for c in pmus], now=2.0)[0]
    return enc, enc.config(), data


def test_bad_crc():
    enc, cfg, data = _cfg_and_data()
    bad = data[:20] + bytes([data[20] ^ 0xFF]) + data[21:]
    with pytest.raises(fr.CrcError, match="CRC 0x"):
        fr.decode(bad, enc.cfg)
    rd = FrameReader()
    out = rd.feed(cfg + bad + data)
    assert [type(x) for x in out] == [fr.ConfigFrame, fr.CrcError, fr.DataFrame]


def test_wrong_sync():
    enc, cfg, data = _cfg_and_data()
    with pytest.raises(fr.SyncError, match="not 0xAA"):
        fr.decode(b"\x55" + data[1:], enc.cfg)
    with pytest.raises(fr.SyncError, match="no frame type"):
        fr.decode(data[:1] + b"\x72" + data[2:], enc.cfg)
    with pytest.raises(fr.SyncError, match="version 3"):
        fr.decode(data[:1] + b"\x03" + data[2:], enc.cfg)
    out = FrameReader().feed(b"garbage!" + cfg + data)
    assert [type(x) for x in out] == [fr.SyncError, fr.ConfigFrame, fr.DataFrame]
    assert "8 bytes" in str(out[0])


def test_truncated_frame():
    enc, cfg, data = _cfg_and_data()
    with pytest.raises(fr.TruncatedFrame, match="truncated"):
        fr.decode(data[:-5], enc.cfg)
    with pytest.raises(fr.TruncatedFrame):
        fr.decode(data[:3])
    rd = FrameReader()
    out = rd.feed(cfg + data[:30] + data)  # a frame cut short by the next one
    assert [type(x) for x in out] == [fr.ConfigFrame, fr.TruncatedFrame, fr.DataFrame]
    assert "cut short" in str(out[1])
    assert rd.feed(data[:10]) == []  # waits for the rest
    e = rd.close()
    assert isinstance(e, fr.TruncatedFrame) and "10 bytes" in str(e)


def test_framesize_and_no_config_and_mismatch():
    enc, cfg, data = _cfg_and_data()
    with pytest.raises(fr.FrameSizeError, match="below"):
        fr.decode(data[:2] + b"\x00\x05" + data[4:])
    with pytest.raises(fr.NoConfig, match="before any configuration"):
        fr.decode(data)
    other = Encoder(StreamMap.for_pmus(_pmus(2)), fps=60).cfg
    other.idcode = enc.cfg.idcode
    with pytest.raises(fr.ConfigMismatch, match="makes it"):
        fr.decode(data, other)
    out = FrameReader().feed(data)
    assert isinstance(out[0], fr.NoConfig)


def test_config_change_mid_stream_is_refused_and_old_kept():
    pmus = _pmus()
    enc = Encoder(StreamMap.for_pmus(pmus), fps=60)
    enc2 = Encoder(StreamMap.for_pmus(pmus), fps=60, cfgcnt=1)
    rd = FrameReader()
    data = enc.concentrate([_sample(c) for c in pmus], now=2.0)[0]
    out = rd.feed(enc.config() + data + enc2.config() + data)
    assert [type(x) for x in out] == [fr.ConfigFrame, fr.DataFrame, fr.ConfigChanged,
                                      fr.DataFrame]
    assert "CFGCNT [0, 0, 0] -> [1, 1, 1]" in str(out[2])
    assert rd.cfg.stations[0].cfgcnt == 0 and rd.errors == {"config_changed": 1}
    # the same configuration again is no change
    assert isinstance(rd.feed(enc.config())[0], fr.ConfigFrame)


def test_data_rate_not_the_case_is_refused():
    enc = Encoder(StreamMap.for_pmus(_pmus()), fps=30)
    out = FrameReader(expected_fps=60).feed(enc.config())
    assert isinstance(out[0], fr.DataRateMismatch)
    assert "DATA_RATE 30" in str(out[0]) and "60 fps" in str(out[0])


def test_reserved_format_bits_and_cfg3():
    s = fr.StationConfig("X", 1, 0x10, [], [], [], [], [], [], 60.0)
    raw = fr.encode_config(fr.ConfigFrame(1, [s], 60))
    with pytest.raises(fr.C37Error, match="reserved"):
        fr.decode(raw)
    cfg3 = fr._wrap(fr.TYPE_CFG3, 2, 1, fr.Stamp(), b"\x00" * 8)
    with pytest.raises(fr.UnknownFrame, match="CFG-3"):
        fr.decode(cfg3)


def test_random_bytes_never_raise_from_the_reader():
    rng = np.random.default_rng(1)
    enc, cfg, data = _cfg_and_data()
    rd = FrameReader()
    for _ in range(200):
        blob = bytearray(cfg + data)
        for _ in range(3):
            blob[int(rng.integers(0, len(blob)))] = int(rng.integers(0, 256))
        for item in rd.feed(bytes(blob) + rng.integers(0, 256, 7, dtype=np.uint8).tobytes()):
            assert isinstance(item, (fr.C37Error, fr.ConfigFrame, fr.DataFrame, fr.HeaderFrame,
                                     fr.CommandFrame))
