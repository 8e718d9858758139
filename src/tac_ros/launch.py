"""Start a set of nodes as separate processes (through `tac run`, i.e. the ament index) and stop
them together: SIGINT to all, then SIGTERM/SIGKILL to stragglers."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field

from tac_ros.workspace import ros_env


@dataclass
class NodeProcess:
    package: str
    executable: str
    ros_args: list[str] = field(default_factory=list)
    name: str = ""

    def argv(self) -> list[str]:
        args = [sys.executable, "-m", "tac.cli", "run", self.package, self.executable]
        ros = list(self.ros_args) + (["-r", f"__node:={self.name}"] if self.name else [])
        return args + (["--ros-args", *ros] if ros else [])


class ProcessGroup:
    """Context manager: the processes run while inside it."""

    def __init__(self, nodes: list[NodeProcess], env: dict[str, str] | None = None,
                 quiet: bool = False) -> None:
        self.nodes, self.env, self.quiet = nodes, env or ros_env(), quiet
        self.procs: list[subprocess.Popen] = []

    def __enter__(self) -> ProcessGroup:
        out = subprocess.DEVNULL if self.quiet else None
        for n in self.nodes:
            self.procs.append(subprocess.Popen(n.argv(), env=self.env, stdout=out, stderr=out))
        return self

    def alive(self) -> list[bool]:
        return [p.poll() is None for p in self.procs]

    def stop(self, timeout: float = 10.0) -> list[int]:
        for p in self.procs:
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
        end = time.monotonic() + timeout
        for p in self.procs:
            try:
                p.wait(max(0.1, end - time.monotonic()))
            except subprocess.TimeoutExpired:
                p.terminate()
                try:
                    p.wait(3)
                except subprocess.TimeoutExpired:
                    p.kill()
                    p.wait()
        return [p.returncode for p in self.procs]

    def __exit__(self, *exc) -> None:
        self.stop()
