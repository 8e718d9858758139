"""`tac launch <graph.yaml>`: the graph as separate processes (default) or in one process.

Separate processes follow ros2 launch semantics (tac_tools.launch): a node's exit is logged and the
others go on, unless it is required (the plant by default); ``respawn`` nodes are restarted. The
graph stops on Ctrl-C or SIGTERM, at ``--duration``, when a required node exits or when no node
is left. Exit status 0 when every node stopped cleanly, 1 when any failed (even if tolerated).
"""

from __future__ import annotations

import argparse
import os
import time

from tac_ros.workspace import ros_env
from tac_tools.graph import load_graph, processes
from tac_tools.launch import ProcessGroup, say

POLL_S = 0.1


def _launch(args: argparse.Namespace) -> int:
    from tac_ros.node import StopOnSignal

    spec = load_graph(args.graph)
    if args.namespace is not None:
        spec = spec.model_copy(update={"namespace": args.namespace})
    os.environ.update(ros_env())
    if args.single_process:
        return _single(spec, args)
    procs = processes(spec, args.graph)
    stop = StopOnSignal(interrupt=False)  # Ctrl-C / SIGTERM: stop the graph, then return
    for p in procs:
        flags = "required" if p.required else ""
        flags = f"respawn after {p.respawn_delay:g} s" if p.respawn else flags
        say(f"starting {p.label}{f' ({flags})' if flags else ''}: {p.command()}")
    end = time.monotonic() + args.duration if args.duration > 0 else float("inf")
    with ProcessGroup(procs) as group:
        reason = ""
        while not reason:
            time.sleep(POLL_S)
            reason = ("stop requested (signal)" if stop.requested else group.poll()) or (
                f"duration {args.duration:g} s reached" if time.monotonic() >= end else "")
        say(f"[launch] stopping the graph: {reason}")
        t0 = time.monotonic()
        codes = group.stop()
    say(f"graph stopped: exit codes {codes} (in {time.monotonic() - t0:.1f} s)")
    failed = group.failed(codes)
    if failed:
        say("[launch] failed: " + ", ".join(f"{n} (code {c})" for n, c in failed))
    return 1 if failed else 0


def _single(spec, args) -> int:
    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    from tac_ros.node import StopOnSignal
    from tac_tools.inprocess import build_nodes

    stop = StopOnSignal()  # KeyboardInterrupt while building, then a flag the loop checks
    ctx = rclpy.Context()
    nodes, ex = [], None
    try:
        rclpy.init(context=ctx, signal_handler_options=SignalHandlerOptions.NO)
        ex = SingleThreadedExecutor(context=ctx)  # rclpy's multi-threaded one thrashes here
        nodes = build_nodes(spec, ctx, args.graph)
        for n in nodes:
            ex.add_node(n)
        stop.interrupt = False
        end = time.monotonic() + args.duration if args.duration > 0 else float("inf")
        while time.monotonic() < end and ctx.ok() and not stop.requested:
            ex.spin_once(timeout_sec=0.05)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        stop.interrupt = False
        for n in nodes:
            n.destroy_node()
        if ex is not None:
            ex.shutdown()
        rclpy.try_shutdown(context=ctx)
    print(f"graph stopped ({len(nodes)} nodes, single process)")
    return 0


def register(cli) -> None:
    p = cli.command("launch", help="Start a graph (config/graph/*.yaml) of TAC nodes.", func=_launch)
    p.add_argument("graph", help="graph file, e.g. config/graph/kundur.yaml")
    p.add_argument("--single-process", action="store_true",
                   help="all nodes in one process and executor instead of one process each "
                        "(required/respawn do not apply)")
    p.add_argument("--duration", type=float, default=0.0, help="wall seconds; 0 = until Ctrl-C")
    p.add_argument("--namespace", default=None,
                   help="run the whole graph in this namespace (its /clock too), e.g. /area_a, "
                        "so that two graphs share a domain; default: the graph file's")
