"""ros2 launch semantics of `tac launch` (a non-required node's exit is tolerated, respawn, a
required node's exit stops the graph) and clean node shutdown on SIGINT / SIGTERM in every state
(waiting for the graph, running, after the horizon): rc 0, no traceback, within 2 s."""

from __future__ import annotations

import os
import random
import re
import signal
import subprocess
import sys
import threading
import time

import pytest

from tac.errors import ConfigError

TAC = [sys.executable, "-m", "tac.cli"]


class Proc:
    """A subprocess whose merged output is collected by a thread, to wait for lines."""

    def __init__(self, argv, env=None):
        self.popen = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                      text=True, env=env)
        self.lines: list[str] = []
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self):
        for line in self.popen.stdout:
            self.lines.append(line)

    @property
    def out(self) -> str:
        return "".join(self.lines)

    def wait_for(self, pattern: str, timeout: float, since: int = 0) -> re.Match:
        """The first match in the output from character `since` on, waiting for it."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            m = re.compile(pattern).search(self.out, since)
            if m:
                return m
            assert self.popen.poll() is None, f"exited ({self.popen.returncode}):\n{self.out}"
            time.sleep(0.05)
        raise AssertionError(f"no {pattern!r} in {timeout:g} s:\n{self.out}")

    def stop(self):
        """SIGINT (a launcher then stops its nodes: no orphans), SIGKILL if that fails."""
        if self.popen.poll() is None:
            self.popen.send_signal(signal.SIGINT)
            try:
                self.popen.wait(20)
            except subprocess.TimeoutExpired:
                self.popen.kill()
                self.popen.wait(10)


def _agent(repo, dc, extra=""):
    return f"""
  - {{package: tac_ibr_agents, executable: ibr_agent, {extra}
     params: {repo}/config/nodes/kundur.yaml, overrides: {{dc_id: {dc}}}}}"""


def _plant(repo, over):
    return f"""
  - package: tac_grid_sim
    executable: grid_sim
    params: {repo}/config/nodes/kundur.yaml
    overrides: {{wait_for_graph_s: 0.0, {over}}}"""


# -- the graph file --------------------------------------------------------------------------
def test_graph_defaults_and_respawn_rules(tmp_path, repo):
    from tac_tools.graph import load_graph, processes

    g = tmp_path / "g.yaml"
    g.write_text("case: kundur\nkeys: auto\nnodes:" + _plant(repo, "horizon_s: 1.0")
                 + _agent(repo, "dc6", "respawn: true, respawn_delay: 0.5,") + _agent(repo, "dc7"))
    plant, dc6, dc7 = processes(load_graph(g), str(g))
    assert (plant.required, plant.respawn) == (True, False)
    assert (dc6.required, dc6.respawn, dc6.respawn_delay) == (False, True, 0.5)
    assert (dc7.required, dc7.respawn) == (False, False)
    g.write_text("case: kundur\nkeys: auto\nnodes:" + _plant(repo, "horizon_s: 1.0").replace(
        "executable: grid_sim", "executable: grid_sim\n    respawn: true"))
    with pytest.raises(ConfigError, match="respawn needs required: false"):
        load_graph(g)


# -- tac launch ------------------------------------------------------------------------------
@pytest.mark.ros
@pytest.mark.andes
def test_killed_agents_are_tolerated_or_respawned_and_the_plant_reaches_its_horizon(
        ros, tmp_path, repo):
    g = tmp_path / "graph.yaml"
    g.write_text("case: kundur\nkeys: auto\nnodes:"
                 + _plant(repo, f"fault_bus: 8, horizon_s: 10.0, result_path: {tmp_path}/run")
                 + _agent(repo, "dc6", "respawn: true, respawn_delay: 0.5,")
                 + _agent(repo, "dc7") + _agent(repo, "dc9"))
    launch = Proc([*TAC, "launch", str(g)])
    try:
        pids = {m[0]: int(m[1]) for m in re.findall(
            r"\[launch\] (\S+) started \(pid (\d+)\)", launch.wait_for("dc9 started", 30).string)}
        launch.wait_for(r"\[grid_sim\].*grid_sim up", 40)
        for dc in ("dc6", "dc7", "dc9"):
            launch.wait_for(rf"\[ibr_agent_{dc}\].*ibr_agent up", 40)
        assert not (tmp_path / "run.json").exists(), "plant done before the agents came up"
        os.kill(pids["ibr_agent_dc6"], signal.SIGKILL)
        os.kill(pids["ibr_agent_dc7"], signal.SIGKILL)
        launch.wait_for(r"ibr_agent_dc7 \(pid \d+\) exited with code -9 \(SIGKILL\)", 10)
        at = launch.wait_for(r"respawning ibr_agent_dc6 in 0.5 s", 10).end()
        respawned = int(launch.wait_for(r"ibr_agent_dc6 started \(pid (\d+)\)", 10, at)[1])
        assert respawned != pids["ibr_agent_dc6"]
        launch.wait_for(r"\[grid_sim\].*horizon reached", 60)
        node = ros.node("semantics_probe")
        assert ros.spin_until((tmp_path / "run.json").exists, 10), "no plant result"
        def fqns():
            return {f"{ns.rstrip('/')}/{n}" for n, ns in node.get_node_names_and_namespaces()}
        assert ros.spin_until(lambda: "/ibr/dc6/ibr_agent" in fqns(), 20), \
            "respawned agent not in the graph"
        assert "/ibr/dc7/ibr_agent" not in fqns()
        assert launch.popen.poll() is None, "the graph stopped"
        assert launch.out.count("ibr_agent_dc7 started") == 1, "not respawned, not asked to"
        launch.popen.send_signal(signal.SIGTERM)  # the launcher stops the graph on SIGTERM too
        assert launch.popen.wait(20) == 1, launch.out  # 1: nodes failed, though tolerated
    finally:
        launch.stop()
    out = launch.out
    assert "stopping the graph: stop requested (signal)" in out
    assert "graph stopped: exit codes [0, 0, -9, 0]" in out
    assert "failed: ibr_agent_dc6 (code -9), ibr_agent_dc7 (code -9)" in out
    assert "Traceback" not in out


@pytest.mark.ros
@pytest.mark.andes
def test_a_killed_required_node_stops_the_graph(tmp_path, repo):
    g = tmp_path / "graph.yaml"
    g.write_text("case: kundur\nkeys: auto\nnodes:" + _plant(repo, "horizon_s: 30.0, wait_for_graph_s: 60.0")
                 + _agent(repo, "dc6"))
    launch = Proc([*TAC, "launch", str(g)])
    try:
        plant = int(launch.wait_for(r"grid_sim started \(pid (\d+)\)", 30)[1])
        launch.wait_for(r"\[grid_sim\].*grid_sim up", 40)
        launch.wait_for(r"\[ibr_agent_dc6\].*ibr_agent up", 40)
        os.kill(plant, signal.SIGKILL)
        t0 = time.monotonic()
        rc = launch.popen.wait(15)
        took = time.monotonic() - t0
    finally:
        launch.stop()
    out = launch.out
    assert rc == 1, out
    assert took < 5.0, f"graph took {took:.1f} s to stop"
    assert re.search(r"grid_sim \(pid \d+\) exited with code -9 \(SIGKILL\); its last lines:\n"
                     r"    \[", out), out
    assert "stopping the graph: required node grid_sim exited with code -9 (SIGKILL)" in out
    assert "graph stopped: exit codes [-9, 0]" in out
    assert "Traceback" not in out


# -- one node, SIGINT / SIGTERM in each state ------------------------------------------------
STATES = {  # grid_sim parameters, the log line that says the state is reached, seconds after it
    "waiting for the graph": (["wait_for_graph_s:=60.0"], "grid_sim up", 0.5),
    "running": (["real_time_factor:=0.0", "horizon_s:=1000.0"], "grid_sim up", 1.0),
    "after the horizon": (["real_time_factor:=0.0", "horizon_s:=0.5"], "horizon reached", 0.5),
}


@pytest.mark.ros
@pytest.mark.andes
@pytest.mark.parametrize("state", list(STATES))
def test_a_node_stops_cleanly_on_sigint_and_sigterm(state):
    from tac_ros.workspace import ros_env
    from tac_tools.launch import NodeProcess, resolve

    params, line, after = STATES[state]
    exe = resolve(NodeProcess("tac_grid_sim", "grid_sim"), ros_env())  # what `tac run` execs
    argv = [exe, "--ros-args", "-p", "case:=kundur", "-p", "insecure:=true",  # (no peers)
            *sum((["-p", p] for p in params), [])]
    domains = random.SystemRandom().sample(
        sorted(set(range(100, 150)) - {int(os.environ["ROS_DOMAIN_ID"])}), 2)
    procs = {}
    for sig, domain in zip((signal.SIGINT, signal.SIGTERM), domains, strict=True):
        env = {**ros_env(), "ROS_DOMAIN_ID": str(domain)}  # both at once, each on its own domain
        procs[sig] = Proc(argv, env=env)
    try:
        for p in procs.values():
            p.wait_for(line, 60)
        time.sleep(after)
        took = {}
        for sig, p in procs.items():
            t0 = time.monotonic()
            p.popen.send_signal(sig)
            rc = p.popen.wait(10)
            took[sig.name] = time.monotonic() - t0
            assert rc == 0, f"{sig.name}: rc {rc}\n{p.out}"
            assert "Traceback" not in p.out, f"{sig.name}:\n{p.out}"
    finally:
        for p in procs.values():
            p.stop()
    print(f"{state}: stopped in " + ", ".join(f"{k} {v:.2f} s" for k, v in took.items()))
    assert all(v < 2.0 for v in took.values()), took
