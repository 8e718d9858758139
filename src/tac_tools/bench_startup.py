"""`tac bench startup`: how long the everyday tools take to start, as a user types them.

Each command runs as its own process (a fresh interpreter, the `tac` console script), several
times; the median wall time is its figure. The ``--help`` runs time what a command costs before
it does anything (the interpreter, `tac`'s registration of that word, argparse); three commands
also run for real: ``tac topic list --spin-time 0`` (rclpy's init and shutdown on a domain of its
own), ``tac keys init`` (a key pair written) and ``tac fault inject`` on a domain with no plant
(rclpy, the service client and its refusal, ``--timeout 0``). Last line:
``startup worst_s=<s> target_s=1.0 over=<commands over the target>``.
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

from tac_ros.workspace import ros_env

TARGET_S = 1.0  #: issue 28: these tools start in at most 1 s


def _tac() -> list[str]:
    exe = shutil.which("tac", path=os.path.dirname(sys.executable) + os.pathsep
                       + os.environ.get("PATH", ""))
    return [exe] if exe else [sys.executable, "-m", "tac.cli"]


def cases(tmp: str) -> list[tuple[str, list[str], bool]]:
    """(label, argv after `tac`, a non-zero status expected)."""
    return [
        ("tac --help", ["--help"], False),
        ("tac topic list --help", ["topic", "list", "--help"], False),
        ("tac topic echo --help", ["topic", "echo", "--help"], False),
        ("tac topic hz --help", ["topic", "hz", "--help"], False),
        ("tac fault inject --help", ["fault", "inject", "--help"], False),
        ("tac keys init --help", ["keys", "init", "--help"], False),
        ("tac topic list --spin-time 0", ["topic", "list", "--spin-time", "0"], False),
        ("tac keys init --out DIR --force", ["keys", "init", "--out", tmp, "--force"], False),
        ("tac fault inject (no plant)", ["fault", "inject", "--bus", "8", "--timeout", "0"], True),
    ]


def time_command(argv: list[str], env: dict[str, str], repeats: int,
                 expect_failure: bool) -> list[float]:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        r = subprocess.run([*_tac(), *argv], env=env, capture_output=True, text=True,
                           timeout=120)
        times.append(time.perf_counter() - t0)
        if (r.returncode != 0) != expect_failure:
            raise SystemExit(f"tac bench startup: `tac {' '.join(argv)}` exited {r.returncode}:"
                             f"\n{r.stderr.strip()[-2000:]}")
    return times


def run(a: argparse.Namespace) -> int:
    env = ros_env()
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env.setdefault("ROS_DOMAIN_ID", str(100 + os.getpid() % 100))  # a domain of its own
    rows = []
    with tempfile.TemporaryDirectory(prefix="tac-bench-startup-") as tmp:
        for label, argv, failing in cases(tmp):
            t = time_command(argv, env, a.repeats, failing)
            rows.append((label, statistics.median(t), max(t)))
            print(f"{label:<36} median {rows[-1][1]:6.3f} s   max {rows[-1][2]:6.3f} s",
                  flush=True)
    worst = max(r[1] for r in rows)
    over = [r[0] for r in rows if r[1] > TARGET_S]
    print(f"startup worst_s={worst:.3f} target_s={TARGET_S} over={len(over)}")
    return 0


def register(cli) -> None:
    p = cli.command("bench", "startup", help="Start-up time of the everyday tools (tac --help, "
                    "topic list/echo/hz, fault inject, keys init): median of fresh processes.",
                    func=run)
    p.add_argument("--repeats", type=int, default=5, help="runs of each command (median)")
