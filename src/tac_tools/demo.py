"""`tac demo`: the README main job.

Starts the default graph (plant, supervisor, coordinator with the shipped model, one agent per
DC) as separate processes on sim time, records every tac topic to an MCAP bag, lets one fault
happen, then prints the decision and the Total Action of the closed-loop run against no DC and
the case's fixed DC set (re-simulated offline on the same OC and fault), and writes a plot and a
Markdown report beside the bag.
"""

from __future__ import annotations

import argparse
import shutil
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tac.errors import ArtifactError, TacError
from tac.runtime.run_result import RunResult
from tac_ros.workspace import repo_root, ros_env
from tac_tools.graph import load_graph, processes
from tac_tools.launch import ProcessGroup


def _record_until(result_json: Path, bag: Path, group: ProcessGroup, timeout: float
                  ) -> tuple[int, str]:
    """Record until the plant writes its result; (messages, why it stopped early: '' if not)."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter

    from tac_tools.bag import BagRecorder

    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node("tac_demo_recorder", context=ctx,
                             parameter_overrides=[Parameter("use_sim_time", value=True)])
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    rec = BagRecorder(node, bag, discover_period_s=0.2)
    end = time.monotonic() + timeout
    why = ""
    try:
        while not result_json.exists():
            if time.monotonic() >= end:
                why = f"the plant did not reach the horizon in {timeout:.0f}s (timed out)"
                break
            why = group.poll()
            if why:
                break
            ex.spin_once(timeout_sec=0.05)
        tail = time.monotonic() + 1.0
        while time.monotonic() < tail:
            ex.spin_once(timeout_sec=0.05)
    finally:
        rec.close()
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
    return rec.count, why


def plant_engine(spec) -> str:
    """The engine the graph's grid_sim runs (its overrides, else its params file, else andes)."""
    from tac.config import read_yaml

    for n in spec.nodes:
        if n.package == "tac_grid_sim":
            if "engine" in n.overrides:
                return str(n.overrides["engine"])
            if n.params:
                path = repo_root() / n.params if not Path(n.params).is_absolute() else Path(n.params)
                doc = read_yaml(path, "grid_sim parameters") or {}
                for v in doc.values():
                    eng = (v or {}).get("ros__parameters", {}).get("engine")
                    if eng:
                        return str(eng)
    return "andes"


def with_view(spec, port: int):
    """The graph with the live view (tac_view view on ``port``) added, unless it has one."""
    from tac_tools.graph import GraphNode

    if any(n.executable == "view" for n in spec.nodes):
        return spec
    params = next((n.params for n in spec.nodes if n.params), "")
    node = GraphNode(package="tac_view", executable="view", params=params,
                     overrides={"port": port})
    return spec.model_copy(update={"nodes": [*spec.nodes, node]})


@dataclass
class ClosedLoopRun:
    """A closed-loop run of the graph: the plant's record, the last decision in the bag."""

    result: RunResult
    decision: object  #: the recorded CoordinationDecision (None: none recorded)
    messages: int  #: messages recorded
    wall_s: float
    bag: Path


def run_closed_loop(spec, graph: Path, case, out: Path, fault_bus: int, horizon: float,
                    rtf: float, timeout: float, verbose: bool = False, extra=None) -> dict:
    """One closed-loop run of the graph (separate processes, sim time) with a bag; returns the
    plant's summary (S, q log, events), the decision and the E(t) trace."""
    import os

    if out.exists():
        shutil.rmtree(out)
    out.mkdir(parents=True)
    result = out / "run"
    over = {"grid_sim": {"real_time_factor": rtf, "horizon_s": horizon, "fault_bus": fault_bus,
                         "result_path": str(result)}}
    for k, v in (extra or {}).items():
        over.setdefault(k, {}).update(v)
    os.environ.update(ros_env())
    t0 = time.monotonic()
    with ProcessGroup(processes(spec, str(graph), over), quiet=not verbose) as group:
        n, why = _record_until(result.with_suffix(".json"), out / "bag", group, timeout)
        group.stop()
        failures = group.failure_report()
    wall = time.monotonic() - t0
    if not result.with_suffix(".json").exists():
        raise TacError("\n".join([f"closed-loop run stopped: {why}", *([failures] if failures
                                  else []), "rerun with --verbose to see every node's log"]))
    if failures:  # the plant finished without them (e.g. an agent died): say so
        print(f"warning: not every node ran to the end:\n{failures}")
    res = RunResult.read(result, with_trace=True)
    if res.failed:
        raise TacError(f"simulation failed: {res.failed}")
    return ClosedLoopRun(res, last_decision(out / "bag"), n, wall, out / "bag")


def last_decision(bag: Path):
    from tac_tools.bag import decode, read_bag

    msgs = [m for m in read_bag(bag) if m.topic == "/coordinator/decision"]
    return decode(msgs[-1]) if msgs else None


def run(args: argparse.Namespace) -> int:
    from tac.experiments.compare import counterfactuals
    from tac.experiments.report import plot_energy, write_report
    from tac.grid import Fault, load_case

    root = repo_root()
    graph = Path(args.graph or root / "config" / "graph" / f"{args.case}.yaml")
    spec = load_graph(graph)
    case = load_case(spec.case)
    model_dir = Path(args.model) if args.model else root / "models" / case.case_id / "default"
    if not (model_dir / "model.json").is_file():
        raise ArtifactError(f"{model_dir}: no shipped model for case {case.case_id!r}; "
                            f"train one (reports/learn/README.md has the commands)")
    out = Path(args.out or root / "runs" / "demo" / case.case_id)
    graph_fault = next((n.overrides.get("fault_bus", 0) for n in spec.nodes
                        if n.executable == "grid_sim"), 0)
    fault_bus = args.fault_bus or graph_fault or case.fault_buses[0]
    print(f"TAC demo: case {case.case_id}, fault at bus {fault_bus} (t={case.spec.t_fault}s, "
          f"cleared after {case.spec.t_clear - case.spec.t_fault:.3f}s), horizon {args.horizon}s,"
          f" graph {graph.relative_to(root) if graph.is_relative_to(root) else graph}")
    if args.view:
        from tac_tools.view.bridge import url
        from tac_tools.view.cli import connect_hint
        from tac_tools.view.layout import layout_path

        spec = with_view(spec, args.view_port)
        print(connect_hint(url("127.0.0.1", args.view_port), layout_path(case.case_id)),
              flush=True)
    r = run_closed_loop(spec, graph, case, out, fault_bus, args.horizon, args.real_time_factor,
                        args.timeout, args.verbose,
                        extra={"coordinator": {"model": str(model_dir.resolve())}})
    res, decision, wall, n = r.result, r.decision, r.wall_s, r.messages
    if decision is None:
        raise TacError("no coordination decision was recorded (rerun with --verbose)")
    chosen = np.array(decision.q, np.uint8)
    applied = [c.t for c in res.q_log]
    t_clear = res.clearings()[0]
    t_switch = min(applied) if applied else t_clear + 0.5
    print(f"recorded {n} messages in {wall:.1f}s wall; decision {decision.decision_id}: "
          f"q={chosen.tolist()} for {list(decision.dc_ids)} "
          f"(estimated S {decision.ta_chosen:.4g} vs all off {decision.ta_all_off:.4g}, "
          f"{decision.inference_time_s * 1e3:.2f} ms), applied at t={t_switch:.3f}s")
    fault = Fault(fault_bus, case.spec.t_fault, case.spec.t_clear)
    schemes = counterfactuals(case, None, fault, chosen, t_switch, args.horizon, best=args.best,
                              engine=plant_engine(spec))
    S_loop = res.S
    S_none = schemes[0].S
    rows = [("DIC closed loop (this run)", chosen, S_loop)] + [(s.name, s.q, s.S) for s in schemes]
    print(f"{'scheme':30s} {'q':>22s} {'Total Action':>13s} {'vs no DC':>9s}")
    for name, q, S in rows:
        print(f"{name:30s} {str(q.tolist()):>22s} {S:13.5g} {100 * (1 - S / S_none):8.1f}%")
    png = plot_energy(out / "energy.png", res.t, res.E, schemes,
                      t0=res.t0, title=f"{case.case_id}: fault at bus {fault_bus}")
    write_report(out / "README.md", case, fault, decision, rows, png, out / "bag", wall)
    fixed = next(s for s in schemes if s.name == "fixed set")
    print(f"wrote {out / 'README.md'}, {png.name} and the bag {out / 'bag'}")
    print(f"demo case={case.case_id} fault={fault_bus} q={''.join(map(str, chosen))} "
          f"S_dic={S_loop:.5g} S_nodc={S_none:.5g} S_fixed={fixed.S:.5g} "
          f"reduction_vs_nodc={100 * (1 - S_loop / S_none):.1f}%")
    return 0


def register(cli) -> None:
    p = cli.command("demo", help="The main job: the graph in closed loop on one fault, with a "
                    "report, a plot and a bag.", func=run)
    p.add_argument("--case", default="wecc179",
                   help="case with a shipped model: wecc179 (default, the paper's wNAPS) or kundur")
    p.add_argument("--graph", help="graph file (default config/graph/<case>.yaml)")
    p.add_argument("--model", help="surrogate folder (default models/<case>/default)")
    p.add_argument("--fault-bus", type=int, default=0, help="default: the graph's, else the case's first")
    p.add_argument("--horizon", type=float, default=20.0, help="simulated seconds")
    p.add_argument("--real-time-factor", type=float, default=1.0,
                   help="1 = wall-clock pace (default: the graph's latencies are then real); "
                   "0 = as fast as possible (the plant may outrun the graph)")
    p.add_argument("--best", action="store_true", help="also simulate every combination")
    p.add_argument("--out", help="output folder (default runs/demo/<case>)")
    p.add_argument("--timeout", type=float, default=900.0, help="wall seconds")
    p.add_argument("--verbose", action="store_true", help="show the nodes' logs")
    p.add_argument("--view", action="store_true", help="also start the live view (tac view) "
                   "and print the address to open in Foxglove")
    p.add_argument("--view-port", type=int, default=8765, help="its port (default 8765)")
