"""`tac launch <graph.yaml>`: the graph as separate processes (default) or in one process."""

from __future__ import annotations

import argparse
import os
import signal
import time

from tac_ros.graph import load_graph, processes
from tac_ros.launch import ProcessGroup
from tac_ros.workspace import ros_env


def _wait(duration: float, alive) -> None:
    end = time.monotonic() + duration if duration > 0 else float("inf")
    while time.monotonic() < end and alive():
        time.sleep(0.1)


def _launch(args: argparse.Namespace) -> int:
    spec = load_graph(args.graph)
    os.environ.update(ros_env())
    if args.single_process:
        return _single(spec, args)
    procs = processes(spec, args.graph)
    for p in procs:
        print("starting:", " ".join(p.argv()[3:]))
    group = ProcessGroup(procs)
    with group:
        try:
            _wait(args.duration, lambda: all(group.alive()))
        except KeyboardInterrupt:
            pass
        codes = group.stop()
    print(f"graph stopped: exit codes {codes}")
    return 0 if all(c in (0, -signal.SIGINT) for c in codes) else 1


def _single(spec, args) -> int:
    import rclpy
    from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor

    from tac_ros.inprocess import build_nodes

    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    ex = MultiThreadedExecutor(context=ctx)
    nodes = build_nodes(spec, ctx, args.graph)
    for n in nodes:
        ex.add_node(n)
    end = time.monotonic() + args.duration if args.duration > 0 else float("inf")
    try:
        while time.monotonic() < end and ctx.ok():
            ex.spin_once(timeout_sec=0.05)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        for n in nodes:
            n.destroy_node()
        ex.shutdown()
        rclpy.try_shutdown(context=ctx)
    print(f"graph stopped ({len(nodes)} nodes, single process)")
    return 0


def register(cli) -> None:
    p = cli.command("launch", help="Start a graph (config/graph/*.yaml) of TAC nodes.", func=_launch)
    p.add_argument("graph", help="graph file, e.g. config/graph/kundur.yaml")
    p.add_argument("--single-process", action="store_true",
                   help="all nodes in one process and executor instead of one process each")
    p.add_argument("--duration", type=float, default=0.0, help="wall seconds; 0 = until Ctrl-C")
