"""`tac keys init` (the coordinator's key pair for a graph) and `tac bench auth` (what signing
and verifying costs per command). Policy: tac.runtime.auth."""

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
    from tac.runtime.auth import write_keypair

    root = _repo_root()
    if a.out:
        out = Path(a.out)
    elif a.graph:
        out = root / "keys" / Path(a.graph).stem
    else:
        raise ConfigError("tac keys init: give --graph FILE (keys in keys/<graph name>/) or "
                          "--out DIR")
    out = out if out.is_absolute() else Path.cwd() / out
    kp = write_keypair(out, force=a.force)
    print(f"private key: {kp.private} (mode 0600: the coordinator's, keep it to that host)")
    print(f"public key:  {kp.public} (every agent's)")
    print(f"key id:      {kp.key_id}")
    print("in the graph file (paths relative to the repository root, or absolute):")
    print(f"keys: {{private: {_shown(kp.private.resolve(), root)}, "
          f"public: {_shown(kp.public.resolve(), root)}}}")
    print("by hand: -p signing_key:=<private> on the coordinator, -p verify_key:=<public> on "
          "each agent")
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


def bench_auth(n: int = 2000, n_dc: int = 7) -> dict:
    """Per-command cost, microseconds: signing (the coordinator), the Ed25519 check alone and
    the agent's whole check (CommandVerifier.check: signature, window, order); a decision of
    ``n_dc`` DCs signed as the coordinator does (its commands and the decision record)."""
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
    return out


def cmd_bench_auth(a: argparse.Namespace) -> int:
    import cryptography

    r = bench_auth(a.n, a.n_dc)
    print(f"cryptography {cryptography.__version__} (Ed25519, OpenSSL), {r['n']} commands")
    names = {"sign": "sign one command (coordinator)",
             "ed25519_verify": "Ed25519 verify alone",
             "agent_check": "agent check (verify + window + order)",
             "decision_sign_all": f"whole decision signed ({r['n_dc']} commands + record)"}
    for k, label in names.items():
        x = r[k]
        print(f"{label:<46} p50={x['p50_us']:8.1f} us  p99={x['p99_us']:8.1f} us  "
              f"mean={x['mean_us']:8.1f} us")
    print(f"auth sign_us={r['sign']['p50_us']:.1f} check_us={r['agent_check']['p50_us']:.1f} "
          f"decision_{r['n_dc']}dc_us={r['decision_sign_all']['p50_us']:.1f}")
    return 0


def register(cli) -> None:
    p = cli.command("keys", "init", help="Make the coordinator's Ed25519 key pair for a graph: a "
                    "private key (mode 0600) for the coordinator, a public key for the agents.",
                    func=cmd_keys_init)
    p.add_argument("--graph", default="", help="graph file; the keys go to keys/<its name>/ "
                   "in the repository (git-ignored)")
    p.add_argument("--out", default="", help="folder for coordinator.key and coordinator.pub "
                   "(instead of keys/<graph name>/)")
    p.add_argument("--force", action="store_true", help="replace an existing key pair")
    p = cli.command("bench", "auth", help="Cost per command of signing (coordinator) and "
                    "verifying (agent), microseconds.", func=cmd_bench_auth)
    p.add_argument("--n", type=int, default=2000, help="commands timed (default 2000)")
    p.add_argument("--n-dc", type=int, default=7, help="DCs in the timed decision (default 7)")
