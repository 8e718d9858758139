"""`tac launch`: a graph file starts its nodes as separate processes, they talk (sim time from
the plant), and Ctrl-C / the duration stops them all cleanly."""

from __future__ import annotations

import signal
import subprocess
import sys
import time

import pytest

pytestmark = [pytest.mark.ros, pytest.mark.andes]


def _graph(tmp_path, repo):
    g = tmp_path / "graph.yaml"
    g.write_text(f"""
case: kundur
keys: auto
nodes:
  - package: tac_grid_sim
    executable: grid_sim
    params: {repo}/config/nodes/kundur.yaml
    overrides: {{fault_bus: 8, horizon_s: 4.0, result_path: {tmp_path}/run, wait_for_graph_s: 0.0}}
  - package: tac_supervisor
    executable: supervisor
    params: {repo}/config/nodes/kundur.yaml
  - package: tac_ibr_agents
    executable: ibr_agent
    params: {repo}/config/nodes/kundur.yaml
    for_each_dc: true
""")
    return g


def test_launch_runs_the_graph_and_stops_on_ctrl_c(ros, tmp_path, repo):
    from tac_msgs.msg import PmuFrame

    proc = subprocess.Popen([sys.executable, "-m", "tac.cli", "launch", str(_graph(tmp_path, repo))],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    frames = []
    node = ros.node("launch_probe")
    node.create_subscription(PmuFrame, "/supervisor/frames", frames.append, 100)
    try:
        assert ros.spin_until(lambda: (tmp_path / "run.json").exists(), 120.0), "no plant result"
        assert frames, "supervisor published no frames"
        names = {f"{ns.rstrip('/')}/{n}" for n, ns in node.get_node_names_and_namespaces()}
        assert {"/grid_sim", "/supervisor", "/ibr/dc6/ibr_agent", "/ibr/dc7/ibr_agent",
                "/ibr/dc9/ibr_agent"} <= names
    finally:
        time.sleep(0.2)
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=60)
    assert proc.returncode == 0, out
    assert "graph stopped: exit codes [0, 0, 0, 0, 0]" in out


def test_launch_refuses_a_bad_graph_file(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("case: kundur\nnodes:\n  - {package: tac_grid_sim, executable: nope}\n")
    out = subprocess.run([sys.executable, "-m", "tac.cli", "launch", str(bad)],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 1
    assert "unknown executable 'nope'" in out.stderr


def test_single_process_option_runs_the_same_graph(tmp_path, repo):
    out = subprocess.run([sys.executable, "-m", "tac.cli", "launch", "--single-process",
                          "--duration", "30", str(_graph(tmp_path, repo))],  # slack for a loaded CI box
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stdout + out.stderr
    assert "graph stopped (5 nodes, single process)" in out.stdout
    assert (tmp_path / "run.json").exists(), "the plant did not reach its horizon"
