"""Start a graph's nodes as separate processes and supervise them, as ``ros2 launch`` does.

* Each node runs its package's executable, resolved through the ament index as ``tac run`` /
  ``ros2 run`` do; its output (stdout and stderr) is printed line by line behind ``[name]``.
* A node that exits is logged with its exit code, and its last lines when it failed. The others
  keep running, unless the node is ``required``: then the graph stops (ros2 launch's
  ``on_exit=Shutdown()``). A node with ``respawn`` is started again ``respawn_delay`` s later
  (ros2 launch's ``respawn`` / ``respawn_delay``). :meth:`ProcessGroup.poll` applies this.
* :meth:`ProcessGroup.stop`: SIGINT to every node still running, SIGTERM to those left after
  ``timeout`` s, SIGKILL 3 s later. A TAC node stops within about a second of SIGINT or SIGTERM,
  whatever it is doing (:func:`tac_ros.node.run_node`).
"""

from __future__ import annotations

import os
import signal
import subprocess
import threading
import time
from collections import deque
from dataclasses import dataclass, field

from tac_ros.workspace import ros_env

TAIL = 20  #: lines of a failed node's output repeated in its exit report
PLANT, READY_LINE = "grid_sim", "graph ready:"  #: the plant logs this once every peer is up
CLEAN = (0, -signal.SIGINT)  #: exit codes that are a clean stop
_print_lock = threading.Lock()


def say(line: str) -> None:
    with _print_lock:
        print(line, flush=True)


def describe_code(code: int) -> str:
    """``-9 (SIGKILL)`` for a signal, else the code."""
    if code < 0:
        try:
            return f"{code} ({signal.Signals(-code).name})"
        except ValueError:
            pass
    return str(code)


@dataclass
class NodeProcess:
    package: str
    executable: str
    ros_args: list[str] = field(default_factory=list)
    name: str = ""  #: node name (a ``__node`` remap) when not the executable's default
    required: bool = False
    respawn: bool = False
    respawn_delay: float = 0.0
    namespace: str = ""  #: the node's namespace (``__ns``), e.g. ``/ibr/dc6``
    tag: str = ""  #: how the launcher's log names it (default: name or executable)

    @property
    def label(self) -> str:
        return self.tag or self.name or self.executable

    def args(self) -> list[str]:
        ros = list(self.ros_args) + (["-r", f"__node:={self.name}"] if self.name else [])
        ros += ["-r", f"__ns:={self.namespace}"] if self.namespace not in ("", "/") else []
        return ["--ros-args", *ros] if ros else []

    def command(self) -> str:
        """As `tac run` would be given it."""
        return " ".join([self.package, self.executable, *self.args()])


def resolve(node: NodeProcess, env: dict[str, str]) -> str:
    """The node's executable in the ament index of `env` (ament_index reads os.environ)."""
    from tac_tools.ament import resolve_executable

    saved = os.environ.get("AMENT_PREFIX_PATH")
    os.environ["AMENT_PREFIX_PATH"] = env.get("AMENT_PREFIX_PATH", "")
    try:
        return str(resolve_executable(node.package, node.executable))
    finally:
        if saved is None:
            os.environ.pop("AMENT_PREFIX_PATH", None)
        else:
            os.environ["AMENT_PREFIX_PATH"] = saved


def _libc_prctl():
    import ctypes

    try:
        return ctypes.CDLL("libc.so.6", use_errno=True).prctl
    except OSError:
        return None


_PRCTL = _libc_prctl()  # looked up here, in the parent: a forked child must not import


def _die_with_parent() -> None:
    """In the child: SIGTERM when the launcher dies, even by SIGKILL (Linux PR_SET_PDEATHSIG),
    so that a killed launcher never leaves orphaned nodes on the domain."""
    if _PRCTL is not None:
        _PRCTL(1, signal.SIGTERM)  # PR_SET_PDEATHSIG


class _Run:
    """One start of a node: its process, and the last lines of its output (a reader thread)."""

    def __init__(self, node: NodeProcess, argv: list[str], env: dict[str, str], echo: bool,
                 on_line=None):
        self.node, self.reported, self.on_line = node, False, on_line
        self.tail: deque[str] = deque(maxlen=TAIL)
        self.popen = subprocess.Popen(argv, env=env, stdout=subprocess.PIPE,
                                      stderr=subprocess.STDOUT, text=True, errors="replace",
                                      preexec_fn=_die_with_parent)
        self.reader = threading.Thread(target=self._read, args=(echo,), daemon=True)
        self.reader.start()

    def _read(self, echo: bool) -> None:
        for line in self.popen.stdout:
            line = line.rstrip("\n")
            self.tail.append(line)
            if echo:
                say(f"[{self.node.label}] {line}")
            if self.on_line is not None:
                self.on_line(self, line)


class ProcessGroup:
    """Context manager: the nodes run while inside it (``quiet``: their output is not shown)."""

    def __init__(self, nodes: list[NodeProcess], env: dict[str, str] | None = None,
                 quiet: bool = False) -> None:
        self.nodes, self.env, self.quiet = nodes, env or ros_env(), quiet
        self.runs: list[_Run] = []
        self.failures: list[tuple[str, int]] = []  #: (node, code) of exits that were not clean
        self._respawn_at: dict[int, float] = {}
        self._t0 = time.monotonic()
        self.ready_s: float | None = None  #: s from the launch to the plant's "graph ready"

    @property
    def procs(self) -> list[subprocess.Popen]:
        return [r.popen for r in self.runs]

    def _log(self, msg: str) -> None:
        if not self.quiet:
            say(f"[launch] {msg}")

    def _start(self, i: int) -> _Run:
        n = self.nodes[i]
        run = _Run(n, [self._exe[i], *n.args()], self.env, echo=not self.quiet,
                   on_line=self._on_line)
        self._log(f"{n.label} started (pid {run.popen.pid})")
        return run

    def _on_line(self, run: _Run, line: str) -> None:
        """(reader threads) The plant's "graph ready" line: how long the graph took to come up
        from the launch, said once as ``graph ready in N s``."""
        if self.ready_s is None and run.node.executable == PLANT and READY_LINE in line:
            self.ready_s = time.monotonic() - self._t0
            self._log(f"graph ready in {self.ready_s:.1f} s")

    def __enter__(self) -> ProcessGroup:
        self._t0 = time.monotonic()
        self._exe = [resolve(n, self.env) for n in self.nodes]  # all, before starting any
        self.runs = [self._start(i) for i in range(len(self.nodes))]
        return self

    def alive(self) -> list[bool]:
        return [r.popen.poll() is None for r in self.runs]

    def poll(self) -> str:
        """Report the exits since the last call, respawn what is due; why the graph must stop
        ('' while it goes on): a required node exited, or every node has."""
        now, reason = time.monotonic(), ""
        for i, (n, run) in enumerate(zip(self.nodes, list(self.runs), strict=True)):
            if i in self._respawn_at:
                if now >= self._respawn_at[i]:
                    del self._respawn_at[i]
                    self.runs[i] = self._start(i)
                continue
            code = run.popen.poll()
            if code is None or run.reported:
                continue
            self._report(run, code)
            if n.required:
                reason = reason or f"required node {n.label} exited with code {describe_code(code)}"
            elif n.respawn:
                self._respawn_at[i] = now + n.respawn_delay
                self._log(f"respawning {n.label} in {n.respawn_delay:g} s")
        if not reason and not self._respawn_at and not any(self.alive()):
            reason = "every node has exited"
        return reason

    def _report(self, run: _Run, code: int) -> None:
        run.reported = True
        run.reader.join(1.0)  # its last lines
        what = f"{run.node.label} (pid {run.popen.pid}) exited with code {describe_code(code)}"
        if code in CLEAN:
            return self._log(what)
        self.failures.append((run.node.label, code))
        self._log("\n    ".join([f"{what}; its last lines:", *run.tail] if run.tail else [what]))

    def failure_report(self) -> str:
        """Each node that exited uncleanly: its name, pid, exit code and last lines."""
        out = []
        for r in self.runs:
            code = r.popen.poll()
            if code is None or code in CLEAN:
                continue
            r.reader.join(1.0)
            out.append(f"node {r.node.label} (pid {r.popen.pid}) exited with code "
                       f"{describe_code(code)}; its last {len(r.tail)} lines:")
            out += [f"    {line}" for line in r.tail]
        return "\n".join(out)

    def stop(self, timeout: float = 10.0) -> list[int]:
        """SIGINT to the running nodes, SIGTERM after `timeout` s, SIGKILL 3 s later; each
        node's (last process's) exit code."""
        self._respawn_at.clear()
        running = [r for r in self.runs if r.popen.poll() is None]
        for r in running:
            r.popen.send_signal(signal.SIGINT)
        end = time.monotonic() + timeout
        for r in running:
            try:
                r.popen.wait(max(0.1, end - time.monotonic()))
            except subprocess.TimeoutExpired:
                self._log(f"{r.node.label} still running {timeout:g} s after SIGINT: SIGTERM")
                r.popen.terminate()
                try:
                    r.popen.wait(3)
                except subprocess.TimeoutExpired:
                    self._log(f"{r.node.label} still running 3 s after SIGTERM: SIGKILL")
                    r.popen.kill()
                    r.popen.wait()
        for r in self.runs:
            r.reader.join(1.0)
        return [r.popen.returncode for r in self.runs]

    def failed(self, codes: list[int]) -> list[tuple[str, int]]:
        """(node, code) of each exit during the run that was not clean, then of each node that
        did not stop cleanly (`codes`: from :meth:`stop`); in the graph's node order (two
        nodes killed at once exit in either order), a node's exits in the order they came."""
        order = {n.label: i for i, n in enumerate(self.nodes)}
        late = [(r.node.label, c) for r, c in zip(self.runs, codes, strict=True)
                if c not in CLEAN and not r.reported]
        return sorted(self.failures, key=lambda f: order.get(f[0], len(order))) + late

    def __exit__(self, *exc) -> None:
        self.stop()
