"""`tac topic list / echo / hz` against a publisher of this test (a best-effort PMU stream at
20 Hz); the YAML formatter on its own."""

from __future__ import annotations

import re
import signal
import subprocess
import sys
import threading
import time

import pytest
import yaml

pytestmark = pytest.mark.ros

TOPIC = "/tac_test/pmu"
TAC = [sys.executable, "-m", "tac.cli", "topic"]


def _sample(seq: int, flows: int = 2):
    from tac_msgs.msg import PmuSample

    m = PmuSample(seq=seq, bus=7, frequency_hz=60.0, rocof_hz_s=-0.25,
                  flow_ids=["6-7", "7-8"][:flows] + [f"x{i}" for i in range(flows - 2)],
                  flow_mw=[1.5, -2.25][:flows] + [0.0] * (flows - 2))
    m.header.frame_id, m.header.stamp.sec, m.header.stamp.nanosec = "pmu_test", seq, 500_000_000
    return m


@pytest.fixture
def publisher(ros):
    """PmuSamples on TOPIC at 20 Hz (best effort, as the plant's), spun by a thread."""
    from tac_ros import qos

    node = ros.node("topic_cli_publisher")
    pub = node.create_publisher(type(_sample(0)), TOPIC, qos.PMU)
    seq = iter(range(1, 10**6))
    node.create_timer(0.05, lambda: pub.publish(_sample(next(seq))))
    stop = threading.Event()
    spinner = threading.Thread(target=ros.spin_until, args=(stop.is_set, 120.0), daemon=True)
    spinner.start()
    yield
    stop.set()
    spinner.join(5)


def _tac(*args, timeout=60):
    return subprocess.run([*TAC, *args], capture_output=True, text=True, timeout=timeout)


def test_yaml_is_field_by_field_as_ros2_prints_it():
    from tac_tools.topic_cli import message_to_yaml

    text = message_to_yaml(_sample(3))
    assert text.startswith("header:\n  stamp:\n    sec: 3\n    nanosec: 500000000\n"
                           "  frame_id: pmu_test\nseq: 3\nbus: 7\nfrequency_hz: 60.0\n")
    assert "flow_ids:\n- 6-7\n- 7-8\nflow_mw:\n- 1.5\n- -2.25\nstat: 0\n" in text
    long = yaml.safe_load(message_to_yaml(_sample(1, flows=200)))
    assert len(long["flow_mw"]) == 129 and long["flow_mw"][-1] == "..."
    assert len(yaml.safe_load(message_to_yaml(_sample(1, flows=200), None))["flow_mw"]) == 200


def test_list_shows_the_topic_with_its_type(publisher):
    # discovery of a fresh process can take seconds on a loaded CI machine: up to three tries
    # (one CI run saw only the lister's own topics within --spin-time 2)
    for _ in range(3):
        out = _tac("list", "-t", "--spin-time", "4")
        assert out.returncode == 0, out.stderr
        if f"{TOPIC} [tac_msgs/msg/PmuSample]" in out.stdout.splitlines():
            break
    assert f"{TOPIC} [tac_msgs/msg/PmuSample]" in out.stdout.splitlines(), out.stdout


def test_echo_once_and_count(publisher):
    out = _tac("echo", TOPIC, "--once")
    assert out.returncode == 0, out.stderr
    assert out.stdout.count("---\n") == 1 and out.stdout.endswith("---\n")
    msg = yaml.safe_load(out.stdout.split("---")[0])
    assert msg["header"]["frame_id"] == "pmu_test" and msg["flow_ids"] == ["6-7", "7-8"]
    out = _tac("echo", TOPIC, "--count", "3")
    assert out.returncode == 0, out.stderr
    seqs = [yaml.safe_load(doc)["seq"] for doc in out.stdout.split("---\n")[:-1]]
    assert len(seqs) == 3 and seqs == sorted(seqs)


def test_an_unknown_topic_is_named_with_the_known_ones(publisher):
    # the known topics are what discovery found within --timeout: on a loaded CI machine a
    # fresh process may see only its own topics within 1 s (one CI run did), so up to three tries
    for _ in range(3):
        out = _tac("echo", "/tac_test/nope", "--timeout", "3")
        assert out.returncode == 1
        assert "topic /tac_test/nope not found after 3 s; known topics:" in out.stderr
        assert "Traceback" not in out.stderr
        if TOPIC in out.stderr:
            break
    assert TOPIC in out.stderr, out.stderr


def test_hz_reports_the_rate_and_stops_on_ctrl_c(publisher):
    proc = subprocess.Popen([*TAC, "hz", TOPIC, "--window", "20"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        lines = []
        end = time.monotonic() + 30
        while time.monotonic() < end and sum("average rate" in x for x in lines) < 2:
            lines.append(proc.stdout.readline())
        rates = [float(m[1]) for x in lines if (m := re.match(r"average rate: ([\d.]+)", x))]
        assert len(rates) == 2, "".join(lines)
        assert 10.0 < rates[-1] < 30.0, rates  # 20 Hz, on a loaded machine
        assert re.search(r"\tmin: [\d.]+s max: [\d.]+s std dev: [\d.]+s window: \d+",
                         "".join(lines))
        t0 = time.monotonic()
        proc.send_signal(signal.SIGINT)
        rc = proc.wait(10)
        took = time.monotonic() - t0
    finally:
        if proc.poll() is None:
            proc.kill()
        _, err = proc.communicate(timeout=10)
    assert rc == 0 and "Traceback" not in err, err
    assert took < 2.0, took


def test_a_best_effort_publisher_found_after_a_subscriber_is_still_heard(ros):
    """The topic is known first from a subscriber (the supervisor's on grid/pmu_batch, say):
    echo waits for the publisher and takes its best-effort QoS, as ros2 topic echo does."""
    from tac_ros import qos

    node = ros.node("topic_cli_late_publisher")
    node.create_subscription(type(_sample(0)), TOPIC + "_late", lambda m: None, qos.PMU)
    stop = threading.Event()
    spinner = threading.Thread(target=ros.spin_until, args=(stop.is_set, 120.0), daemon=True)
    spinner.start()
    try:
        time.sleep(0.5)
        mine = node.count_subscribers(TOPIC + "_late")  # (this process's, as the graph has it)
        echo = subprocess.Popen([*TAC, "echo", TOPIC + "_late", "--once", "--timeout", "20"],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        # until the echo process subscribes (it did at once before it waited for a publisher),
        # or long enough to have found the subscriber's topic
        end = time.monotonic() + 8.0
        while time.monotonic() < end and node.count_subscribers(TOPIC + "_late") <= mine:
            time.sleep(0.1)
        pub = node.create_publisher(type(_sample(0)), TOPIC + "_late", qos.PMU)
        seq = iter(range(1, 10**6))
        node.create_timer(0.05, lambda: pub.publish(_sample(next(seq))))
        out, err = echo.communicate(timeout=60)
    finally:
        stop.set()
        spinner.join(5)
    assert echo.returncode == 0, err
    assert "incompatible QoS" not in err, err
    assert out.count("---\n") == 1 and "frame_id: pmu_test" in out, (out, err)
