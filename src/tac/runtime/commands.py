"""`tac keys init` (a graph's key ring: a key pair per node) and `tac bench auth` (what signing
and checking costs per command and per signed message). Policy: tac.runtime.auth."""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np

from tac.errors import ConfigError


def _repo_root() -> Path:
    if os.environ.get("TAC_ROOT"):
        return Path(os.environ["TAC_ROOT"]).resolve()
    return Path(__file__).resolve().parents[3]


def _shown(p: Path, root: Path) -> str:
    return str(p.relative_to(root)) if p.is_relative_to(root) else str(p)


def cmd_keys_init(a: argparse.Namespace) -> int:
    from tac.runtime.auth import ring_names, write_keyring

    root = _repo_root()
    if a.graph:
        from tac.config import read_yaml

        data = read_yaml(a.graph, "graph file")  # its case names the DCs
        case = str(data.get("case", "kundur")) if isinstance(data, dict) else ""
    else:
        case = a.case
    if not a.out and not a.graph:
        raise ConfigError("tac keys init: give --graph FILE (keys in keys/<graph name>/) or "
                          "--out DIR --case CASE")
    if not case:
        raise ConfigError("tac keys init --out DIR: give --case CASE (its DCs each get a key "
                          "pair) or --graph FILE")
    from tac.grid import load_case

    dcs = load_case(case, check_network=False).dc_ids
    out = Path(a.out) if a.out else root / "keys" / Path(a.graph).stem
    out = out if out.is_absolute() else Path.cwd() / out
    ring = write_keyring(out, ring_names(dcs), force=a.force)
    print(f"key ring for case {case} in {out}: <name>.key (mode 0600: that node's own, keep it "
          "to its host) and <name>.pub (every node's trusted_keys)")
    for name, kid in ring.key_ids.items():
        print(f"  {name:<12} key id {kid}")
    print("in the graph file (paths relative to the repository root, or absolute):")
    print(f"keys: {{dir: {_shown(out.resolve(), root)}}}")
    print("by hand, each node: -p signing_key:=<dir>/<name>.key -p trusted_keys:=<dir> (name: "
          "plant for grid_sim, supervisor, coordinator, the DC for an ibr_agent)")
    return 0


def _per_op_us(fn, n: int) -> dict:
    times = np.empty(n)
    for i in range(n):
        t0 = time.perf_counter_ns()
        fn(i)
        times[i] = time.perf_counter_ns() - t0
    us = times / 1e3
    return {"p50_us": float(np.percentile(us, 50)), "p99_us": float(np.percentile(us, 99)),
            "mean_us": float(us.mean())}


def _header():
    from types import SimpleNamespace

    return SimpleNamespace(stamp=SimpleNamespace(sec=0, nanosec=0), frame_id="")


def _msg(**fields):
    """A message object as the nodes have it (numeric arrays as array.array, as rclpy's)."""
    from types import SimpleNamespace

    return SimpleNamespace(header=_header(), key_id="", signature=b"", **fields)


def sample_messages(case_name: str, n_dc: int):
    """One of each signed message of the case, at its real size: a step's PmuBatch (every
    PMU), a frame of the supervisor's channels, a DcStatus, a FaultEvent."""
    from array import array

    from tac.grid import load_case
    from tac.pmu import PmuSample
    from tac.repair import SupervisorConfig
    from tac.runtime import pmu_batch
    from tac.runtime.plant import fleet_configs

    case = load_case(case_name, check_network=False)
    pmus = fleet_configs(case)
    samples = [PmuSample(pmu_id=p.pmu_id, seq=7, bus=p.bus, stamp=10.0, frequency=60.01,
                         rocof=0.02, vm=1.01, va=0.3, flow_ids=tuple(p.flows),
                         flows=[123.4] * len(p.flows), stat=0) for p in pmus]
    batch = pmu_batch.pack(samples, 10.0, _msg(pmu_ids=[], stamp_sec=[], stamp_nanosec=[],
                                               seq=[], bus=[], frequency_hz=[], rocof_hz_s=[],
                                               voltage_pu=[], voltage_angle_rad=[], stat=[],
                                               flow_count=[], flow_ids=[], flow_mw=[]))
    for name, code in (("stamp_sec", "i"), ("stamp_nanosec", "I"), ("seq", "Q"), ("bus", "i"),
                       ("frequency_hz", "d"), ("rocof_hz_s", "d"), ("voltage_pu", "d"),
                       ("voltage_angle_rad", "d"), ("stat", "H"), ("flow_count", "H"),
                       ("flow_mw", "d")):
        setattr(batch, name, array(code, list(getattr(batch, name))))
    channels = SupervisorConfig.for_pmus(pmus, fps=pmus[0].fps).channel_names
    frame = _msg(frame_index=300, channel_names=list(channels),
                 values=array("d", [0.5] * len(channels)), quality=array("B", [0] * len(channels)),
                 repair_count=0, worst_latency_s=0.01)
    status = _msg(dc_id=case.dc_ids[0], applied_q=1.0, in_service=True, decision_id=3,
                  p_osc_pu=0.0, p_ref_pu=0.0, command_latency_s=0.149)
    status.header.frame_id = case.dc_ids[0]
    event = _msg(event_id=1, kind=1, bus=case.fault_buses[0], fault_time_s=10.0,
                 clear_time_s=10.05)
    return case, pmus, {"PmuBatch": batch, "PmuFrame": frame, "DcStatus": status,
                        "FaultEvent": event}


def bench_auth(n: int = 2000, n_dc: int = 7, case: str = "wecc179") -> dict:
    """Cost, microseconds: per command, signing (the coordinator), the Ed25519 check alone and
    the agent's whole check (CommandVerifier.check: signature, window, order); a decision of
    ``n_dc`` DCs signed as the coordinator does (its commands and the decision record). Per
    signed message of ``case`` at its real size (a step's PmuBatch, a frame, a DcStatus, a
    FaultEvent): signing and the receiver's whole check (MessageVerifier.check); what that costs
    per second at the graph's rates; and the critical path from clearing to the plant applying
    a q: the last frame signed and checked, the agent's status signed and checked."""
    from tac.runtime import auth
    from tac.runtime.auth import NS, CommandVerifier, Signer, command_bytes

    s = Signer.generate()
    v = CommandVerifier(s.public_key)
    t0 = 10 * NS
    stamps = [t0 + i * 1000 for i in range(n)]
    sigs = [s.sign_command(i + 1, "dc63", 1.0, stamps[i]) for i in range(n)]
    out = {"n": n, "n_dc": n_dc}
    out["sign"] = _per_op_us(lambda i: s.sign_command(i + 1, "dc63", 1.0, stamps[i]), n)
    out["ed25519_verify"] = _per_op_us(
        lambda i: s.public_key.verify(sigs[i], command_bytes(s.key_id, i + 1, "dc63", 1.0,
                                                             stamps[i])), n)
    out["agent_check"] = _per_op_us(
        lambda i: v.check("dc63", i + 1, 1.0, stamps[i], s.key_id, sigs[i], stamps[i]), n)
    if v.rejected:
        raise RuntimeError(f"bench auth: {v.rejected} genuine commands refused")
    dcs = [f"dc{k}" for k in range(n_dc)]
    q = [1.0] * n_dc

    def decision(i):
        for d in dcs:
            s.sign_command(i + 1, d, 1.0, stamps[i])
        s.sign_decision(i + 1, i + 1, dcs, q, stamps[i])
    out["decision_sign_all"] = _per_op_us(decision, max(1, n // 10))

    c, pmus, msgs = sample_messages(case, n_dc)
    kinds = {"PmuBatch": auth.PMU_BATCH, "PmuFrame": auth.PMU_FRAME, "DcStatus": auth.DC_STATUS,
             "FaultEvent": auth.FAULT_EVENT}
    sizes = {"PmuBatch": len(msgs["PmuBatch"].pmu_ids), "PmuFrame":
             len(msgs["PmuFrame"].channel_names)}
    m_n = max(50, n // 4)
    per_msg = {}
    for name, kind in kinds.items():
        m = msgs[name]
        ver = auth.MessageVerifier(kind, {"x": s.public_key}, window_s=1e9)

        def sign(i, m=m, kind=kind):
            m.header.stamp.sec = 10 + i
            auth.sign_message(s, kind, m)

        def check(i, m=m, kind=kind, ver=ver, name=name):
            m.header.stamp.sec = 10 + i
            auth.sign_message(s, kind, m)
            t = time.perf_counter_ns()
            why = ver.check("x", m, (10 + i) * NS)
            if why is not None:
                raise RuntimeError(f"bench auth: a genuine {name} refused: {why}")
            return time.perf_counter_ns() - t
        per_msg[name] = {"sign": _per_op_us(sign, m_n), "check": _timed_us(check, m_n)}
    out["messages"] = per_msg
    out["sizes"] = sizes
    fps = float(pmus[0].fps)  # frames per second (the supervisor's)
    steps = 1.0 / c.spec.dt  # batches per second: one per plant step (the case's step)
    heartbeat = 10.0  # DcStatus per second per agent (heartbeat_period_s 0.1)
    n_agents = len(c.dc_ids)
    mean = {k: {kk: vv["mean_us"] for kk, vv in x.items()} for k, x in per_msg.items()}
    # per second of the graph: who signs, who checks (statuses: the plant and the coordinator)
    out["per_second_ms"] = {
        "PmuBatch": steps * (mean["PmuBatch"]["sign"] + mean["PmuBatch"]["check"]) / 1e3,
        "PmuFrame": fps * (mean["PmuFrame"]["sign"] + mean["PmuFrame"]["check"]) / 1e3,
        "DcStatus": n_agents * heartbeat * (mean["DcStatus"]["sign"]
                                            + 2 * mean["DcStatus"]["check"]) / 1e3}
    out["rates"] = {"fps": fps, "steps": steps, "agents": n_agents, "heartbeat_hz": heartbeat}

    # the critical path from clearing to the plant applying q, what authentication adds: the
    # last frame of y02's span signed (supervisor) and checked (coordinator), the agent's
    # status signed (agent) and checked (plant); the commands were signed before this issue
    fr, st = msgs["PmuFrame"], msgs["DcStatus"]
    vf = auth.MessageVerifier(auth.PMU_FRAME, {"x": s.public_key}, window_s=1e9)
    vs = auth.MessageVerifier(auth.DC_STATUS, {"x": s.public_key}, window_s=1e9)

    def path(i):
        fr.header.stamp.sec = st.header.stamp.sec = 10 + i
        auth.sign_message(s, auth.PMU_FRAME, fr)
        vf.check("x", fr, (10 + i) * NS)
        auth.sign_message(s, auth.DC_STATUS, st)
        vs.check("x", st, (10 + i) * NS)
    out["critical_path"] = _per_op_us(path, m_n)
    out["case"] = c.case_id
    return out


def _timed_us(fn, n: int) -> dict:
    """Like _per_op_us, for a function that times its own part (returns ns)."""
    us = np.array([fn(i) for i in range(n)], dtype=float) / 1e3
    return {"p50_us": float(np.percentile(us, 50)), "p99_us": float(np.percentile(us, 99)),
            "mean_us": float(us.mean())}


def cmd_bench_auth(a: argparse.Namespace) -> int:
    import cryptography

    r = bench_auth(a.n, a.n_dc, a.case)
    print(f"cryptography {cryptography.__version__} (Ed25519, OpenSSL), {r['n']} commands")
    names = {"sign": "sign one command (coordinator)",
             "ed25519_verify": "Ed25519 verify alone",
             "agent_check": "agent check (verify + window + order)",
             "decision_sign_all": f"whole decision signed ({r['n_dc']} commands + record)"}
    for k, label in names.items():
        x = r[k]
        print(f"{label:<46} p50={x['p50_us']:8.1f} us  p99={x['p99_us']:8.1f} us  "
              f"mean={x['mean_us']:8.1f} us")
    print(f"signed messages of case {r['case']} ({r['sizes']['PmuBatch']} PMUs a batch, "
          f"{r['sizes']['PmuFrame']} channels a frame):")
    for name, x in r["messages"].items():
        for op in ("sign", "check"):
            y = x[op]
            print(f"  {name + ' ' + op:<44} p50={y['p50_us']:8.1f} us  p99={y['p99_us']:8.1f} "
                  f"us  mean={y['mean_us']:8.1f} us")
    rt = r["rates"]
    print(f"per second of the graph ({rt['steps']:g} batches, {rt['fps']:g} frames, "
          f"{rt['agents']} agents at "
          f"{rt['heartbeat_hz']:g} Hz, each status checked by the plant and the coordinator):")
    for name, ms in r["per_second_ms"].items():
        print(f"  {name:<12} {ms:7.2f} ms of CPU per s")
    cp = r["critical_path"]
    print(f"critical path added (frame signed + checked, status signed + checked): "
          f"p50={cp['p50_us']:.1f} us p99={cp['p99_us']:.1f} us")
    print(f"auth sign_us={r['sign']['p50_us']:.1f} check_us={r['agent_check']['p50_us']:.1f} "
          f"decision_{r['n_dc']}dc_us={r['decision_sign_all']['p50_us']:.1f} "
          f"critical_path_p99_us={cp['p99_us']:.1f} "
          f"per_second_ms={sum(r['per_second_ms'].values()):.2f}")
    return 0


def register(cli) -> None:
    p = cli.command("keys", "init", help="Make a graph's key ring: an Ed25519 key pair per node "
                    "(coordinator, plant, supervisor, one per agent named by its DC): <name>.key "
                    "(mode 0600) and <name>.pub.", func=cmd_keys_init)
    p.add_argument("--graph", default="", help="graph file; the keys go to keys/<its name>/ "
                   "in the repository (git-ignored), for its case's DCs")
    p.add_argument("--out", default="", help="folder for the key ring (instead of "
                   "keys/<graph name>/)")
    p.add_argument("--case", default="", help="with --out: the case whose DCs get key pairs")
    p.add_argument("--force", action="store_true", help="replace existing key pairs")
    p = cli.command("bench", "auth", help="Cost per command of signing (coordinator) and "
                    "verifying (agent), microseconds.", func=cmd_bench_auth)
    p.add_argument("--n", type=int, default=2000, help="commands timed (default 2000)")
    p.add_argument("--n-dc", type=int, default=7, help="DCs in the timed decision (default 7)")
    p.add_argument("--case", default="wecc179", help="case whose signed messages are timed at "
                   "their real size (default wecc179)")
