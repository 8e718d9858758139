"""scripts/throttle.sh FACTOR -- COMMAND: usage errors exit 2 without running the command, a
slowdown it cannot make exits 3 without running it, signals reach the command, and (as root, with
a cgroup cpu controller) the command runs inside a throttle cgroup that a measured slowdown line
describes and that is gone afterwards, with what the command left running killed."""

from __future__ import annotations

import os
import re
import shutil
import signal
import subprocess
import tempfile
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parents[2] / "scripts" / "throttle.sh"


def throttle(*args: str, **kwargs) -> subprocess.CompletedProcess[str]:
    kwargs.setdefault("stdin", subprocess.DEVNULL)
    return subprocess.run(["bash", str(SCRIPT), *args], capture_output=True, text=True,
                          timeout=60, **kwargs)


def _no_throttle_reason() -> str | None:
    """Why this machine cannot throttle (None: it looks like it can)."""
    if os.geteuid() != 0:
        return "throttle.sh needs root to make a cgroup"
    for line in Path("/proc/mounts").read_text().splitlines():
        fields = line.split()
        if len(fields) < 4:
            continue
        if fields[2] == "cgroup2":
            controllers = Path(fields[1], "cgroup.controllers")
            if controllers.exists() and "cpu" in controllers.read_text().split():
                return None
        if fields[2] == "cgroup" and "cpu" in fields[3].split(","):
            return None
    return "no cgroup v2 cpu controller nor cgroup v1 cpu hierarchy mounted"


@pytest.mark.parametrize(("args", "problem"), [
    ([], "missing FACTOR"),
    (["4"], "missing '--'"),
    (["4", "touch", "MARK"], "missing '--' between FACTOR and COMMAND"),
    (["--", "touch", "MARK"], "missing FACTOR before '--'"),
    (["abc", "--", "touch", "MARK"], "FACTOR 'abc' is not a number"),
    (["-3", "--", "touch", "MARK"], "FACTOR '-3' is not a number"),
    (["0.5", "--", "touch", "MARK"], "FACTOR 0.5 is below 1"),
    (["4", "--"], "no COMMAND after '--'"),
])
def test_usage_errors_exit_2_and_do_not_run_the_command(tmp_path, args, problem):
    marker = tmp_path / "ran"
    r = throttle(*[str(marker) if a == "MARK" else a for a in args])
    assert r.returncode == 2, r.stderr
    assert f"[throttle] usage error: {problem}" in r.stderr
    assert not marker.exists()


def test_a_factor_it_cannot_make_exits_3_and_does_not_run_the_command(tmp_path):
    marker = tmp_path / "ran"
    r = throttle("10000000", "--", "touch", str(marker))  # below the kernel's minimum quota
    assert r.returncode == 3, r.stderr
    assert "[throttle] cannot throttle: FACTOR 10000000" in r.stderr
    assert "not running the command" in r.stderr
    assert not marker.exists()


@pytest.mark.skipif(os.geteuid() != 0 or shutil.which("setpriv") is None,
                    reason="needs root and setpriv to run the script as another user")
def test_without_permission_exits_3_and_does_not_run_the_command():
    shared = Path(tempfile.mkdtemp(prefix="tac-throttle-test-"))
    try:
        shared.chmod(0o777)
        marker = shared / "ran"
        nobody = ["setpriv", "--reuid=65534", "--regid=65534", "--clear-groups"]
        if subprocess.run([*nobody, "test", "-r", str(SCRIPT)]).returncode != 0:
            pytest.skip(f"user 65534 cannot read {SCRIPT}")
        r = subprocess.run([*nobody, "bash", str(SCRIPT), "4", "--", "touch", str(marker)],
                           capture_output=True, text=True, timeout=60, stdin=subprocess.DEVNULL)
        assert r.returncode == 3, r.stderr
        assert "[throttle] cannot throttle: not root" in r.stderr
        assert not marker.exists()
    finally:
        shutil.rmtree(shared)


def test_factor_1_runs_unthrottled_with_stdin_and_exit_status(tmp_path):
    # from another directory than the repository's
    r = throttle("1", "--", "sh", "-c", 'read x; echo "got $x"; exit 4', input="hello\n",
                 stdin=None, cwd=tmp_path)
    assert r.returncode == 4, r.stderr
    assert r.stdout == "got hello\n"
    assert "FACTOR 1: running the command unthrottled" in r.stderr
    assert "[throttle] command exit status 4; wall time" in r.stderr


@pytest.mark.parametrize(("sig", "status"), [(signal.SIGTERM, 42), (signal.SIGINT, 41)])
def test_signals_are_forwarded_to_the_command(sig, status):
    command = (f'trap "exit {status}" {sig.name[3:]}; echo ready; '
               "while :; do sleep 0.05; done")
    # its own session: no terminal, so a SIGINT is the script's to forward
    proc = subprocess.Popen(["bash", str(SCRIPT), "1", "--", "sh", "-c", command],
                            stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        assert proc.stdout.readline() == "ready\n"
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=20)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert proc.returncode == status, err
    assert f"forwarding {sig.name} to the command" in err
    assert f"command exit status {status}" in err


@pytest.fixture(scope="module")
def throttled():
    """One run of `throttle.sh 4 -- sh -c ...`: the command prints its cgroups, leaves a
    `sleep 300` behind (its pid printed) and exits 7."""
    reason = _no_throttle_reason()
    if reason:
        pytest.skip(reason)
    command = 'cat /proc/self/cgroup; sleep 300 >/dev/null 2>&1 & echo "leftover $!"; exit 7'
    r = throttle("4", "--", "sh", "-c", command)
    environmental = ("the machine is too busy", "cannot enable the cpu controller",
                     "cannot make a cgroup")
    if r.returncode == 3 and any(e in r.stderr for e in environmental):
        pytest.skip(f"throttle.sh cannot throttle here: {r.stderr.strip()}")
    return r


def test_throttled_command_exit_status_and_measured_slowdown(throttled):
    r = throttled
    assert r.returncode == 7, r.stderr
    assert "[throttle] command exit status 7; wall time" in r.stderr
    m = re.search(r"\[throttle\] cgroup v[12] quota=\d+us/period=\d+us \([0-9.]+ of \d+ cores\); "
                  r"fixed workload \(\d+ workers\): [0-9.]+ s unthrottled, [0-9.]+ s throttled: "
                  r"slowdown x([0-9.]+) \(asked x4\)", r.stderr)
    assert m, r.stderr
    # at least half the asked slowdown, or other load slowed the unthrottled run (said so)
    assert float(m[1]) >= 2 or "the quota is in force" in r.stderr, r.stderr
    assert re.search(r"\[throttle\] single worker: .* slowdown x[0-9.]+", r.stderr)


def test_throttled_command_runs_inside_the_cgroup_which_is_removed_after(throttled):
    r = throttled
    m = re.search(r"\[throttle\] cgroup (v[12]) (/\S+/(tac-throttle-\d+\S*)): quota", r.stderr)
    assert m, r.stderr
    version, cgroup_dir, name = m[1], Path(m[2]), m[3]
    lines = [line for line in r.stdout.splitlines() if line.count(":") >= 2]
    if version == "v2":
        mine = [line for line in lines if line.startswith("0::")]
    else:
        mine = [line for line in lines if "cpu" in line.split(":")[1].split(",")]
    assert mine and mine[0].endswith("/" + name), r.stdout
    assert not cgroup_dir.exists()


def test_what_the_command_left_running_is_killed(throttled):
    r = throttled
    m = re.search(r"^leftover (\d+)$", r.stdout, re.M)
    assert m, r.stdout
    assert "killing what the command left running in the cgroup" in r.stderr
    stat = Path(f"/proc/{m[1]}/stat")
    # gone, or a zombie waiting for its (new) parent to reap it
    assert not stat.exists() or stat.read_text().rsplit(")", 1)[1].split()[0] == "Z"
