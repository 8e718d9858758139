"""`tac run` and `tac nodes`: ros2 run / ros2 pkg executables through the ament index."""

from __future__ import annotations

import argparse
import os

from tac_ros.workspace import ros_env


def _use_workspace_env() -> dict[str, str]:
    env = ros_env()
    os.environ.update(env)  # ament_index_python reads AMENT_PREFIX_PATH at call time
    return env


def _run(args: argparse.Namespace) -> int:
    from tac_tools.ament import resolve_executable

    env = _use_workspace_env()
    exe = resolve_executable(args.package, args.executable)
    argv = [str(exe), *args.argv, *args.extra]
    os.execve(argv[0], argv, env)  # replaces this process, as `ros2 run` behaves for signals
    return 0  # unreachable


def _nodes(args: argparse.Namespace) -> int:
    from tac_tools.ament import packages

    _use_workspace_env()
    found = packages(args.prefix)
    if not found:
        print(f"no packages starting with {args.prefix!r} in the ament index "
              "(run `make setup` first)")
        return 1
    for pkg, exes in found.items():
        for exe in exes or ["(no executables)"]:
            print(f"{pkg} {exe}")
    return 0


def register(cli) -> None:
    p = cli.command("run", help="Run a package's executable, resolved as `ros2 run` does.",
                    func=_run)
    p.add_argument("package")
    p.add_argument("executable")
    p.add_argument("argv", nargs=argparse.REMAINDER, help="passed on, e.g. --ros-args -p x:=1")
    p.set_defaults(accepts_extra=True)
    p = cli.command("nodes", help="List packages and their executables (ament index).",
                    func=_nodes)
    p.add_argument("--prefix", default="tac_", help="package-name prefix (default: tac_)")
