"""The ``tac_tools`` pytest plugin (entry point ``pytest11``): in-process ROS fixtures for tests of
TAC graphs and nodes. Installed with the ``tac`` package; ``-p no:tac_tools`` turns it off.

Fixtures: ``ros`` (a :class:`~tac_tools.testing.RosHarness`, single-threaded executor), ``ros_mt``
(multi-threaded), ``tac_graph`` (a factory: ``tac_graph("kundur", extra={...})`` builds a graph
in a fresh harness, a :class:`~tac_tools.testing.TacGraph`, closed at teardown; a graph with
``keys: auto`` gets a key ring of its own), ``tac_keys`` (a key ring, a pair per node, in the test's
tmp_path, for nodes built by hand: ``signing_key`` / ``trusted_keys``). The graph's
harness is single-threaded unless ``multithreaded=True``: rclpy's MultiThreadedExecutor, spun
from the test, keeps resubmitting callbacks whose (mutually exclusive) group is busy, and an
as-fast-as-possible plant (real_time_factor 0) then crawls.
They skip when the workspace is not built (tac_msgs not importable), or fail with
TAC_REQUIRE_ROS=1. The session gets a random ROS_DOMAIN_ID (1-100) unless one is set, and
loopback-only discovery, so parallel runs on one machine never cross-talk and nothing leaves
the host. Marker: ``ros``.
"""

from __future__ import annotations

import os
import random
from collections.abc import Iterator

import pytest

from tac_tools.testing import RosHarness, TacGraph, build_graph, graph_path, require_ros


def pytest_configure(config: pytest.Config) -> None:
    os.environ.setdefault("ROS_DOMAIN_ID", str(random.SystemRandom().randint(1, 100)))
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    config.addinivalue_line("markers", "ros: needs the built ROS 2 workspace (rclpy + tac_msgs)")


def pytest_report_header(config: pytest.Config) -> str:
    return (f"tac_tools: ROS_DOMAIN_ID={os.environ.get('ROS_DOMAIN_ID')}, "
            f"ROS_AUTOMATIC_DISCOVERY_RANGE={os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE')}")


@pytest.fixture
def ros() -> Iterator[RosHarness]:
    """A harness with a single-threaded executor, closed at teardown."""
    require_ros()
    h = RosHarness()
    yield h
    h.close()


@pytest.fixture
def ros_mt() -> Iterator[RosHarness]:
    """A harness with a multi-threaded executor, closed at teardown."""
    require_ros()
    h = RosHarness(multithreaded=True)
    yield h
    h.close()


@pytest.fixture
def tac_keys(tmp_path):
    """A key ring (tac.runtime.auth.KeyRing) in the test's tmp_path with a key pair for the
    coordinator, the plant, the supervisor and every DC of the shipped cases:
    ``tac_keys.params("dc7")`` are a node's key parameters, ``load_signer(tac_keys.private(
    "coordinator"))`` signs as the coordinator does."""
    from tac.grid import load_case
    from tac.runtime.auth import ring_names, write_keyring

    dcs = [d for c in ("kundur", "wecc179") for d in load_case(c, check_network=False).dc_ids]
    return write_keyring(tmp_path / "tac-keys", ring_names(dcs))


@pytest.fixture
def tac_graph():
    """Factory: ``tac_graph(graph, extra=None, namespace="", multithreaded=False)`` -> TacGraph,
    each in a fresh harness; ``graph`` is a graph file or a name of config/graph/ ("kundur")."""
    require_ros()
    built: list[TacGraph] = []

    def make(graph, extra=None, namespace: str = "", multithreaded: bool = False) -> TacGraph:
        from tac_tools.graph import load_graph

        h = RosHarness(multithreaded=multithreaded)
        g = TacGraph(h, {}, namespace or load_graph(graph_path(graph)).namespace)
        built.append(g)  # closed at teardown even if building fails half-way
        g.nodes.update(build_graph(h, graph, extra=extra, namespace=namespace))
        return g

    yield make
    for g in reversed(built):
        g.close()
