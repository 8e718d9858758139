"""A minimal client of the Foxglove WebSocket protocol, written from the protocol's spec with
`websockets` (not the SDK): `tac bench view` and the tests connect with it to check what
`tac view` serves, as the Foxglove app would see it.

Protocol: subprotocol ``foxglove.sdk.v1`` (or the older ``foxglove.websocket.v1``); the server
sends JSON text ops (``serverInfo``, ``advertise``, ``unadvertise``, ...) and binary frames
(opcode 1: message data = uint32 subscription id, uint64 log time ns, payload; opcode 2: time =
uint64 ns, little-endian); the client sends ``subscribe`` / ``unsubscribe``. Payloads decode
with the channel's advertised schema: ``cdr`` + ``ros2msg`` through mcap-ros2-support's
dynamic decoder, ``json`` as JSON.
"""

from __future__ import annotations

import json
import socket
import struct
import time
from dataclasses import dataclass, field
from typing import Any

SUBPROTOCOLS = ("foxglove.sdk.v1", "foxglove.websocket.v1")
OP_MESSAGE, OP_TIME = 1, 2


@dataclass
class Received:
    channel: dict  #: the advertised channel (id, topic, encoding, schemaName, schema, ...)
    log_time_ns: int
    payload: bytes


@dataclass
class FoxgloveClient:
    url: str
    timeout: float = 10.0
    server_info: dict | None = None
    channels: dict[int, dict] = field(default_factory=dict)  #: advertised, by channel id
    time_ns: int | None = None  #: the server's last time op
    _subs: dict[int, int] = field(default_factory=dict)  #: subscription id -> channel id
    _decoders: dict[int, Any] = field(default_factory=dict)

    def connect(self, retry_s: float = 0.0) -> FoxgloveClient:
        """Open the connection; ``retry_s``: keep trying that long while it is refused (a
        server still starting)."""
        from websockets.sync.client import connect

        end = time.monotonic() + retry_s
        while True:
            try:
                self.ws = connect(self.url, subprotocols=list(SUBPROTOCOLS),
                                  open_timeout=self.timeout, max_size=None).__enter__()
                return self
            except ConnectionRefusedError:
                if time.monotonic() >= end:
                    raise
                time.sleep(0.2)

    def close(self) -> None:
        self.ws.close()

    def abort(self) -> None:
        """Drop the TCP connection with a reset, no close handshake (a client that crashed)."""
        sock = self.ws.socket
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, struct.pack("ii", 1, 0))
        sock.close()

    # -- receiving ----------------------------------------------------------------------------
    def _handle_text(self, text: str) -> None:
        msg = json.loads(text)
        op = msg.get("op")
        if op == "serverInfo":
            self.server_info = msg
        elif op == "advertise":
            for ch in msg["channels"]:
                self.channels[ch["id"]] = ch
        elif op == "unadvertise":
            for cid in msg["channelIds"]:
                self.channels.pop(cid, None)

    def poll(self, timeout: float) -> Received | None:
        """Handle frames for up to ``timeout`` s; the first message data frame, else None."""
        from websockets.exceptions import ConnectionClosed

        end = time.monotonic() + timeout
        while (left := end - time.monotonic()) > 0:
            try:
                frame = self.ws.recv(timeout=left)
            except TimeoutError:
                return None
            except ConnectionClosed:
                raise
            if isinstance(frame, str):
                self._handle_text(frame)
            elif frame[0] == OP_TIME:
                self.time_ns = struct.unpack_from("<Q", frame, 1)[0]
            elif frame[0] == OP_MESSAGE:
                sub, t = struct.unpack_from("<IQ", frame, 1)
                if sub in self._subs:
                    return Received(self.channels[self._subs[sub]], t, bytes(frame[13:]))
        return None

    def wait_for(self, cond, timeout: float) -> bool:
        """Handle frames until ``cond()`` holds (message data frames are dropped)."""
        end = time.monotonic() + timeout
        while not cond():
            if time.monotonic() >= end:
                return False
            self.poll(min(0.2, max(end - time.monotonic(), 0.0)))
        return True

    # -- subscribing --------------------------------------------------------------------------
    def subscribe(self, channel_ids) -> None:
        subs = []
        for cid in channel_ids:
            sid = len(self._subs) + 1
            self._subs[sid] = cid
            subs.append({"id": sid, "channelId": cid})
        self.ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))

    def channel(self, topic: str) -> dict | None:
        return next((c for c in self.channels.values() if c["topic"] == topic), None)

    def decode(self, rec: Received):
        """The payload as the channel's schema says: a dynamic ROS 2 message, or JSON."""
        ch = rec.channel
        if ch["encoding"] == "json":
            return json.loads(rec.payload)
        if ch["encoding"] != "cdr" or ch.get("schemaEncoding") != "ros2msg":
            raise ValueError(f"{ch['topic']}: cannot decode {ch['encoding']}")
        dec = self._decoders.get(ch["id"])
        if dec is None:
            from mcap_ros2._dynamic import generate_dynamic

            dec = self._decoders[ch["id"]] = generate_dynamic(
                ch["schemaName"], ch["schema"])[ch["schemaName"]]
        return dec(rec.payload)
