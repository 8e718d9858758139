"""Test utilities for TAC graphs in one process (also the ``tac_tools`` pytest plugin's fixtures).

A :class:`RosHarness` is an rclpy Context of its own with an executor; :func:`build_graph` puts a
graph file's nodes in it, :func:`inject_fault` calls the plant's InjectFault service and
:func:`wait_for_decision` spins until the coordinator has decided. rclpy is imported only when
one of them is used, so importing this module needs no built workspace.

    from tac_tools.testing import RosHarness, build_graph, inject_fault, wait_for_decision

    with RosHarness(multithreaded=True) as h:
        nodes = build_graph(h, "kundur", extra={"grid_sim": {"fault_bus": 0}})
        assert inject_fault(h, bus=8, at=1.5).accepted
        decision = wait_for_decision(h, nodes["/coordinator"], timeout=60.0)
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

__all__ = ["RosHarness", "TacGraph", "build_graph", "graph_path", "inject_fault",
           "rebuild_node", "require_ros", "wait_for_decision"]


class RosHarness:
    """An rclpy Context of its own with an executor spinning the nodes added to it: rclpy's
    EventsExecutor, as node processes spin (``events``, the default), or the single-threaded
    one (``events=False``), or ``multithreaded``.

    The EventsExecutor serves each message and timer in the order they came, and its cost per
    message does not grow with the number of entities (a whole WECC-179 graph in lockstep runs
    several times faster on it). The single-threaded one takes one message per subscription
    per wait: on a slow machine a plant stepping twice per tick to catch up outruns its
    readers' best-effort queues there (the fuzz tests lost most of their PMU batches under
    ``scripts/throttle.sh 4``), which no node process sees.

    The domain is ``domain_id``, else $ROS_DOMAIN_ID (the pytest plugin sets a random one per
    session), else rclpy's default."""

    def __init__(self, multithreaded: bool = False, domain_id: int | None = None,
                 events: bool = True) -> None:
        import rclpy
        from rclpy.executors import MultiThreadedExecutor

        from tac_ros.node import make_executor

        if domain_id is None and os.environ.get("ROS_DOMAIN_ID"):
            domain_id = int(os.environ["ROS_DOMAIN_ID"])
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        if multithreaded:
            self.executor = MultiThreadedExecutor(context=self.context)
        else:  # ``events``: rclpy's EventsExecutor (as node processes spin), for large graphs
            self.executor = make_executor("events" if events else "single", self.context)
        self.nodes = []
        self._dead = []  # killed nodes (see kill)
        self._probe = None

    def add(self, node):
        self.executor.add_node(node)
        self.nodes.append(node)
        return node

    def node(self, name: str, **kwargs):
        from rclpy.node import Node

        return self.add(Node(name, context=self.context, **kwargs))

    def kill(self, node) -> None:
        """Stop serving ``node``, as if its process had died: it leaves the executor and
        falls silent (no callbacks, nothing published); it is destroyed with the harness
        (destroying it now could race events the executor has already queued for it)."""
        self.executor.remove_node(node)
        self.nodes.remove(node)
        self._dead.append(node)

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
        # a MultiThreadedExecutor's callbacks may still be running in its pool (its shutdown
        # does not wait for them): let them finish before their nodes go
        end = time.monotonic() + 5.0
        for task in list(getattr(self.executor, "_futures", ())):
            while not task.done() and time.monotonic() < end:
                time.sleep(0.005)
        pool = getattr(self.executor, "_executor", None)
        if pool is not None:
            pool.shutdown(wait=False)
        for n in self.nodes + self._dead:
            n.destroy_node()
        self.executor.shutdown()
        rclpy.try_shutdown(context=self.context)

    def __enter__(self) -> RosHarness:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def require_ros() -> None:
    """Skip when the workspace is not built, unless TAC_REQUIRE_ROS=1 (CI): then fail."""
    import pytest

    try:  # the generated messages: a source checkout on sys.path has a tac_msgs folder too
        import rclpy  # noqa: F401

        from tac_msgs.msg import PmuFrame  # noqa: F401
    except ImportError as exc:
        if os.environ.get("TAC_REQUIRE_ROS") == "1":
            raise
        pytest.skip(f"ROS workspace not built/sourced (source env.sh): {exc}")


def graph_path(graph: str | Path) -> Path:
    """A graph file: a path as is, or a bare name ("kundur") as config/graph/<name>.yaml of the
    repository (:func:`tac_ros.workspace.repo_root`)."""
    from tac.errors import ConfigError
    from tac_ros.workspace import repo_root

    p = Path(graph)
    if p.suffix in (".yaml", ".yml") or len(p.parts) > 1 or p.is_file():
        return p
    folder = repo_root() / "config" / "graph"
    path = folder / f"{graph}.yaml"
    if not path.is_file():
        known = sorted(f.stem for f in folder.glob("*.yaml"))
        raise ConfigError(f"no graph {graph!r} in {folder} (known: {', '.join(known) or 'none'})")
    return path


def build_graph(harness: RosHarness, graph: str | Path, extra: Mapping[str, Mapping] | None = None,
                namespace: str = "") -> dict[str, Any]:
    """The graph's nodes, added to ``harness``, by full name ("/coordinator",
    "/ibr/dc6/ibr_agent", with ``namespace`` in front when given).

    ``extra`` {executable: {param: value}} overrides parameters on top of the graph file's;
    ``namespace`` replaces the file's."""
    from tac_tools.graph import load_graph
    from tac_tools.inprocess import build_nodes

    spec = load_graph(graph_path(graph))
    if namespace:
        spec = spec.model_copy(update={"namespace": namespace})
    extra = {k: dict(v) for k, v in (extra or {}).items()}
    return {n.get_fully_qualified_name(): harness.add(n)
            for n in build_nodes(spec, harness.context, extra=extra)}


def rebuild_node(harness: RosHarness, graph: str | Path, dead, extra=None):
    """A node of the graph like ``dead`` (killed with :meth:`RosHarness.kill`), built anew with
    its parameters (keys included) and none of its state, added to ``harness``: a restart."""
    from tac_tools.graph import load_graph
    from tac_tools.inprocess import build_nodes

    spec = load_graph(graph_path(graph))
    exe = dead.get_name()
    one = spec.model_copy(update={"nodes": [n for n in spec.nodes if n.executable == exe]})
    extra = {k: dict(v) for k, v in (extra or {}).items()}
    extra[exe] = {**extra.get(exe, {}), **dead.params.model_dump()}
    (node,) = build_nodes(one, harness.context, extra=extra)
    return harness.add(node)


def inject_fault(harness: RosHarness, bus: int, at: float = 0.0, namespace: str = "",
                 duration_s: float = 0.0, impedance_pu: float = 0.0, timeout: float = 30.0):
    """Call the plant's ``<namespace>/grid/inject_fault`` (a fault at ``bus`` from sim time
    ``at``; 0: the next step) from a probe node of the harness; the InjectFault response.

    Raises TimeoutError when no plant offers the service, or none answers, within ``timeout``."""
    from tac.runtime import topics
    from tac_msgs.srv import InjectFault

    if harness._probe is None:
        harness._probe = harness.node("tac_testing_probe")
    name = topics.join(namespace, topics.INJECT_FAULT)
    client = harness._probe.create_client(InjectFault, name)
    try:
        if not harness.spin_until(client.service_is_ready, timeout):
            raise TimeoutError(f"no plant offers {name} after {timeout:g}s")
        fut = client.call_async(InjectFault.Request(bus=bus, at_time_s=at, duration_s=duration_s,
                                                    impedance_pu=impedance_pu))
        if not harness.spin_until(fut.done, timeout):
            raise TimeoutError(f"{name}: no response within {timeout:g}s")
        return fut.result()
    finally:
        harness._probe.destroy_client(client)


def wait_for_decision(harness: RosHarness, coordinator, timeout: float = 60.0, after=None):
    """Spin until ``coordinator`` (a CoordinatorNode in the harness) has a decision other than
    ``after`` (default: any); the CoordinationDecision, or None after ``timeout`` seconds."""
    def decided() -> bool:
        d = coordinator.last_decision
        return d is not None and d is not after

    return coordinator.last_decision if harness.spin_until(decided, timeout) else None


@dataclass
class TacGraph:
    """A graph built in a harness of its own (the ``tac_graph`` fixture's): its nodes by full
    name; ``graph["coordinator"]`` resolves a name relative to the graph's namespace."""

    harness: RosHarness
    nodes: dict[str, Any]
    namespace: str = ""
    _closed: bool = field(default=False, repr=False)

    def __getitem__(self, name: str):
        from tac.runtime.topics import join

        return self.nodes[name if name.startswith("/") else join(self.namespace, name)]

    def __iter__(self) -> Iterator[str]:
        return iter(self.nodes)

    def __len__(self) -> int:
        return len(self.nodes)

    @property
    def coordinator(self):
        return self["coordinator"]

    @property
    def grid_sim(self):
        return self["grid_sim"]

    def inject_fault(self, bus: int, at: float = 0.0, **kwargs):
        return inject_fault(self.harness, bus, at, namespace=self.namespace, **kwargs)

    def wait_for_decision(self, timeout: float = 60.0, after=None):
        return wait_for_decision(self.harness, self.coordinator, timeout, after)

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            self.harness.close()
