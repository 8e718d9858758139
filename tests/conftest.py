"""Shared fixtures. ROS fixtures import rclpy lazily so core tests run without the workspace.

Every test run gets its own ROS_DOMAIN_ID (unless one is set) and loopback-only discovery, so
parallel runs on one machine never cross-talk and nothing leaves the host.
"""

from __future__ import annotations

import os
import random
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
os.environ.setdefault("ROS_DOMAIN_ID", str(random.SystemRandom().randint(1, 100)))
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"


@pytest.fixture
def repo() -> Path:
    return REPO


class RosHarness:
    """An rclpy Context of its own with an executor spinning the nodes added to it."""

    def __init__(self, multithreaded: bool = False) -> None:
        import rclpy
        from rclpy.executors import MultiThreadedExecutor, SingleThreadedExecutor

        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=int(os.environ["ROS_DOMAIN_ID"]))
        cls = MultiThreadedExecutor if multithreaded else SingleThreadedExecutor
        self.executor = cls(context=self.context)
        self.nodes = []

    def add(self, node):
        self.executor.add_node(node)
        self.nodes.append(node)
        return node

    def node(self, name: str, **kwargs):
        from rclpy.node import Node

        return self.add(Node(name, context=self.context, **kwargs))

    def spin_until(self, done: Callable[[], bool], timeout: float = 5.0) -> bool:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if done():
                return True
            self.executor.spin_once(timeout_sec=0.01)
        return done()

    def spin_for(self, seconds: float) -> None:
        self.spin_until(lambda: False, seconds)

    def close(self) -> None:
        import rclpy

        for n in self.nodes:
            self.executor.remove_node(n)
            n.destroy_node()
        self.executor.shutdown()
        rclpy.try_shutdown(context=self.context)


def require_ros() -> None:
    """Skip when the workspace is not built, unless TAC_REQUIRE_ROS=1 (CI): then fail."""
    if os.environ.get("TAC_REQUIRE_ROS") == "1":
        import tac_msgs  # noqa: F401
    else:
        pytest.importorskip("tac_msgs", reason="ROS workspace not built/sourced (source env.sh)")


@pytest.fixture
def ros() -> Iterator[RosHarness]:
    require_ros()
    h = RosHarness()
    yield h
    h.close()


@pytest.fixture
def ros_mt() -> Iterator[RosHarness]:
    require_ros()
    h = RosHarness(multithreaded=True)
    yield h
    h.close()
