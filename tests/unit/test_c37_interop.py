"""Interoperability with an independent IEEE C37.118.2 implementation: pyc37 (PyPI, a fork of
pyPMU). Its PDC reads our server's header, CFG-2 and data frames, and the values equal ours
within the frame's number format; its PMU class serves a recorded event that our client reads.

pyc37's readings are taken raw where it scales on its own (it multiplies a 16-bit polar
angle by PHUNIT too): the test applies the standard's scaling to the integers it decoded. pyc37
takes a float FREQ for a deviation from FNOM in Hz (it refuses one outside +-32.767), where
C37.118.2-2011 has the actual frequency in Hz (as TAC sends it, and openPDC reads it): with
pyc37, FREQ/DFREQ travel as 16-bit integers (mHz from FNOM; Hz/s * 100), the phasors and
analogs as floats or 16-bit integers."""

from __future__ import annotations

import logging
import math
import threading
import time

import numpy as np
import pytest

from tac.c37 import frames as fr
from tac.c37.mapping import PmuChannels, StreamMap
from tac.c37.stream import Decoder, Encoder
from tac.c37.tcp import Client, Server
from tac.pmu import STAT_DATA_INVALID, PmuSample
from tac.pmu.synthetic import SyntheticGrid

pyc37_frame = pytest.importorskip("pyc37.frame")
pyc37_pdc = pytest.importorskip("pyc37.pdc")
logging.getLogger("pyc37.pdc").setLevel(logging.WARNING)
logging.getLogger("pyc37.pmu").setLevel(logging.WARNING)


def _wait(cond, timeout=10.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if cond():
            return True
        time.sleep(0.01)
    return False


def test_crc_agrees_with_pyc37():
    c = pyc37_frame.CommandFrame(7734, "start")
    raw = c.convert2bytes()
    assert fr.crc16(raw[:-2]) == int.from_bytes(raw[-2:], "big")
    back = fr.decode(raw)
    assert back.idcode == 7734 and back.command == fr.CMD_DATA_ON


@pytest.mark.parametrize("fmt", ["float", "int16"])
def test_pyc37_pdc_reads_our_concentrated_stream(fmt):
    grid = SyntheticGrid(n_pmus=3, flows_per_pmu=2, seed=3)
    pmus = grid.pmu_configs()
    smap = StreamMap.for_pmus(pmus, format=fmt, freq_format="int16")
    enc = Encoder(smap, fps=60)
    srv = Server(enc.cfg, fr.HeaderFrame(enc.cfg.idcode, "TAC test plant"), port=0,
                 say=lambda lvl, s: None)
    sent: list[list[PmuSample]] = []
    pdc = pyc37_pdc.Pdc(pdc_id=7, pmu_ip="127.0.0.1", pmu_port=srv.port)
    try:
        pdc.run()
        header = pdc.get_header()
        assert "TAC test plant" in header.get_header()  # pyc37 gives str(bytes)
        cfg = pdc.get_config("cfg2")
        assert cfg.get_num_pmu() == 3 and cfg.get_data_rate() == 60
        assert list(cfg.get_stream_id_code()) == [p.idcode for p in smap.pmus]
        assert [n.strip() for n in cfg.get_station_name()] == ["pmu0", "pmu1", "pmu2"]
        assert [c.strip() for c in cfg.get_channel_names()[0]] == ["V1", "P 1-1010", "P 1-1011"]
        pdc.start()
        assert _wait(lambda: srv.streaming == 1)
        k0 = 120
        frames = []
        for k in range(k0, k0 + 10):
            t = k / 60
            truth = grid.truth(t)
            batch = [PmuSample(pmu_id=c.pmu_id, seq=k, bus=c.bus, stamp=t,
                               frequency=truth[c.pmu_id].frequency, rocof=truth[c.pmu_id].rocof,
                               vm=truth[c.pmu_id].vm, va=truth[c.pmu_id].va,
                               flow_ids=tuple(c.flows), flows=np.asarray(truth[c.pmu_id].flows),
                               stat=STAT_DATA_INVALID if (k, i) == (k0 + 3, 1) else 0)
                     for i, c in enumerate(pmus)]
            sent.append(batch)
            # pyc37's PDC takes one frame per recv(): a frame at a time, read before the next
            for data in enc.concentrate(batch, now=t):
                srv.send(data)
                frames.append(pdc.get())
    finally:
        pdc.quit()
        srv.stop()
    for k, (f, batch) in enumerate(zip(frames, sent, strict=True)):
        assert isinstance(f, pyc37_frame.DataFrame)
        soc, (count, *_rest) = f.get_soc(), f.get_frasec()
        assert abs(soc + count / cfg.get_time_base() - (k0 + k) / 60) < 1e-6
        phasors = f.get_phasors(convert2polar=False)
        freqs, dfreqs, analogs = f.get_freq(), f.get_dfreq(), f.get_analog()
        stats = f.get_stat()
        for i, s in enumerate(batch):
            st = enc.cfg.stations[i]
            mag, ang = phasors[i][0]
            if fmt == "float":
                assert mag == pytest.approx(s.vm, abs=1e-6) and ang == pytest.approx(s.va, abs=1e-6)
                np.testing.assert_allclose(analogs[i], s.flows, rtol=1e-6)
            else:  # the standard's scaling of pyc37's raw integers
                ph_scale = fr.phunit_scale(st.phunit[0])
                assert abs(mag * ph_scale - s.vm) <= ph_scale / 2 + 1e-12
                assert abs(ang * 1e-4 - s.va) <= 0.5e-4 + 1e-12
                an_scale = fr.anunit_scale(st.anunit[0])
                np.testing.assert_allclose(np.asarray(analogs[i]) * an_scale, s.flows,
                                           atol=an_scale / 2 + 1e-9)
            assert abs(freqs[i] - (s.frequency - 60.0) * 1000) <= 0.5 + 1e-9  # mHz
            assert abs(dfreqs[i] - s.rocof * 100) <= 0.5 + 1e-9
            measurement_status, sync = stats[i][0], stats[i][1]
            if s.stat & STAT_DATA_INVALID:
                assert measurement_status != "ok"
            else:
                assert measurement_status == "ok" and sync is True


def _pyc37_cfg(rate, fmt):
    # one PMU, ID code 7734: a voltage phasor, one analog (MW), 16-bit integer FREQ/DFREQ
    return pyc37_frame.ConfigFrame2(
        7734, 1_000_000, 1, "BENCH PMU", 7734, fmt, 1, 1, 0, ["VA", "P_LINE"],
        [(1, "v")], [(1, "pow")], [], 60, 0, rate)


def test_our_client_reads_a_pyc37_pmu_streaming_a_recorded_event():
    pyc37_pmu = pytest.importorskip("pyc37.pmu")
    grid = SyntheticGrid(n_pmus=1, flows_per_pmu=1, seed=5, fault_at=0.2)
    fps = 30
    t = np.arange(0, 1.0, 1 / fps)
    event = [grid.truth(x)["pmu0"] for x in t]  # the recorded event
    fmt = (True, True, True, False)  # polar, float phasors, float analogs, 16-bit FREQ/DFREQ
    pmu = pyc37_pmu.Pmu(pmu_id=7734, data_rate=fps, port=0, ip="127.0.0.1")
    pmu.logger.setLevel(logging.WARNING)
    pmu.set_configuration(_pyc37_cfg(fps, fmt))
    pmu.set_header("a pyc37 PMU")
    # pyc37 binds in run(); port 0 there gives a free port, read back from its socket
    pmu.run()
    port = pmu.socket.getsockname()[1]
    smap = StreamMap(pmus=[PmuChannels(pmu_id="pmu9", bus=9, idcode=7734, phasor="VA",
                                       flows={"9-10": "P_LINE"})])
    dec = Decoder(smap, fps=fps)
    got: list[PmuSample] = []
    errors, headers = [], []
    lock = threading.Lock()

    def on_data(f, c):
        with lock:
            got.extend(dec.samples(f, c))

    cli = Client("127.0.0.1", port, on_data=on_data, on_error=errors.append,
                 on_header=headers.append, expected_fps=fps, say=lambda lvl, s: None)
    try:
        cli.start()
        assert _wait(lambda: cli.connected.is_set())
        assert dec.check_config(cli.cfg) == ([], [])
        time.sleep(0.3)  # its handler process turns data on
        for x in event:
            freq_mhz = int(round((x.frequency - 60.0) * 1000))
            dfreq = int(round(x.rocof * 100))
            pmu.send(pyc37_frame.DataFrame(
                7734, ("ok", True, "timestamp", False, False, False, 0, "<10", 0),
                [(float(x.vm), float(x.va))], freq_mhz, dfreq, [float(x.flows[0])], [],
                pmu.cfg2))
            time.sleep(1 / fps)
        assert _wait(lambda: len(got) >= len(event) // 2, timeout=15)
    finally:
        cli.stop()
        pmu.stop()
    assert errors == [] and headers == ["a pyc37 PMU"]
    with lock:
        n = len(got)
        assert n >= len(event) // 2
        # the frames sent before its handler turned data on are not sent: match each sample
        # to its report of the event by the flow (distinct at every report), in order
        idx = [int(np.argmin([abs(s.flows[0] - x.flows[0]) for x in event])) for s in got]
        assert idx == sorted(idx) and len(set(idx)) == n
        for s, j in zip(got, idx, strict=True):
            x = event[j]
            assert s.pmu_id == "pmu9" and s.bus == 9 and s.flow_ids == ("9-10",)
            # float phasors and analog (single precision), FREQ in mHz, DFREQ Hz/s * 100
            assert abs(s.vm - x.vm) < 1e-6 and abs(s.va - x.va) < 1e-6
            assert abs(s.frequency - x.frequency) <= 0.0005 + 1e-9
            assert abs(s.rocof - x.rocof) <= 0.005 + 1e-9
            assert math.isclose(s.flows[0], x.flows[0], rel_tol=1e-6)
            assert s.stat & 0xE000 == 0
