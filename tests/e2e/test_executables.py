"""Every node executable resolves through the ament index, starts as its own process, is seen on
the graph by another process, and stops cleanly on SIGINT."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time

import pytest

from tac_ros.params import PARAMS_BY_EXECUTABLE

pytestmark = pytest.mark.ros

EXECUTABLES = [("tac_grid_sim", "grid_sim"), ("tac_supervisor", "supervisor"),
               ("tac_coordinator", "coordinator"), ("tac_ibr_agents", "ibr_agent"),
               ("tac_view", "view"), ("tac_c37", "c37_server"), ("tac_c37", "c37_client")]


def _tac(*args, **kw):
    return [sys.executable, "-m", "tac.cli", *args]


def test_nodes_lists_every_executable():
    out = subprocess.run(_tac("nodes"), capture_output=True, text=True, timeout=60, check=True)
    listed = {tuple(line.split()) for line in out.stdout.splitlines()}
    for pair in EXECUTABLES:
        assert pair in listed
    assert set(PARAMS_BY_EXECUTABLE) == {exe for _, exe in EXECUTABLES}


def test_unknown_executable_is_a_clear_error():
    out = subprocess.run(_tac("run", "tac_grid_sim", "nope"), capture_output=True, text=True,
                         timeout=60)
    assert out.returncode == 1
    assert "no executable 'nope' in package 'tac_grid_sim'" in out.stderr
    assert "grid_sim" in out.stderr


@pytest.mark.parametrize(("package", "executable"), EXECUTABLES)
def test_executable_starts_is_seen_and_stops(ros, repo, tac_keys, package, executable):
    """As the README's walkthrough starts it: the case's params file, a namespace of its own,
    its keys from the ring of `tac keys init`."""
    params = repo / "config" / "nodes" / "kundur.yaml"
    ns = "/probe/ibr/dc6" if executable == "ibr_agent" else "/probe"
    name = {"grid_sim": "plant", "ibr_agent": "dc6", "c37_server": "plant",
            "c37_client": "plant"}.get(executable, executable)
    fields = PARAMS_BY_EXECUTABLE[executable].model_fields
    keys = [a for k, v in tac_keys.params(name).items() if k in fields
            for a in ("-p", f"{k}:={v}")]
    extra = {"ibr_agent": ["-p", "dc_id:=dc6"], "view": ["-p", "port:=0"],
             "c37_server": ["-p", "port:=0"]}.get(executable, []) + keys  # (port 0: any free)
    proc = subprocess.Popen(
        _tac("run", package, executable, "--ros-args", "--params-file", str(params),
             "-r", f"__ns:={ns}", *extra),
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=os.environ.copy())
    lines: list[str] = []
    reader = threading.Thread(target=lambda: lines.extend(proc.stdout), daemon=True)
    reader.start()
    try:
        observer = ros.node("observer")
        up = ros.spin_until(lambda: any(f"{executable} up" in ln for ln in lines), timeout=90.0)
        assert up, f"{executable} did not log that it is up: {''.join(lines)[-2000:]}"
        seen = ros.spin_until(
            lambda: (executable, ns) in observer.get_node_names_and_namespaces(), timeout=30.0)
        assert seen, f"{executable} never appeared on the graph"
    finally:
        time.sleep(0.2)
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=30)
        reader.join(timeout=10)
    out = "".join(lines)
    assert proc.returncode == 0, out
    assert "Traceback" not in out


def test_bad_parameter_value_fails_with_its_name():
    out = subprocess.run(
        _tac("run", "tac_grid_sim", "grid_sim", "--ros-args", "-p", "real_time_factor:=-2.0"),
        capture_output=True, text=True, timeout=60)
    assert out.returncode == 2
    assert "real_time_factor" in out.stderr


def test_agent_of_a_dc_not_in_the_case_refuses_to_start(repo):
    params = repo / "config" / "nodes" / "kundur.yaml"
    out = subprocess.run(
        _tac("run", "tac_ibr_agents", "ibr_agent", "--ros-args", "--params-file", str(params),
             "-r", "__ns:=/ibr/dc63", "-p", "dc_id:=dc63"),
        capture_output=True, text=True, timeout=60)
    assert out.returncode == 2
    assert "dc_id 'dc63' is not a DC of case kundur (its DCs: dc6, dc7, dc9)" in out.stderr


@pytest.mark.parametrize(("package", "executable"),
                         [("tac_coordinator", "coordinator"), ("tac_ibr_agents", "ibr_agent"),
                          ("tac_grid_sim", "grid_sim"), ("tac_supervisor", "supervisor"),
                          ("tac_c37", "c37_client")])
def test_a_node_without_its_key_refuses_to_start(repo, package, executable):
    params = repo / "config" / "nodes" / "kundur.yaml"
    out = subprocess.run(
        _tac("run", package, executable, "--ros-args", "--params-file", str(params),
             "-r", "__ns:=/probe/ibr/dc6", "-p", "dc_id:=dc6"),
        capture_output=True, text=True, timeout=120)
    assert out.returncode == 2, out.stdout + out.stderr
    assert "no signing_key and no trusted_keys given" in out.stderr \
        and "insecure:=true" in out.stderr
