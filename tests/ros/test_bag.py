"""Bags: recorded tac topics read back field for field; replay keeps order and spacing."""

from __future__ import annotations

import time

import pytest

pytestmark = pytest.mark.ros


def _event(i):
    from tac_msgs.msg import FaultEvent

    m = FaultEvent(event_id=i, kind=FaultEvent.KIND_APPLIED, bus=157, fault_time_s=2.0,
                   clear_time_s=2.05)
    m.header.frame_id = "grid"
    return m


def test_record_then_read_and_replay(ros, tmp_path):
    from rosbags.rosbag2 import Reader

    from tac_msgs.msg import FaultEvent
    from tac_tools.bag import BagPlayer, BagRecorder, decode, read_bag

    src = ros.node("source")
    pub = src.create_publisher(FaultEvent, "/grid/events", 50)
    rec_node = ros.node("recorder")
    rec = BagRecorder(rec_node, tmp_path / "bag", discover_period_s=0.05)
    assert ros.spin_until(lambda: "/grid/events" in rec.conns and pub.get_subscription_count() > 0)
    for i in range(1, 6):
        pub.publish(_event(i))
        ros.spin_for(0.1)
    assert ros.spin_until(lambda: rec.count >= 5)
    rec.close()
    assert (tmp_path / "bag" / "metadata.yaml").is_file()
    import yaml

    meta = yaml.safe_load((tmp_path / "bag" / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["storage_identifier"] == "mcap" and meta["version"] == 9
    with Reader(tmp_path / "bag") as r:  # a plain rosbags reader opens it
        assert r.message_count == 5
    msgs = read_bag(tmp_path / "bag")
    got = [decode(m) for m in msgs]
    assert [m.event_id for m in got] == [1, 2, 3, 4, 5]
    assert got[0].bus == 157 and got[0].header.frame_id == "grid"

    sink = ros.node("sink")
    heard = []
    sink.create_subscription(FaultEvent, "/grid/events",
                             lambda m: heard.append((time.monotonic(), m.event_id)), 50)
    player_node = ros.node("player")
    player = BagPlayer(player_node, msgs, rate=2.0)
    player.wait_for_subscribers(["/grid/events"], 5.0, ros.spin_for)
    ros.spin_for(0.3)
    player.play(lambda s: ros.executor.spin_once(timeout_sec=s))
    assert ros.spin_until(lambda: len(heard) >= 5)
    assert [i for _, i in heard] == [1, 2, 3, 4, 5]
    span = heard[-1][0] - heard[0][0]
    recorded = (msgs[-1].t_ns - msgs[0].t_ns) * 1e-9
    assert span == pytest.approx(recorded / 2.0, abs=0.1)


def test_the_plants_best_effort_pmu_batches_are_recorded(ros, tmp_path):
    """grid/pmu_batch is best effort, as the PMU topics: the recorder must subscribe so too,
    or it would never match the plant's publisher."""
    from tac_msgs.msg import PmuBatch
    from tac_ros import qos
    from tac_tools.bag import BagRecorder, decode, read_bag

    src = ros.node("plant_like")
    pub = src.create_publisher(PmuBatch, "/grid/pmu_batch", qos.PMU)
    rec = BagRecorder(ros.node("recorder"), tmp_path / "bag", discover_period_s=0.05)
    assert ros.spin_until(lambda: "/grid/pmu_batch" in rec.conns
                          and pub.get_subscription_count() > 0)
    ros.spin_for(0.2)
    for i in range(3):
        pub.publish(PmuBatch(pmu_ids=["pmu1"], seq=[i], flow_count=[0]))
        ros.spin_for(0.05)
    assert ros.spin_until(lambda: rec.count >= 3)
    rec.close()
    assert [list(decode(m).seq) for m in read_bag(tmp_path / "bag")] == [[0], [1], [2]]
