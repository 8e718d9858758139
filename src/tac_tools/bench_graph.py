"""`tac bench graph`: fault-clear -> every agent applied over DDS, and the plant's real-time
factor with the whole graph running as processes.

1. Latency: a lone coordinator and one agent process per DC run on wall time with zero injected
   latency (and a key pair made for the run: the commands are signed and verified); this process plays the supervisor and the plant: it sends pre-fault frames, the fault
   events, and the frames of y02's span after clearing (tac.grid.features; the last one is the
   trigger, and the clock starts when it is sent: the span itself, 0.15 s of sim time after
   clearing at 60 fps, is the measurement's, not the graph's), then waits for every agent's
   DcStatus carrying the new decision. The supervisor's lag time is not in this path (frames go
   straight to the coordinator; add ``lag_time_s`` for the live graph). y0 values come from the
   case's data set when there is one, else from batch-engine simulations of the case's faults
   made here (one per fault bus), so the bench runs in a fresh clone.
2. Real time: the case's graph file as separate processes (``tac launch``), the plant paced at
   real time with its PMUs at their reporting rate; an outside subscriber (raw: it counts, it
   does not deserialise) measures sim time over wall time on /clock and the PMU rate it
   receives, and reads the rate the supervisor received from its /diagnostics. Then the same
   graph with the plant asked for 2x real time: how far above real time it can step (the
   margin). Before both, the plant alone (no DDS): this machine's speed at the time, to read
   the figures by. The last line is
   ``graph case=<case> rtf=<x> clear_to_applied_p99_ms=<y>``.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np

from tac.errors import ArtifactError
from tac.runtime.run_result import RunResult
from tac_ros.workspace import repo_root, ros_env
from tac_tools.launch import NodeProcess, ProcessGroup


def _frames_for(y0, tie, gens, ref):
    names = [f"p[{t}]" for t in tie] + [f"f[{b}]" for b in gens] + [f"f[{ref}]"]
    n = len(tie)
    pre = list(y0[:n]) + [60.0] * (len(gens) + 1)
    post = list(y0[:n]) + [60.0 + v for v in y0[n:]] + [60.0]
    return names, pre, post


def _frame(names, values, t: float):
    """A supervisor frame: every channel measured on time (quality OK), stamped t."""
    from tac_msgs.msg import PmuFrame
    from tac_ros.convert import to_stamp

    m = PmuFrame(channel_names=names, values=values, quality=[PmuFrame.QUALITY_OK] * len(names))
    m.header.stamp = to_stamp(t)
    return m


def bench(case_name: str, events: int, timeout: float, model_path: str = "") -> dict:
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from rclpy.executors import SingleThreadedExecutor

    from tac.grid import load_case
    from tac.grid.features import FEATURES
    from tac.learn import load_model
    from tac.runtime import auth, parse_feature_names, topics
    from tac_msgs.msg import DcStatus, FaultEvent, PmuFrame
    from tac_ros import qos
    from tac_ros.convert import to_stamp

    root = repo_root()
    case = load_case(case_name)
    model_dir = Path(model_path) if model_path else root / "models" / case.case_id / "default"
    model = load_model(model_dir, case_hash=case.hash)
    tie, gens = parse_feature_names(model.y0_names)
    y0s = realistic_y0(case, events)
    wall = ["-p", "use_sim_time:=false", "-p", f"case:={case_name}"]
    # signed, as in a graph with `keys: auto`: this probe signs as the plant and the supervisor
    ring = auth.ephemeral_keyring(auth.ring_names(model.dc_ids))
    plant = auth.load_signer(ring.private(auth.KEY_PLANT))
    supervisor = auth.load_signer(ring.private(auth.KEY_SUPERVISOR))

    def keyed(name):
        return [a for k, v in ring.params(name).items() for a in ("-p", f"{k}:={v}")]
    procs = [NodeProcess("tac_coordinator", "coordinator", wall + [
        "-p", f"model:={model_dir.resolve()}", *keyed(auth.KEY_COORDINATOR)])]
    procs += [NodeProcess("tac_ibr_agents", "ibr_agent", wall + ["-p", f"dc_id:={d}",
                          "-p", "heartbeat_period_s:=0.05", *keyed(d)],
                          namespace=topics.agent_namespace("", d), tag=f"ibr_agent_{d}")
              for d in model.dc_ids]
    os.environ.update(ros_env())
    lat = []
    with ProcessGroup(procs, quiet=not os.environ.get("TAC_BENCH_VERBOSE")) as group:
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
        # the coordinator must have heard every agent before the first event (else that event's
        # DCs are left out, and their commands wait for a resend): its per-DC /diagnostics
        heard_by_coordinator: set[str] = set()

        def on_diagnostics(m):
            for st in m.status:
                if st.name.startswith("/coordinator: ") and st.hardware_id in model.dc_ids:
                    if st.level == DiagnosticStatus.OK:
                        heard_by_coordinator.add(st.hardware_id)
                    else:
                        heard_by_coordinator.discard(st.hardware_id)
        node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, on_diagnostics,
                                 qos.RELIABLE)

        def spin_until(pred, tmo):
            end = time.monotonic() + tmo
            while time.monotonic() < end and not pred():
                ex.spin_once(timeout_sec=0.001)
            return pred()
        ready = spin_until(lambda: len(got) == len(model.dc_ids)
                           and heard_by_coordinator >= set(model.dc_ids)
                           and frames.get_subscription_count() > 0
                           and evpub.get_subscription_count() > 0, timeout)
        if not ready or not all(group.alive()):
            raise ArtifactError("bench graph: coordinator/agents did not come up (alive="
                                f"{group.alive()}, DCs the coordinator has heard: "
                                f"{sorted(heard_by_coordinator)})")
        last_stamp = 0.0
        for k in range(events):
            y0 = y0s[k % len(y0s)]
            names, pre, post = _frames_for(y0, tie, gens, case.reference_bus)
            # the coordinator runs on wall time: stamps are wall time, and never before the
            # last frame's (a signed stream's stamps only move forward: tac.runtime.auth)
            t = max(time.time(), last_stamp + 1 / 60)
            for _ in range(5):
                frames.publish(auth.sign_message(supervisor, auth.PMU_FRAME,
                                                 _frame(names, pre, t)))
                t += 1 / 60
                ex.spin_once(timeout_sec=0.0)
            spin_until(lambda: False, 0.02)
            for kind in (FaultEvent.KIND_APPLIED, FaultEvent.KIND_CLEARED):
                e = FaultEvent(event_id=k + 1, kind=kind, bus=case.fault_buses[0],
                               fault_time_s=t, clear_time_s=t + 0.05)
                e.header.stamp = to_stamp(t)
                evpub.publish(auth.sign_message(plant, auth.FAULT_EVENT, e))
            spin_until(lambda: False, 0.02)
            want = k + 1
            # the frames of y02's span after clearing (tac.grid.features); timed from the last
            stamps = FEATURES.report_times(t + 0.05, case.spec.f_nominal)
            for ts in stamps[:-1]:
                frames.publish(auth.sign_message(supervisor, auth.PMU_FRAME,
                                                 _frame(names, post, float(ts))))
            spin_until(lambda: False, 0.01)
            m = _frame(names, post, float(stamps[-1]))
            last_stamp = float(stamps[-1])
            t0 = time.perf_counter()  # from the supervisor signing its last frame
            frames.publish(auth.sign_message(supervisor, auth.PMU_FRAME, m))
            ok = spin_until(lambda w=want: all(got[d][0] == w for d in model.dc_ids), 5.0)
            if ok:
                lat.append((max(got[d][1] for d in model.dc_ids) - t0) * 1e3)
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
    a = np.asarray(lat)
    if not len(a):
        raise ArtifactError(f"bench graph: none of the {events} events reached every agent "
                            "(the coordinator decided nothing: see its /diagnostics)")
    return {"events": events, "completed": len(a), "p50_ms": float(np.percentile(a, 50)),
            "p99_ms": float(np.percentile(a, 99)), "max_ms": float(a.max()),
            "n_dc": len(model.dc_ids)}


def realistic_y0(case, n: int) -> list[np.ndarray]:
    """y0 vectors of real events: the case's data set when present, else one batch-engine
    simulation per fault bus of the case (all DCs off; y0 does not depend on the DCs)."""
    from tac.data.dataset import Dataset
    from tac.grid.batch.run import BatchPlant, run_events

    try:
        evs = list(Dataset.open(repo_root() / "data" / case.case_id).events())[:n]
    except ArtifactError:
        evs = []
    if evs:
        return [np.concatenate([e.y01, e.y02]) for e in evs]
    plant = BatchPlant.build(case)
    sp = case.spec
    res = run_events(plant, list(case.fault_buses), np.zeros((1, len(case.dc_ids)), np.uint8),
                     sp.t_switch, sp.t_switch + 0.1, raise_pre=False)
    out = [np.concatenate([r.y01, r.y02]) for r in res if not r.info.get("error")]
    if not out:
        raise ArtifactError(f"bench graph: no fault of case {case.case_id} gave y0")
    return out


def graph_rtf(graph: Path, horizon: float, timeout: float, pace: float = 1.0,
              intake: str = "batch") -> dict:
    """The graph file as processes, plant paced at ``pace`` x real time (0: unpaced, its timer
    then spins the node flat out, so ask for more than it reaches instead to see the margin):
    sim over wall time on /clock (from the first tick to the horizon, measured outside the
    plant) and the PMU rate received, here and at the supervisor. ``intake``: the supervisor's
    (``batch``: one PmuBatch per step, this probe reads it too; ``per_pmu``: one topic per
    PMU, this probe counts each without deserialising)."""
    import tempfile

    import rclpy
    from rosgraph_msgs.msg import Clock

    from tac.runtime import pmu_batch, topics
    from tac_msgs.msg import PmuBatch, PmuSample
    from tac_ros import qos
    from tac_ros.convert import to_seconds
    from tac_ros.node import make_executor
    from tac_tools.graph import load_graph, processes

    spec = load_graph(graph)
    out = Path(tempfile.mkdtemp(prefix="tac-bench-graph-")) / "run"
    over = {"grid_sim": {"real_time_factor": pace, "horizon_s": horizon,
                         "result_path": str(out)}, "supervisor": {"pmu_intake": intake}}
    os.environ.update(ros_env())
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node("tac_bench_rtf", context=ctx)
    ex = make_executor(context=ctx)  # a subscriber of every PMU topic: as cheap as the nodes
    ex.add_node(node)
    ticks: list[tuple[float, float]] = []
    node.create_subscription(Clock, topics.CLOCK,
                             lambda m: ticks.append((time.perf_counter(), to_seconds(m.clock))),
                             qos.CLOCK)
    from tac.grid import load_case

    counts = {c.id: 0 for c in load_case(spec.case, check_network=False).pmus}
    if intake == "batch":  # 30 messages a second: read as the supervisor reads them
        node.create_subscription(PmuBatch, topics.PMU_BATCH,
                                 lambda m: pmu_batch.count_by_pmu(m, counts), qos.PMU)
    else:
        for pid in counts:  # every PMU topic, subscribed first
            # raw: counted, not deserialised (as little CPU taken from the graph as it can)
            node.create_subscription(PmuSample, topics.pmu(pid), lambda m, k=pid: counts.__setitem__(
                k, counts[k] + 1), qos.PMU, raw=True)
    from diagnostic_msgs.msg import DiagnosticArray

    # the supervisor's count of PMU samples received, at the sim time of its /diagnostics
    sup_in: list[tuple[float, int]] = []

    def on_diag(m) -> None:
        for st in m.status:
            if st.name.split(":")[0].rstrip("/").endswith("/supervisor"):
                sup_in.extend((to_seconds(m.header.stamp), int(kv.value))
                              for kv in st.values if kv.key == "samples_in")
    node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, on_diag, qos.RELIABLE)
    with ProcessGroup(processes(spec, str(graph), over), quiet=True) as group:
        end = time.monotonic() + timeout
        why, cpu0 = "", None
        while not out.with_suffix(".json").exists() and not why:
            if time.monotonic() > end:
                why = f"timed out after {timeout:.0f} s"
            why = why or group.poll()
            ex.spin_once(timeout_sec=0.01)
            if cpu0 is None and any(t > 0 for _, t in ticks):  # stepping: the run starts
                cpu0 = (time.perf_counter(), node_cpu(group))
        cpu = cpu_cores(cpu0, node_cpu(group)) if cpu0 is not None and not why else {}
        group.stop()
        failures = group.failure_report()
    node.destroy_node()
    rclpy.try_shutdown(context=ctx)
    if why:
        raise ArtifactError(f"bench graph: the graph did not reach its horizon: {why}"
                            + (f"\n{failures}" if failures else ""))
    res = RunResult.read(out)
    run = [(w, t) for w, t in ticks if t > 0]
    (w0, s0), (w1, s1) = run[0], run[-1]
    n_pmus = len(counts)  # a PMU topic never received counts at 0 fps
    rates = np.array(list(counts.values()), float) / max(s1 - s0, 1e-9)
    return {"rtf_clock": (s1 - s0) / (w1 - w0), "rtf_plant": res.real_time_factor,
            "sim_s": s1 - s0, "wall_s": w1 - w0, "pmus": n_pmus,
            "fps_min": float(rates.min()) if n_pmus else 0.0,
            "fps_mean": float(rates.mean()) if n_pmus else 0.0, "nodes": len(spec.nodes),
            "fps_supervisor": supervisor_fps(sup_in, n_pmus, s0), "cpu": cpu}


def node_cpu(group) -> dict[str, float]:
    """CPU seconds (user + system) each running node process has used so far, by its label
    (Linux /proc); a node already gone is left out."""
    tick = os.sysconf("SC_CLK_TCK")
    out: dict[str, float] = {}
    for run in group.runs:
        try:
            fields = Path(f"/proc/{run.popen.pid}/stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        out[run.node.label] = out.get(run.node.label, 0.0) + (int(fields[11]) + int(fields[12])) / tick
    return out


def cpu_cores(start: tuple[float, dict[str, float]], now: dict[str, float]) -> dict[str, float]:
    """Cores each node used since ``start`` (wall time, CPU seconds by label)."""
    wall = max(time.perf_counter() - start[0], 1e-9)
    return {k: (v - start[1][k]) / wall for k, v in now.items() if k in start[1]}


def cpu_line(cpu: dict[str, float]) -> str:
    """``grid_sim 0.57, supervisor 0.14, coordinator 0.06, 7 agents 0.09; 0.86 in all``."""
    agents = [v for k, v in cpu.items() if k.startswith("ibr_agent")]
    parts = [f"{k} {v:.2f}" for k, v in cpu.items() if not k.startswith("ibr_agent")]
    parts += [f"{len(agents)} agents {sum(agents):.2f}"] if agents else []
    return f"{', '.join(parts)}; {sum(cpu.values()):.2f} in all"


HEADROOM_PACE = 2.0  #: the headroom run's asked real-time factor (above what 2 cores reach)


def plant_alone(case_name: str, seconds: float = 3.0) -> dict:
    """The plant as the node steps it (engine, PMU fleet), without DDS or the other nodes: ms
    per step and the real-time factor it could reach alone. This machine's speed at the time
    of the run (a shared VM's varies by ~2x from hour to hour), to read the graph's figures by."""
    import torch

    from tac.grid import load_case, make_engine
    from tac.runtime.plant import PlantRunner, fleet_configs

    case = load_case(case_name)
    engine = make_engine("batch", case, None)
    runner = PlantRunner(case, engine, fleet_configs(case, ""), engine.dt)
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # as in the node: one thread steps
    try:
        for _ in range(10):
            runner.step()
        n = max(1, int(round(seconds / engine.dt)))
        t0 = time.perf_counter()
        for _ in range(n):
            runner.step()
        wall = time.perf_counter() - t0
    finally:
        torch.set_num_threads(threads)
    return {"step_ms": wall / n * 1e3, "step_s": engine.dt, "rtf": n * engine.dt / wall}


def supervisor_fps(reports: list[tuple[float, int]], n_pmus: int, t_start: float) -> float:
    """PMU samples per PMU per sim second that the supervisor received, between its first
    /diagnostics report after ``t_start`` (the plant's first tick) and its last one; NaN with
    fewer than two."""
    run = sorted((t, n) for t, n in reports if t >= t_start)
    if len(run) < 2 or run[-1][0] <= run[0][0] or n_pmus <= 0:
        return float("nan")
    (t0, n0), (t1, n1) = run[0], run[-1]
    return (n1 - n0) / n_pmus / (t1 - t0)


def run(args: argparse.Namespace) -> int:
    r = bench(args.case, args.events, args.timeout, args.model)
    print(f"fault-clear -> all {r['n_dc']} agents applied over {r['completed']}/{r['events']} "
          f"events (zero injected latency; the supervisor's lag time not in the path): "
          f"p50 {r['p50_ms']:.2f} ms, p99 {r['p99_ms']:.2f} ms, max {r['max_ms']:.2f} ms",
          flush=True)
    graph = Path(args.graph) if args.graph else repo_root() / "config" / "graph" / f"{args.case}.yaml"
    a = plant_alone(args.case)
    print(f"this machine now: the plant alone (batch engine, its PMUs, no DDS) takes "
          f"{a['step_ms']:.2f} ms per {a['step_s'] * 1e3:.1f} ms step: real-time factor "
          f"{a['rtf']:.2f} without the graph", flush=True)
    timeout = args.timeout + 4 * args.horizon
    g = graph_rtf(graph, args.horizon, timeout, intake=args.intake)
    via = "in one PmuBatch per step" if args.intake == "batch" else "on one topic per PMU"
    print(f"graph {graph.name} as processes, PMU samples {via}: {g['sim_s']:.1f} s simulated in "
          f"{g['wall_s']:.1f} s wall on /clock: real-time factor {g['rtf_clock']:.3f} (plant's "
          f"own figure {g['rtf_plant']:.3f}); {g['pmus']} PMUs received at {g['fps_mean']:.1f} "
          f"fps mean, {g['fps_min']:.1f} min (per sim s) here, {g['fps_supervisor']:.1f} fps per "
          f"PMU at the supervisor (its samples_in between its first and last /diagnostics)")
    if g["cpu"]:
        print(f"CPU per node process over the run (cores, of {os.cpu_count()}): "
              f"{cpu_line(g['cpu'])}", flush=True)
    if args.headroom:
        # paced above what it can reach, not unpaced: a zero-period timer would spin the node's
        # executor flat out and take the CPU the step needs
        h = graph_rtf(graph, args.horizon, timeout, pace=HEADROOM_PACE, intake=args.intake)
        print(f"headroom: the same graph with the plant asked for {HEADROOM_PACE:g}x real time: "
              f"real-time factor {h['rtf_clock']:.3f} on /clock (plant's own "
              f"{h['rtf_plant']:.3f}); per sim s, {h['fps_min']:.1f} fps per PMU min here, "
              f"{h['fps_supervisor']:.1f} at the supervisor", flush=True)
    print(f"graph case={args.case} rtf={g['rtf_clock']:.3f} "
          f"clear_to_applied_p99_ms={r['p99_ms']:.3f}")
    return 0


def register(cli) -> None:
    p = cli.command("bench", "graph", help="Latency fault-clear -> agents applied; the graph's "
                    "real-time factor as processes.", func=run)
    p.add_argument("--case", default="wecc179")
    p.add_argument("--events", type=int, default=100, help="fault events timed (>= 50)")
    p.add_argument("--model", default="", help="surrogate folder (default models/<case>/default)")
    p.add_argument("--graph", default="", help="graph file for the RTF run "
                   "(default config/graph/<case>.yaml)")
    p.add_argument("--horizon", type=float, default=20.0, help="simulated s of the RTF run")
    p.add_argument("--timeout", type=float, default=120.0)
    p.add_argument("--intake", choices=("batch", "per_pmu"), default="batch",
                   help="how the supervisor takes PMU samples: one PmuBatch per plant step "
                   "(the graph's default) or one topic per PMU (3,300 messages/s on WECC-179)")
    p.add_argument("--no-headroom", dest="headroom", action="store_false",
                   help="skip the run at 2x real time that shows how far above real time the "
                   "graph can step")
