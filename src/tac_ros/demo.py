"""`tac demo`: the README main job.

Until the closed-loop demo lands (issue 6), it honestly does what exists: starts the four nodes
of the graph as separate processes, checks that each appears on the ROS graph, and stops them.
"""

from __future__ import annotations

import argparse
import time

from tac_ros.launch import NodeProcess, ProcessGroup
from tac_ros.workspace import repo_root

GRAPH = [("tac_grid_sim", "grid_sim"), ("tac_supervisor", "supervisor"),
         ("tac_coordinator", "coordinator"), ("tac_ibr_agents", "ibr_agent")]


def _graph_names(timeout: float, expected: set[str]) -> set[str]:
    import rclpy

    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    try:
        node = rclpy.create_node("tac_demo_observer", context=ctx)
        end = time.monotonic() + timeout
        names: set[str] = set()
        while time.monotonic() < end and not expected <= names:
            names = set(node.get_node_names())
            time.sleep(0.1)
        node.destroy_node()
        return names
    finally:
        rclpy.try_shutdown(context=ctx)


def run(args: argparse.Namespace) -> int:
    cfg = repo_root() / "config" / "nodes"
    nodes = [NodeProcess(p, e, ["--params-file", str(cfg / f"{e}.yaml")]) for p, e in GRAPH]
    print("TAC demo (interim): the closed-loop WECC-179 demo arrives with issue 6; this run starts")
    print("the four nodes of the graph as separate processes and checks them on the ROS graph.")
    with ProcessGroup(nodes, quiet=not args.verbose) as group:
        names = _graph_names(args.timeout, {e for _, e in GRAPH})
        for (pkg, exe), alive in zip(GRAPH, group.alive(), strict=True):
            state = "on graph" if exe in names else "NOT SEEN"
            print(f"  {pkg}/{exe}: {state}{'' if alive else ' (exited)'}")
        codes = group.stop()
    ok = all(e in names for _, e in GRAPH) and all(c == 0 for c in codes)
    print(f"demo {'ok' if ok else 'FAILED'}: nodes={len(GRAPH)} exit_codes={codes}")
    return 0 if ok else 1


def register(cli) -> None:
    p = cli.command("demo", help="Run the main job on the embedded default case.", func=run)
    p.add_argument("--timeout", type=float, default=30.0, help="seconds to wait for the graph")
    p.add_argument("--verbose", action="store_true", help="show the nodes' logs")
