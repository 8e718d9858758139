"""rosbag2 bags of the TAC graph, through `rosbags` (pure Python; no ros2bag wheel exists).

* :class:`BagRecorder` subscribes (serialized, no deserialisation cost) to every tac topic and
  /clock, and writes an MCAP rosbag2 bag (metadata.yaml, version 9) stamped in the node's clock
  (sim time under use_sim_time), openable by `ros2 bag info` and Foxglove.
  Chunks are bounded so a SIGKILLed recorder loses at most its last chunk (see the class).
* :class:`BagPlayer` republishes a bag with its original timing (scaled by a rate factor),
  /clock included, so a lone node replays a run exactly as it saw it.
* :func:`reindex` (`tac bag reindex`) rebuilds metadata.yaml and the MCAP summary of a bag whose
  recorder died, from every complete record; it needs no rclpy.
"""

from __future__ import annotations

import importlib
import os
import shutil
import struct
import tempfile
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from rosbags.rosbag2 import Reader, StoragePlugin, Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from tac.errors import ArtifactError
from tac.runtime import topics
from tac_ros.workspace import install_prefix

if TYPE_CHECKING:
    from rclpy.node import Node

DEFAULT_PREFIXES = ("/grid/", "/supervisor/", "/coordinator/", "/ibr/", topics.CLOCK,
                    topics.DIAGNOSTICS)


def typestore():
    """Jazzy's standard types plus tac_msgs, registered from the installed .msg text."""
    store = get_typestore(Stores.ROS2_JAZZY)
    msg_dir = install_prefix() / "share" / "tac_msgs" / "msg"
    if not msg_dir.is_dir():
        raise ArtifactError(f"{msg_dir}: tac_msgs not built (run `make setup`)")
    types = {}
    for f in sorted(msg_dir.glob("*.msg")):
        types.update(get_types_from_msg(f.read_text(), f"tac_msgs/msg/{f.stem}"))
    store.register(types)
    return store


def message_class(type_name: str):
    """'tac_msgs/msg/PmuSample' -> the rclpy message class."""
    pkg, kind, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.{kind}"), name)


def _qos_for(topic: str):
    from tac_ros import qos

    if f"/{topics.pmu('')}" in topic or topic.endswith("/" + topics.PMU_BATCH):
        return qos.PMU
    if topic.endswith("/" + topics.DECISION):
        return qos.LATCHED
    return qos.RELIABLE


#: rosbags' MCAP writer closes a chunk once it holds this many (uncompressed) bytes; fixed there.
CHUNK_BYTES = 1 << 20
#: ... and the recorder closes and flushes the pending chunk this often (wall/steady seconds).
FLUSH_PERIOD_S = 1.0
#: a lossless player waits at most this long (wall s) for the readers' acks of one message
ACK_TIMEOUT_S = 5.0


def flush_chunk(writer: Writer) -> None:
    """Close `writer`'s pending MCAP chunk (if it holds messages) and hand it to the OS.

    Uses rosbags' McapWriter internals (``storage.chunk``, ``close_chunk``, ``bio``; rosbags
    0.11.9, pinned): its public API only closes chunks at 1 MiB and flushes at close."""
    st = writer.storage
    if st is None:
        return
    if st.chunk.msgs:
        st.close_chunk()
    st.bio.flush()


class BagRecorder:
    """Attach to `node`; call :meth:`discover` periodically (it is on a timer) and :meth:`close`.

    Crash bound: a chunk is written when it reaches :data:`CHUNK_BYTES` (1 MiB) or every
    `flush_period_s` (default 1 s, steady clock), whichever comes first, and flushed to the OS
    then; so a recorder killed with SIGKILL loses at most the messages of that last ~1 s / 1 MiB,
    and `tac bag reindex` recovers the rest."""

    def __init__(self, node: Node, path: str | Path, prefixes=DEFAULT_PREFIXES,
                 discover_period_s: float = 0.5, flush_period_s: float = FLUSH_PERIOD_S) -> None:
        from rclpy.clock import Clock, ClockType

        self.node, self.path, self.prefixes = node, Path(path), tuple(prefixes)
        self.store = typestore()
        self.writer = Writer(self.path, version=9, storage_plugin=StoragePlugin.MCAP)
        self.writer.open()
        self.conns: dict[str, object] = {}
        self.subs = []
        self.count = 0
        self._timer = node.create_timer(discover_period_s, self.discover)
        self._flush_timer = node.create_timer(flush_period_s, self.flush,
                                              clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.discover()

    def discover(self) -> None:
        for name, types in self.node.get_topic_names_and_types():
            if name in self.conns or not name.startswith(self.prefixes) or len(types) != 1:
                continue
            typ = types[0]
            try:
                cls = message_class(typ)
            except (ImportError, AttributeError, ValueError):
                continue
            self.conns[name] = self.writer.add_connection(name, typ, typestore=self.store)
            self.subs.append(self.node.create_subscription(
                cls, name, lambda data, n=name: self._write(n, data), _qos_for(name), raw=True))

    def wait_matched(self, topics_needed: list[str], timeout: float) -> bool:
        """Block (no spinning: DDS matches in its own threads) until the recorder subscribes to
        each of ``topics_needed`` and hears a publisher on it, so that nothing published after
        this is missed however slow the machine; False after ``timeout`` wall seconds."""
        end = time.monotonic() + timeout
        while True:
            self.discover()
            subs = {s.topic_name: s for s in self.subs}
            if all(t in subs and subs[t].get_publisher_count() > 0 for t in topics_needed):
                return True
            if time.monotonic() > end:
                return False
            time.sleep(0.02)

    def _write(self, topic: str, data: bytes) -> None:
        self.writer.write(self.conns[topic], self.node.get_clock().now().nanoseconds, data)
        self.count += 1

    def flush(self) -> None:
        """Write the pending chunk to disk now (also run every `flush_period_s`)."""
        flush_chunk(self.writer)

    def close(self) -> None:
        self.node.destroy_timer(self._timer)
        self.node.destroy_timer(self._flush_timer)
        for s in self.subs:
            self.node.destroy_subscription(s)
        self.writer.close()


@dataclass
class BagMessage:
    topic: str
    msgtype: str
    t_ns: int
    data: bytes


def read_bag(path: str | Path, topics_filter: list[str] | None = None) -> list[BagMessage]:
    path = Path(path)
    if not (path / "metadata.yaml").is_file():
        raise ArtifactError(f"{path}: not a rosbag2 bag (no metadata.yaml; if its recorder died, "
                            f"`tac bag reindex {path}` rebuilds it)")
    with Reader(path) as reader:
        conns = [c for c in reader.connections if not topics_filter or c.topic in topics_filter]
        return [BagMessage(c.topic, c.msgtype, t, bytes(raw))
                for c, t, raw in reader.messages(connections=conns)]


def decode(msg: BagMessage, store=None):
    """Deserialise a recorded message into the rclpy message class (via rclpy's own CDR)."""
    from rclpy.serialization import deserialize_message

    return deserialize_message(msg.data, message_class(msg.msgtype))


class BagPlayer:
    """Republish `messages` from `node` with their original spacing divided by `rate`.

    ``lossless``: after each message, wait until every reliable reader has it (its ack) and
    turn the caller's executor once, so no reader's queue (depth 50) can overflow however slow
    the machine: playback then takes as long as the readers need, not less than the spacing."""

    def __init__(self, node: Node, messages: list[BagMessage], rate: float = 1.0,
                 lossless: bool = False) -> None:
        if rate <= 0:
            raise ValueError(f"rate must be > 0, got {rate}")
        self.node, self.messages, self.rate, self.lossless = node, messages, rate, lossless
        self.pubs = {}
        for m in messages:
            if m.topic not in self.pubs:
                self.pubs[m.topic] = node.create_publisher(message_class(m.msgtype), m.topic,
                                                           _qos_for(m.topic))

    def wait_for_subscribers(self, topics_needed: list[str], timeout: float, spin) -> bool:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if all(self.pubs[t].get_subscription_count() > 0 for t in topics_needed if t in self.pubs):
                return True
            spin(0.05)
        return False

    def play(self, spin) -> int:
        """Publish everything; `spin(seconds)` keeps the caller's executor turning while waiting."""
        if not self.messages:
            return 0
        if self.lossless:
            from rclpy.duration import Duration  # (this module loads without rclpy: reindex)
        t0_bag, t0_wall = self.messages[0].t_ns, time.monotonic()
        for m in self.messages:
            due = t0_wall + (m.t_ns - t0_bag) * 1e-9 / self.rate
            while (left := due - time.monotonic()) > 0:
                spin(min(left, 0.01))
            pub = self.pubs[m.topic]
            pub.publish(m.data)
            if self.lossless:
                pub.wait_for_all_acked(Duration(seconds=ACK_TIMEOUT_S))
                spin(0.0)
        spin(0.05)
        return len(self.messages)


# --- reindex: make a bag whose recorder died readable again ----------------------------------

MCAP_MAGIC = b"\x89MCAP0\r\n"
_FOOTER, _DATA_END = 0x02, 0x0F


@dataclass
class ReindexReport:
    """What :func:`reindex` found: `counts` = messages per topic in the bag afterwards."""

    bag: Path
    counts: dict[str, int]
    changed: bool  # False: the bag was already whole and nothing was touched
    truncated: list[str] = field(default_factory=list)  # one line per file with a cut tail
    kept: list[Path] = field(default_factory=list)  # the originals, renamed *.orig


def _bag_files(path: Path) -> tuple[Path, list[Path]]:
    bag = path.parent if path.is_file() and path.suffix == ".mcap" else path
    if not bag.is_dir():
        raise ArtifactError(f"{path}: not a bag folder (a rosbag2 bag is a folder of .mcap files)")
    files = sorted(bag.glob("*.mcap"))
    if not files:
        raise ArtifactError(f"{bag}: no .mcap file to reindex")
    return bag, files


def _whole(bag: Path, files: list[Path]) -> dict[str, int] | None:
    """Messages per topic if metadata.yaml, every MCAP footer+summary and rosbags agree, else None."""
    from rosbags.rosbag2 import ReaderError

    if not (bag / "metadata.yaml").is_file():
        return None
    for p in files:
        with p.open("rb") as f:
            if os.fstat(f.fileno()).st_size < 8 + 37 or f.read(8) != MCAP_MAGIC:
                return None
            f.seek(-37, 2)
            tail = f.read()
        if tail[-8:] != MCAP_MAGIC or tail[0] != _FOOTER or not struct.unpack_from("<Q", tail, 9)[0]:
            return None
    try:
        with Reader(bag) as r:
            counts = Counter()
            for c in r.connections:
                counts[c.topic] += c.msgcount
            return dict(counts)
    except (ReaderError, OSError, ValueError, KeyError):
        return None


def _data_section_end(f, path: Path) -> int:
    """Offset just past the last complete top-level record of the data section."""
    size = os.fstat(f.fileno()).st_size
    if f.read(8) != MCAP_MAGIC:
        raise ArtifactError(f"{path}: not an MCAP file ({'empty' if not size else 'bad magic'})")
    pos = 8
    while pos + 9 <= size:
        f.seek(pos)
        op, length = struct.unpack("<BQ", f.read(9))
        if op in (_FOOTER, _DATA_END) or pos + 9 + length > size:
            break
        pos += 9 + length
    return pos


class _Prefix:
    """The first `end` bytes of file `f`, read-only (what mcap's StreamReader is given)."""

    def __init__(self, f, end: int) -> None:
        self.f, self.end = f, end

    def read(self, n: int = -1) -> bytes:
        left = max(0, self.end - self.f.tell())
        return self.f.read(left if n < 0 else min(n, left))


def _records(path: Path, truncated: list[str]):
    """Every complete MCAP record of `path` (chunks opened), in file order, via mcap's reader."""
    from mcap.exceptions import EndOfFile
    from mcap.stream_reader import StreamReader

    with path.open("rb") as f:
        end = _data_section_end(f, path)
        size = os.fstat(f.fileno()).st_size
        f.seek(end)
        if end < size and f.read(1) not in (bytes([_FOOTER]), bytes([_DATA_END])):
            truncated.append(f"{path.name}: {size - end} bytes after offset {end} "
                             "(an unfinished chunk or record) dropped")
        f.seek(8)
        it = iter(StreamReader(_Prefix(f, end), skip_magic=True).records)
        while True:
            try:
                rec = next(it)
            except (EndOfFile, StopIteration):
                return
            except Exception as exc:  # zstd/lz4/struct errors of a corrupt record
                raise ArtifactError(f"{path}: corrupt MCAP record before offset {end}: "
                                    f"{type(exc).__name__}: {exc}") from exc
            yield rec


def _rihs01(schema) -> str:
    from rosbags.typesys import get_types_from_idl

    text = schema.data.decode()
    store = get_typestore(Stores.EMPTY)
    store.register(get_types_from_idl(text) if schema.encoding == "ros2idl"
                   else get_types_from_msg(text, schema.name))
    return store.hash_rihs01(schema.name)


def _rewrite(files: list[Path], out: Path) -> tuple[dict[str, int], list[str], int]:
    """Copy every complete message of `files` into a new bag `out`; (counts, truncated, channels)."""
    from mcap.records import Channel, Message, Schema
    from rosbags.rosbag2.metadata import parse_qos

    writer = Writer(out, version=9, storage_plugin=StoragePlugin.MCAP)
    writer.open()
    counts, truncated, known = Counter(), [], {}
    try:
        for p in files:
            schemas, conns = {}, {}
            for rec in _records(p, truncated):
                if isinstance(rec, Schema):
                    schemas[rec.id] = rec
                elif isinstance(rec, Channel):
                    if rec.schema_id not in schemas:
                        raise ArtifactError(f"{p}: channel {rec.topic} has no schema record")
                    s = schemas[rec.schema_id]
                    if (rec.topic, s.name) not in known:
                        known[rec.topic, s.name] = writer.add_connection(
                            rec.topic, s.name, msgdef=s.data.decode(), rihs01=_rihs01(s),
                            serialization_format=rec.message_encoding,
                            offered_qos_profiles=parse_qos(rec.metadata.get("offered_qos_profiles", "")))
                    conns[rec.id] = known[rec.topic, s.name]
                elif isinstance(rec, Message) and rec.channel_id in conns:
                    c = conns[rec.channel_id]
                    writer.write(c, rec.log_time, rec.data)
                    counts[c.topic] += 1
        writer.close()
    except BaseException:
        writer.abort()
        raise
    return dict(counts), truncated, len(known)


def _keep(p: Path) -> Path:
    """Rename `p` to p.orig (p.orig1, ... if taken) and return the new path."""
    target, n = p.with_name(p.name + ".orig"), 0
    while target.exists():
        n += 1
        target = p.with_name(f"{p.name}.orig{n}")
    os.replace(p, target)
    return target


def reindex(path: str | Path) -> ReindexReport:
    """`ros2 bag reindex` for our MCAP bags: rebuild metadata.yaml and the MCAP summary/index.

    A whole bag is left as it is (``changed=False``). Otherwise every complete record of its
    .mcap files is streamed into a fresh bag in a temporary folder beside them, stopping at a
    truncated tail; only once that bag is written are the originals renamed ``*.orig`` and the
    new files moved in. A file that is no MCAP raises :class:`ArtifactError` and nothing changes."""
    bag, files = _bag_files(Path(path))
    counts = _whole(bag, files)
    if counts is not None:
        return ReindexReport(bag, counts, changed=False)
    tmp = Path(tempfile.mkdtemp(prefix=".reindex-", dir=bag))
    try:
        out = tmp / bag.name
        counts, truncated, nconn = _rewrite(files, out)
        if not nconn:
            raise ArtifactError(f"{', '.join(map(str, files))}: no channel recoverable "
                                "(nothing before the cut)")
        old = files + [p for p in [bag / "metadata.yaml"] if p.exists()]
        kept = [_keep(p) for p in old]
        for f in out.iterdir():
            os.replace(f, bag / f.name)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return ReindexReport(bag, counts, changed=True, truncated=truncated, kept=kept)
