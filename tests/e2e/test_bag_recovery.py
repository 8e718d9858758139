"""Bags survive their recorder: a SIGKILLed `tac bag record` loses at most its last chunk, and
`tac bag reindex` makes the rest readable by `tac bag play`, rosbags and the mcap library."""

from __future__ import annotations

import os
import signal
import struct
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tac.errors import ArtifactError
from tac_tools.bag import MCAP_MAGIC, flush_chunk, reindex


def _tac(*args: str, timeout: float = 60) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "tac.cli", *args], capture_output=True,
                          text=True, timeout=timeout, env=os.environ.copy())


def _mcap_count(bag: Path) -> int:
    """Messages seen by the mcap library's indexed reader (needs a summary)."""
    from mcap.reader import make_reader

    with (bag / f"{bag.name}.mcap").open("rb") as f:
        reader = make_reader(f)
        assert reader.get_summary() is not None
        return sum(1 for _ in reader.iter_messages())


def _rosbags_count(bag: Path) -> int:
    from rosbags.rosbag2 import Reader

    with Reader(bag) as r:
        return r.message_count


def _string_bag(path: Path, chunks: int, per_chunk: int) -> None:
    """A whole bag of std_msgs/String written by rosbags, `chunks` chunks of `per_chunk`."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    String = store.types["std_msgs/msg/String"]
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conn = w.add_connection("/grid/text", String.__msgtype__, typestore=store)
        for i in range(chunks * per_chunk):
            w.write(conn, 1000 + i, store.serialize_cdr(String(data=f"m{i}" * 20), String.__msgtype__))
            if (i + 1) % per_chunk == 0:
                flush_chunk(w)


def _chunk_offsets(path: Path) -> list[int]:
    data, pos, out = path.read_bytes(), 8, []
    while pos + 9 <= len(data):
        op, length = struct.unpack_from("<BQ", data, pos)
        if op == 0x06:
            out.append(pos)
        pos += 9 + length
    return out


def test_truncated_last_chunk_is_dropped_the_rest_recovered(tmp_path):
    bag = tmp_path / "run"
    _string_bag(bag, chunks=4, per_chunk=25)
    mcap = bag / "run.mcap"
    last = _chunk_offsets(mcap)[-1]
    original = mcap.read_bytes()[: last + 200]  # cut inside the last chunk, as a SIGKILL would
    mcap.write_bytes(original)
    (bag / "metadata.yaml").unlink()

    report = reindex(bag)
    assert report.changed and report.counts == {"/grid/text": 75}
    assert len(report.truncated) == 1 and f"after offset {last}" in report.truncated[0]
    assert (bag / "run.mcap.orig").read_bytes() == original
    assert _rosbags_count(bag) == 75 and _mcap_count(bag) == 75
    assert not list(bag.glob(".reindex-*"))


def test_whole_bag_is_a_noop(tmp_path):
    bag = tmp_path / "ok"
    _string_bag(bag, chunks=2, per_chunk=10)
    before = {p.name: p.read_bytes() for p in bag.iterdir()}
    out = _tac("bag", "reindex", str(bag))
    assert out.returncode == 0, out.stderr
    assert "already indexed" in out.stdout and "20 messages" in out.stdout
    assert {p.name: p.read_bytes() for p in bag.iterdir()} == before


@pytest.mark.parametrize("content", [b"this is not a bag\n" * 50, MCAP_MAGIC + b"\xff" * 64],
                         ids=["text", "magic-then-junk"])
def test_garbage_is_a_clear_error_and_nothing_changes(tmp_path, content):
    bag = tmp_path / "bag"
    bag.mkdir()
    (bag / "bag.mcap").write_bytes(content)
    with pytest.raises(ArtifactError, match="bag.mcap") as exc:
        reindex(bag)
    assert ("bad magic" if not content.startswith(MCAP_MAGIC) else "no channel") in str(exc.value)
    assert [p.name for p in bag.iterdir()] == ["bag.mcap"]
    assert (bag / "bag.mcap").read_bytes() == content


def test_garbage_through_the_cli(tmp_path):
    (tmp_path / "bag").mkdir()
    (tmp_path / "bag" / "bag.mcap").write_bytes(b"garbage")
    out = _tac("bag", "reindex", str(tmp_path / "bag"))
    assert out.returncode == 1
    assert f"{tmp_path / 'bag' / 'bag.mcap'}: not an MCAP file (bad magic)" in out.stderr


@pytest.mark.ros
def test_sigkilled_recorder_is_recovered(ros, tmp_path):
    from tac_msgs.msg import FaultEvent
    from tac_tools.bag import FLUSH_PERIOD_S, decode, read_bag

    bag, rate_hz = tmp_path / "bag", 100.0
    pub = ros.node("source").create_publisher(FaultEvent, "/grid/events", 50)
    rec = subprocess.Popen([sys.executable, "-m", "tac.cli", "bag", "record", "-o", str(bag),
                            "--wall-time"], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                           env=os.environ.copy())
    try:
        assert ros.spin_until(lambda: pub.get_subscription_count() > 0, timeout=30.0)
        ros.spin_for(0.5)
        sent, end = 0, time.monotonic() + 3.0
        while time.monotonic() < end:
            sent += 1
            pub.publish(FaultEvent(event_id=sent, kind=FaultEvent.KIND_APPLIED, bus=7))
            ros.spin_for(1.0 / rate_hz)
        rec.send_signal(signal.SIGKILL)  # mid-run: the publisher is still going
        rec.wait(timeout=10)
    finally:
        if rec.poll() is None:
            rec.kill()
    assert not (bag / "metadata.yaml").exists()
    with pytest.raises(ArtifactError, match="tac bag reindex"):  # what `tac bag play` refuses
        read_bag(bag)

    out = _tac("bag", "reindex", str(bag))
    assert out.returncode == 0, out.stderr
    ids = [decode(m).event_id for m in read_bag(bag)]
    n = len(ids)
    print(f"published {sent}, recovered {n}; {out.stdout}")
    assert f"/grid/events: {n}" in out.stdout
    assert ids == list(range(1, n + 1))  # a clean prefix: only the tail is lost
    assert 0 < n <= sent and sent - n <= rate_hz * (FLUSH_PERIOD_S + 0.5)  # one chunk + slack
    assert _rosbags_count(bag) == n and _mcap_count(bag) == n
    play = _tac("bag", "play", str(bag), "--rate", "20", "--wait", "0.1")
    assert play.returncode == 0 and f"played {n} messages" in play.stdout, play.stderr
