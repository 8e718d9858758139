"""tac.c37.tcp over loopback: command frames answered, data on/off, a concentrated stream read
back by our client, reconnect with backoff (said in the log), bad bytes reported, clean stop."""

from __future__ import annotations

import logging
import socket
import threading
import time

import numpy as np

from tac.c37 import frames as fr
from tac.c37.mapping import StreamMap
from tac.c37.stream import Decoder, Encoder
from tac.c37.tcp import Client, Server
from tac.pmu import PmuConfig, PmuSample


def _pmus(n=4):
    return [PmuConfig(pmu_id=f"pmu{b}", bus=b, flows=[f"{b}-{b + 10}"]) for b in range(1, n + 1)]


def _samples(pmus, k, fps=60):
    t = k / fps
    return [PmuSample(pmu_id=c.pmu_id, seq=k, bus=c.bus, stamp=t, frequency=60 + 0.001 * k,
                      rocof=0.01 * i, vm=1.0, va=0.1 * i, flow_ids=tuple(c.flows),
                      flows=np.array([100.0 + k]), stat=0) for i, c in enumerate(pmus)]


def _wait(cond, timeout=5.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if cond():
            return True
        time.sleep(0.01)
    return False


class Log:
    def __init__(self):
        self.lines: list[tuple[int, str]] = []
        self.lock = threading.Lock()

    def __call__(self, level, text):
        with self.lock:
            self.lines.append((level, text))

    def has(self, s):
        with self.lock:
            return any(s in t for _, t in self.lines)


def test_server_client_roundtrip_and_commands():
    pmus = _pmus()
    smap = StreamMap.for_pmus(pmus)
    enc = Encoder(smap, fps=60)
    slog, clog = Log(), Log()
    srv = Server(enc.cfg, fr.HeaderFrame(enc.cfg.idcode, "hello"), port=0, say=slog)
    got, headers, cfgs = [], [], []
    dec = Decoder(smap, fps=60)
    cli = Client("127.0.0.1", srv.port, on_data=lambda f, c: got.extend(dec.samples(f, c)),
                 on_config=cfgs.append, on_header=headers.append, expected_fps=60, say=clog)
    try:
        cli.start()
        assert _wait(lambda: srv.streaming == 1)
        for k in range(30):
            for data in enc.concentrate(_samples(pmus, k), now=k / 60):
                srv.send(data)
        assert _wait(lambda: len(got) == 30 * 4)
        assert headers == ["hello"] and len(cfgs) == 1
        assert cfgs[0].layout() == enc.cfg.layout()
        assert [s.seq for s in got[::4]] == list(range(30))
        assert got[-1].flows[0] == 129.0 and abs(got[-1].frequency - 60.029) < 1e-4
        assert cli.errors == {}
        assert slog.has("data on")
    finally:
        cli.stop()
        srv.stop()
    assert not cli._thread.is_alive()
    assert srv.clients == 0


def test_client_reconnects_with_backoff_and_says_so():
    pmus = _pmus(2)
    enc = Encoder(StreamMap.for_pmus(pmus), fps=60)
    # a free port with nothing on it
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    clog = Log()
    cli = Client("127.0.0.1", port, on_data=lambda f, c: None, say=clog, backoff_s=0.05,
                 backoff_max_s=0.2).start()
    try:
        assert _wait(lambda: cli.reconnects >= 3)
        assert clog.has("cannot connect") and clog.has("reconnecting in")
        srv = Server(enc.cfg, port=port, say=Log())
        try:
            assert _wait(lambda: srv.streaming == 1)
            assert cli.connects == 1
            # the server goes away: the client says so and comes back when it is up again
            srv.stop()
            assert _wait(lambda: clog.has("closed the connection") or clog.has("connection lost"))
            srv = Server(enc.cfg, port=port, say=Log())
            assert _wait(lambda: srv.streaming == 1)
            assert cli.connects == 2
        finally:
            srv.stop()
    finally:
        cli.stop()
    assert not cli._thread.is_alive()


def test_data_off_stops_the_stream_and_bad_bytes_are_reported_to_the_server():
    enc = Encoder(StreamMap.for_pmus(_pmus(1)), fps=60)
    errors = []
    srv = Server(enc.cfg, port=0, say=Log(), on_error=lambda who, e: errors.append(e))
    try:
        c = socket.create_connection(("127.0.0.1", srv.port))
        c.sendall(fr.encode_command(fr.CommandFrame(1, fr.CMD_SEND_CFG1)))
        c.settimeout(2)
        raw = c.recv(4096)
        assert fr.decode(raw).cfg_type == fr.TYPE_CFG1
        c.sendall(fr.encode_command(fr.CommandFrame(1, fr.CMD_DATA_ON)))
        assert _wait(lambda: srv.streaming == 1)
        c.sendall(fr.encode_command(fr.CommandFrame(1, fr.CMD_DATA_OFF)))
        assert _wait(lambda: srv.streaming == 0)
        bad = bytearray(fr.encode_command(fr.CommandFrame(1, fr.CMD_DATA_ON)))
        bad[-1] ^= 1
        c.sendall(bytes(bad))
        assert _wait(lambda: errors) and isinstance(errors[0], fr.CrcError)
        assert srv.streaming == 0
        c.close()
        assert _wait(lambda: srv.clients == 0)
    finally:
        srv.stop()


def test_client_refuses_a_data_rate_not_the_case_and_reconnects():
    enc = Encoder(StreamMap.for_pmus(_pmus(1)), fps=30)
    srv = Server(enc.cfg, port=0, say=Log())
    errs = []
    clog = Log()
    cli = Client("127.0.0.1", srv.port, on_data=lambda f, c: None, on_error=errs.append,
                 expected_fps=60, say=clog, backoff_s=0.05).start()
    try:
        assert _wait(lambda: len(errs) >= 2)
        assert all(isinstance(e, fr.DataRateMismatch) for e in errs)
        assert clog.has("configuration refused") and cli.reconnects >= 1
    finally:
        cli.stop()
        srv.stop()


def test_logging_default_say(caplog):
    enc = Encoder(StreamMap.for_pmus(_pmus(1)), fps=60)
    with caplog.at_level(logging.INFO, logger="tac.c37"):
        srv = Server(enc.cfg, port=0)
        srv.stop()
    assert "serving ID code" in caplog.text
