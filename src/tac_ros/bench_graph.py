"""`tac bench graph`: fault-clear -> every agent applied, over DDS between processes.

A lone coordinator and one agent process per DC run on wall time with zero injected latency; this
process plays the supervisor and the plant: it sends pre-fault frames, the fault events, and the
first frame after clearing (the trigger), then waits for every agent's DcStatus carrying the new
decision. y0 values come from a real data-set event. Also measures the plant's real-time factor.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np

from tac.errors import ArtifactError
from tac_ros.launch import NodeProcess, ProcessGroup
from tac_ros.workspace import repo_root, ros_env


def _frames_for(y0, tie, gens, ref):
    names = [f"p[{t}]" for t in tie] + [f"f[{b}]" for b in gens] + [f"f[{ref}]"]
    n = len(tie)
    pre = list(y0[:n]) + [60.0] * (len(gens) + 1)
    post = list(y0[:n]) + [60.0 + v for v in y0[n:]] + [60.0]
    return names, pre, post


def bench(case_name: str, events: int, timeout: float, model_path: str = "") -> dict:
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from tac.data.dataset import Dataset
    from tac.grid import load_case
    from tac.learn import load_model
    from tac.runtime import parse_feature_names
    from tac_msgs.msg import DcStatus, FaultEvent, PmuFrame
    from tac_ros import qos, topics
    from tac_ros.convert import to_stamp

    root = repo_root()
    case = load_case(case_name)
    model_dir = Path(model_path) if model_path else root / "models" / case.case_id / "default"
    model = load_model(model_dir, case_hash=case.hash)
    tie, gens = parse_feature_names(model.feature_names)
    data_dir = root / "data" / case.case_id
    try:
        evs = list(Dataset.open(data_dir).events())[:events]
    except ArtifactError:
        evs = []
    if not evs:
        raise ArtifactError(f"{data_dir}: need a data set for realistic y0 (tac data generate)")
    wall = ["-p", "use_sim_time:=false"]
    procs = [NodeProcess("tac_coordinator", "coordinator", wall + [
        "-p", f"case:={case_name}", "-p", f"model:={model_dir.resolve()}"])]
    procs += [NodeProcess("tac_ibr_agents", "ibr_agent", wall + ["-p", f"dc_id:={d}",
                          "-p", "heartbeat_period_s:=0.05"], name=f"bench_agent_{d}")
              for d in model.dc_ids]
    os.environ.update(ros_env())
    lat = []
    with ProcessGroup(procs, quiet=True) as group:
        ctx = rclpy.Context()
        rclpy.init(context=ctx)
        node = rclpy.create_node("tac_bench_graph", context=ctx)
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        frames = node.create_publisher(PmuFrame, topics.FRAMES, qos.RELIABLE)
        evpub = node.create_publisher(FaultEvent, topics.EVENTS, qos.RELIABLE)
        got: dict[str, tuple[int, float]] = {}

        def on_status(m):
            got[m.dc_id] = (m.decision_id, time.perf_counter())
        for d in model.dc_ids:
            node.create_subscription(DcStatus, topics.dc_status(d), on_status, qos.RELIABLE)

        def spin_until(pred, tmo):
            end = time.monotonic() + tmo
            while time.monotonic() < end and not pred():
                ex.spin_once(timeout_sec=0.001)
            return pred()
        ready = spin_until(lambda: len(got) == len(model.dc_ids)
                           and frames.get_subscription_count() > 0
                           and evpub.get_subscription_count() > 0, timeout)
        if not ready or not all(group.alive()):
            raise ArtifactError("bench graph: coordinator/agents did not come up "
                                f"(alive={group.alive()})")
        t = 10.0
        for k, ev in enumerate(evs * max(1, -(-events // len(evs)))):
            if k >= events:
                break
            names, pre, post = _frames_for(np.concatenate([ev.y01, ev.y02]), tie, gens,
                                           case.reference_bus)
            for _ in range(5):
                m = PmuFrame(channel_names=names, values=pre)
                m.header.stamp = to_stamp(t)
                frames.publish(m)
                t += 1 / 60
                ex.spin_once(timeout_sec=0.0)
            spin_until(lambda: False, 0.02)
            for kind in (FaultEvent.KIND_APPLIED, FaultEvent.KIND_CLEARED):
                e = FaultEvent(event_id=k + 1, kind=kind, bus=ev.fault["bus"], fault_time_s=t,
                               clear_time_s=t + 0.05)
                evpub.publish(e)
            spin_until(lambda: False, 0.02)
            want = k + 1
            m = PmuFrame(channel_names=names, values=post)
            m.header.stamp = to_stamp(t + 0.06)
            t0 = time.perf_counter()
            frames.publish(m)
            ok = spin_until(lambda w=want: all(got[d][0] == w for d in model.dc_ids), 5.0)
            if ok:
                lat.append((max(got[d][1] for d in model.dc_ids) - t0) * 1e3)
            t += 1.0
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
    a = np.asarray(lat)
    return {"events": events, "completed": len(a), "p50_ms": float(np.percentile(a, 50)),
            "p99_ms": float(np.percentile(a, 99)), "max_ms": float(a.max()),
            "n_dc": len(model.dc_ids)}


def plant_rtf(case_name: str, horizon: float, fault_bus: int) -> dict:
    """Real-time factor of the plant stepping alone at its PMU rate (no DDS peers)."""
    from tac.grid import Fault, load_case, make_engine
    from tac.runtime.plant import PlantRunner, fleet_configs

    case = load_case(case_name)
    eng = make_engine("andes", case)
    plant = PlantRunner(case, eng, fleet_configs(case), eng.dt)
    plant.schedule_fault(Fault(fault_bus or case.fault_buses[0], case.spec.t_fault,
                               case.spec.t_clear))
    n, t0 = 0, time.perf_counter()
    while plant.t < horizon - 1e-9:
        n += len(plant.step().samples)
    wall = time.perf_counter() - t0
    return {"rtf": horizon / wall, "wall_s": wall, "samples": n,
            "fps": fleet_configs(case)[0].fps, "pmus": len(plant.fleet.streams)}


def run(args: argparse.Namespace) -> int:
    r = bench(args.case, args.events, args.timeout, args.model)
    print(f"fault-clear -> all {r['n_dc']} agents applied over {r['completed']}/{r['events']} "
          f"events: p50 {r['p50_ms']:.2f} ms, p99 {r['p99_ms']:.2f} ms, max {r['max_ms']:.2f} ms")
    p = plant_rtf(args.plant_case or args.case, args.horizon, 0)
    print(f"plant {args.plant_case or args.case}: {p['pmus']} PMUs at {p['fps']} fps, "
          f"{args.horizon:.0f} s simulated in {p['wall_s']:.1f} s: real-time factor {p['rtf']:.2f}")
    print(f"graph p50_ms={r['p50_ms']:.3f} p99_ms={r['p99_ms']:.3f} plant_rtf={p['rtf']:.2f}")
    return 0


def register(cli) -> None:
    p = cli.command("bench", "graph", help="Latency fault-clear -> agents applied; plant RTF.",
                    func=run)
    p.add_argument("--case", default="kundur")
    p.add_argument("--events", type=int, default=100)
    p.add_argument("--model", default="", help="surrogate folder (default models/<case>/default)")
    p.add_argument("--plant-case", default="", help="case for the plant RTF (default --case)")
    p.add_argument("--horizon", type=float, default=10.0, help="simulated s for the plant RTF")
    p.add_argument("--timeout", type=float, default=60.0)
