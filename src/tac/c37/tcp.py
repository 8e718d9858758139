"""C37.118.2 over TCP, ROS-free, on threads.

:class:`Server`: a PMU's or PDC's end. It accepts any number of clients and answers their command
frames (data on / off, send CFG-1 / CFG-2, send the header); :meth:`Server.send` puts a data
frame on every client that turned data on. A client too slow to take a frame within
``send_timeout_s`` is closed (said in the log); the others are not held up beyond that.

:class:`Client`: a PDC's end. It connects, asks for CFG-2, turns data on once the CFG is in and
hands every frame (or the reason a frame was dropped) to its callbacks. A refused connection, a
peer that closes, or a refused configuration (data rate, change mid-stream) makes it reconnect
with exponential backoff (``backoff_s`` doubling up to ``backoff_max_s``), saying so in the log.

Both stop cleanly: :meth:`stop` closes the sockets and joins the threads.
"""

from __future__ import annotations

import logging
import socket
import threading
import time
from collections.abc import Callable

from tac.c37 import frames as fr
from tac.c37.stream import FrameReader

log = logging.getLogger("tac.c37")

Say = Callable[[int, str], None]  #: (logging level, text)
COMMAND_GAP_S = 0.05  #: between two command frames the client sends in a row


def _say_log(level: int, text: str) -> None:
    log.log(level, text)


class _Peer:
    def __init__(self, sock: socket.socket, addr) -> None:
        self.sock, self.addr = sock, addr
        self.streaming = False
        self.lock = threading.Lock()
        self.alive = True
        self.thread: threading.Thread | None = None

    @property
    def name(self) -> str:
        return f"{self.addr[0]}:{self.addr[1]}"


class Server:
    """Serves one stream (its CFG and header given as frames) on ``host:port`` (0: any free
    port; :attr:`port` says which)."""

    def __init__(self, cfg: fr.ConfigFrame, header: fr.HeaderFrame | None = None,
                 host: str = "127.0.0.1", port: int = 4712, say: Say = _say_log,
                 send_timeout_s: float = 1.0, on_error: Callable[[str, fr.C37Error], None] | None
                 = None, name: str = "c37 server") -> None:
        self.cfg, self.say, self.send_timeout_s, self.name = cfg, say, send_timeout_s, name
        self._cfg2 = fr.encode_config(cfg)
        cfg1 = fr.ConfigFrame(cfg.idcode, cfg.stations, cfg.data_rate, cfg.time_base, cfg.stamp,
                              fr.TYPE_CFG1, cfg.version)
        self._cfg1 = fr.encode_config(cfg1)
        self._header = fr.encode_header(header or fr.HeaderFrame(cfg.idcode, name))
        self.on_error = on_error
        self._peers: list[_Peer] = []
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self.sent = 0  #: data frames put on sockets (one per client)
        self.commands = 0
        self.lsock = socket.create_server((host, port), reuse_port=False)
        self.lsock.settimeout(0.2)
        self.host, self.port = self.lsock.getsockname()[:2]
        self._accept = threading.Thread(target=self._accept_loop, name=f"{name} accept", daemon=True)
        self._accept.start()
        say(logging.INFO, f"{name}: serving ID code {cfg.idcode} ({len(cfg.stations)} PMUs, "
                          f"{cfg.data_rate} fps) on {self.host}:{self.port}")

    @property
    def clients(self) -> int:
        with self._lock:
            return len(self._peers)

    @property
    def streaming(self) -> int:
        with self._lock:
            return sum(p.streaming for p in self._peers)

    def _accept_loop(self) -> None:
        while not self._stop.is_set():
            try:
                sock, addr = self.lsock.accept()
            except TimeoutError:
                continue
            except OSError:
                break
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            sock.settimeout(self.send_timeout_s)
            p = _Peer(sock, addr)
            with self._lock:
                self._peers.append(p)
            self.say(logging.INFO, f"{self.name}: client {p.name} connected")
            p.thread = threading.Thread(target=self._peer_loop, args=(p,), daemon=True,
                                        name=f"{self.name} {p.name}")
            p.thread.start()

    def _peer_loop(self, p: _Peer) -> None:
        reader = FrameReader()
        why = "closed the connection"
        while not self._stop.is_set() and p.alive:
            try:
                data = p.sock.recv(4096)
            except TimeoutError:
                continue
            except OSError as exc:
                why = f"connection error: {exc}"
                break
            if not data:
                break
            for item in reader.feed(data):
                if isinstance(item, fr.C37Error):
                    self.say(logging.WARNING, f"{self.name}: from {p.name}: {item}")
                    if self.on_error is not None:
                        self.on_error(p.name, item)
                elif isinstance(item, fr.CommandFrame):
                    self._command(p, item)
                else:
                    self.say(logging.WARNING, f"{self.name}: from {p.name}: a "
                                              f"{type(item).__name__} where commands are expected")
        self._drop(p, why)

    def _command(self, p: _Peer, c: fr.CommandFrame) -> None:
        self.commands += 1
        reply = {fr.CMD_SEND_CFG2: self._cfg2, fr.CMD_SEND_CFG1: self._cfg1,
                 fr.CMD_SEND_HDR: self._header}.get(c.command)
        if c.command == fr.CMD_DATA_ON:
            p.streaming = True
            self.say(logging.INFO, f"{self.name}: {p.name}: data on")
        elif c.command == fr.CMD_DATA_OFF:
            p.streaming = False
            self.say(logging.INFO, f"{self.name}: {p.name}: data off")
        elif reply is not None:
            self._write(p, reply)
        else:
            self.say(logging.WARNING, f"{self.name}: {p.name}: {c.name} not served")

    def _write(self, p: _Peer, data: bytes) -> bool:
        try:
            with p.lock:
                p.sock.sendall(data)
            return True
        except OSError as exc:
            self._drop(p, f"send failed ({exc or 'timed out'})")
            return False

    def _drop(self, p: _Peer, why: str) -> None:
        with self._lock:
            if p not in self._peers:
                return
            self._peers.remove(p)
        p.alive = False
        try:
            p.sock.close()
        except OSError:
            pass
        if not self._stop.is_set():
            self.say(logging.INFO, f"{self.name}: client {p.name} gone: {why}")

    def send(self, data: bytes) -> int:
        """Put a frame on every streaming client; how many took it."""
        with self._lock:
            peers = [p for p in self._peers if p.streaming]
        n = sum(self._write(p, data) for p in peers)
        self.sent += n
        return n

    def stop(self) -> None:
        self._stop.set()
        try:
            self.lsock.close()
        except OSError:
            pass
        self._accept.join(timeout=2)
        with self._lock:
            peers = list(self._peers)
        for p in peers:
            try:
                p.sock.shutdown(socket.SHUT_RDWR)
            except OSError:
                pass
            self._drop(p, "server stopped")
            if p.thread is not None:
                p.thread.join(timeout=2)


class Client:
    """Reads a C37.118.2 server at ``host:port``. Callbacks (on the client's thread):
    ``on_config(cfg)`` when a CFG-2 is taken, ``on_data(frame, cfg)`` per data frame,
    ``on_error(err)`` per frame dropped (:class:`~tac.c37.frames.C37Error`, the reason),
    ``on_header(text)``. ``expected_fps``: a CFG at another data rate is refused."""

    def __init__(self, host: str, port: int, on_data, on_error=None, on_config=None,
                 on_header=None, expected_fps: float | None = None, idcode: int = 1,
                 say: Say = _say_log, backoff_s: float = 0.5, backoff_max_s: float = 10.0,
                 connect_timeout_s: float = 2.0, cfg_timeout_s: float = 3.0,
                 ask_header: bool = True, name: str = "c37 client") -> None:
        self.host, self.port, self.name = host, port, name
        self.on_data, self.on_error, self.on_config, self.on_header = (on_data, on_error,
                                                                       on_config, on_header)
        self.expected_fps, self.idcode, self.say = expected_fps, idcode, say
        self.backoff_s, self.backoff_max_s = backoff_s, backoff_max_s
        self.connect_timeout_s, self.cfg_timeout_s, self.ask_header = (connect_timeout_s,
                                                                       cfg_timeout_s, ask_header)
        self.cfg: fr.ConfigFrame | None = None
        self.connects = 0
        self.reconnects = 0
        self.frames = 0
        self.errors: dict[str, int] = {}
        self.connected = threading.Event()
        self._stop = threading.Event()
        self._sock: socket.socket | None = None
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)

    def start(self) -> Client:
        self._thread.start()
        return self

    def _cmd(self, sock: socket.socket, command: int) -> None:
        sock.sendall(fr.encode_command(fr.CommandFrame(self.idcode, command,
                                                       fr.Stamp.at(time.time(), 1_000_000))))

    def _error(self, e: fr.C37Error) -> None:
        self.errors[e.kind] = self.errors.get(e.kind, 0) + 1
        if self.on_error is not None:
            self.on_error(e)

    def _run(self) -> None:
        delay = self.backoff_s
        while not self._stop.is_set():
            try:
                why = self._session()
            except Exception as exc:  # a callback's bug: said, and the client goes on
                log.exception("c37 client session")
                why = (True, f"error in the client: {exc!r}")
            self.connected.clear()
            if self._stop.is_set():
                break
            if why[0]:  # was connected: start the backoff again
                delay = self.backoff_s
            self.reconnects += 1
            self.say(logging.WARNING, f"{self.name}: {self.host}:{self.port}: {why[1]}; "
                                      f"reconnecting in {delay:.2g} s")
            self._stop.wait(delay)
            delay = min(delay * 2, self.backoff_max_s)

    def _session(self) -> tuple[bool, str]:
        try:
            sock = socket.create_connection((self.host, self.port), timeout=self.connect_timeout_s)
        except OSError as exc:
            return False, f"cannot connect ({exc})"
        self._sock = sock
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        sock.settimeout(0.2)
        self.connects += 1
        reader = FrameReader(expected_fps=self.expected_fps)
        got_data = False
        try:
            self._cmd(sock, fr.CMD_SEND_CFG2)
            asked = time.monotonic()
            self.say(logging.INFO, f"{self.name}: connected to {self.host}:{self.port}, "
                                   f"asked for CFG-2")
            while not self._stop.is_set():
                try:
                    data = sock.recv(65536)
                except TimeoutError:
                    if reader.cfg is None and time.monotonic() - asked > self.cfg_timeout_s:
                        self._cmd(sock, fr.CMD_SEND_CFG2)
                        asked = time.monotonic()
                    continue
                if not data:
                    e = reader.close()
                    if e is not None:
                        self._error(e)
                    return got_data or reader.cfg is not None, "the server closed the connection"
                for item in reader.feed(data):
                    if isinstance(item, fr.C37Error):
                        self._error(item)
                        if isinstance(item, (fr.DataRateMismatch, fr.ConfigChanged)):
                            return True, f"configuration refused: {item}"
                    elif isinstance(item, fr.ConfigFrame):
                        if self.cfg is None or item.layout() != self.cfg.layout():
                            self.cfg = item
                            if self.on_config is not None:
                                self.on_config(item)
                        if not self.connected.is_set():
                            if self.ask_header:
                                self._cmd(sock, fr.CMD_SEND_HDR)
                                # apart: some PMUs read one command per recv() (pyc37 does)
                                self._stop.wait(COMMAND_GAP_S)
                            self._cmd(sock, fr.CMD_DATA_ON)
                            self.connected.set()
                    elif isinstance(item, fr.DataFrame):
                        got_data = True
                        self.frames += 1
                        self.on_data(item, reader.cfg)
                    elif isinstance(item, fr.HeaderFrame) and self.on_header is not None:
                        self.on_header(item.text)
            try:
                self._cmd(sock, fr.CMD_DATA_OFF)
            except OSError:
                pass
            return True, "stopped"
        except OSError as exc:
            return True, f"connection lost ({exc})"
        finally:
            self._sock = None
            try:
                sock.close()
            except OSError:
                pass

    def stop(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=3)
