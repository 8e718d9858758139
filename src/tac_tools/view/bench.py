"""`tac bench view`: what the live view costs. The case's graph as processes, three times: without
the view, with it and no client, with it and a client (tac_tools.view.client) subscribed to every
channel. Per run: the plant's real-time factor (its own figure), each process's CPU over the
stepping (from the first /clock to the horizon, psutil), the view's share, and the messages per
second the client received, and this process's CPU (the client's and a /clock subscriber's)."""

from __future__ import annotations

import argparse
import json
import os
import socket
import tempfile
import threading
import time
from pathlib import Path

from tac.errors import ArtifactError
from tac.runtime.run_result import RunResult

MODES = ("no view", "view, no client", "view + client")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class _Client(threading.Thread):
    """Subscribes to every channel as it is advertised; counts what it receives."""

    def __init__(self, url: str) -> None:
        super().__init__(daemon=True)
        self.url, self.stop, self.count, self.t_first = url, threading.Event(), 0, None

    def run(self) -> None:
        from tac_tools.view.client import FoxgloveClient

        c = FoxgloveClient(self.url).connect(retry_s=120.0)
        subscribed: set[int] = set()
        while not self.stop.is_set():
            new = set(c.channels) - subscribed
            if new:
                c.subscribe(sorted(new))
                subscribed |= new
            if c.poll(0.1) is not None:
                self.count += 1
        c.close()


def one_run(graph: Path, mode: str, horizon: float, rtf: float, timeout: float) -> dict:
    import psutil
    import rclpy
    from rosgraph_msgs.msg import Clock

    from tac.runtime import topics
    from tac_ros import qos
    from tac_ros.node import make_executor
    from tac_ros.workspace import ros_env
    from tac_tools.demo import with_view
    from tac_tools.graph import load_graph, processes
    from tac_tools.launch import ProcessGroup

    spec = load_graph(graph)
    port = _free_port()
    if mode != MODES[0]:
        spec = with_view(spec, port)
    out = Path(tempfile.mkdtemp(prefix="tac-bench-view-")) / "run"
    over = {"grid_sim": {"real_time_factor": rtf, "horizon_s": horizon, "result_path": str(out)}}
    os.environ.update(ros_env())
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node("tac_bench_view", context=ctx)
    ex = make_executor(context=ctx)
    ex.add_node(node)
    ticks: list[float] = []
    node.create_subscription(Clock, topics.CLOCK, lambda m: ticks.append(time.monotonic()),
                             qos.CLOCK)
    client = _Client(f"ws://127.0.0.1:{port}") if mode == MODES[2] else None
    cpu0: dict[str, float] = {}
    with ProcessGroup(processes(spec, str(graph), over), quiet=True) as group:
        procs = {r.node.label: psutil.Process(r.popen.pid) for r in group.runs}
        me = psutil.Process()  # this process: the client thread (and a /clock subscriber)
        if client is not None:
            client.start()
        end, why, n0 = time.monotonic() + timeout, "", 0
        while not out.with_suffix(".json").exists() and not why:
            why = group.poll() or (f"timed out after {timeout:.0f} s"
                                   if time.monotonic() > end else "")
            ex.spin_once(timeout_sec=0.01)
            if len(ticks) > 1 and not cpu0:  # the plant steps: start the CPU window
                cpu0 = {k: sum(p.cpu_times()[:2]) for k, p in procs.items()}
                me0 = sum(me.cpu_times()[:2])
                t0, n0 = time.monotonic(), client.count if client else 0
        wall = time.monotonic() - t0 if cpu0 else float("nan")
        cpu = {k: (sum(p.cpu_times()[:2]) - cpu0.get(k, 0.0)) / wall for k, p in procs.items()}
        received = (client.count - n0) if client else 0
        bench_cpu = (sum(me.cpu_times()[:2]) - me0) / wall if cpu0 else float("nan")
        if client is not None:
            client.stop.set()
        group.stop()
        failures = group.failure_report()
    node.destroy_node()
    rclpy.try_shutdown(context=ctx)
    if why:
        raise ArtifactError(f"bench view ({mode}): the graph did not reach its horizon: {why}"
                            + (f"\n{failures}" if failures else ""))
    summary = RunResult.read(out)
    view = next((v for k, v in cpu.items() if k.startswith("view")), 0.0)
    return {"mode": mode, "rtf": summary.real_time_factor, "wall_s": wall,
            "cpu": cpu, "view_cpu": view, "graph_cpu": sum(cpu.values()),
            "client_msgs_per_s": received / wall if client else 0.0, "bench_cpu": bench_cpu}


def run(args: argparse.Namespace) -> int:
    from tac_ros.workspace import repo_root

    graph = Path(args.graph or repo_root() / "config" / "graph" / f"{args.case}.yaml")
    load = os.getloadavg()
    print(f"bench view: {graph.name}, horizon {args.horizon:g} s, real_time_factor "
          f"{args.real_time_factor:g}, {os.cpu_count()} CPUs, load average at start "
          f"{load[0]:.2f} / {load[1]:.2f} / {load[2]:.2f}")
    rows = [one_run(graph, m, args.horizon, args.real_time_factor, args.timeout) for m in MODES]
    print(f"{'run':18s} {'plant RTF':>9s} {'view CPU':>9s} {'graph CPU':>10s} {'view share':>10s}"
          f" {'client msg/s':>12s} {'bench CPU':>9s}")
    for r in rows:
        share = r["view_cpu"] / r["graph_cpu"] if r["graph_cpu"] > 0 else 0.0
        print(f"{r['mode']:18s} {r['rtf']:9.3f} {100 * r['view_cpu']:8.1f}% "
              f"{100 * r['graph_cpu']:9.1f}% {100 * share:9.1f}% {r['client_msgs_per_s']:12.0f} "
              f"{100 * r['bench_cpu']:8.1f}%")
    base = rows[0]["rtf"]
    print(f"view case={args.case} rtf_noview={base:.3f} rtf_view={rows[1]['rtf']:.3f} "
          f"rtf_client={rows[2]['rtf']:.3f} view_cpu_client={100 * rows[2]['view_cpu']:.1f}% "
          f"msgs_per_s={rows[2]['client_msgs_per_s']:.0f}")
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=2))
    return 0


def register(cli) -> None:
    p = cli.command("bench", "view", help="The live view's cost: plant real-time factor and "
                    "CPU without the view, with it, and with a client on every channel.",
                    func=run)
    p.add_argument("--case", default="kundur")
    p.add_argument("--graph", default="", help="graph file (default config/graph/<case>.yaml)")
    p.add_argument("--horizon", type=float, default=20.0, help="simulated s per run")
    p.add_argument("--real-time-factor", type=float, default=1.0,
                   help="the plant's pace (0 = as fast as it can: shows the slow-down)")
    p.add_argument("--timeout", type=float, default=300.0, help="wall s per run")
    p.add_argument("--json", default="", help="also write the rows here")
