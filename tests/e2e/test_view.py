"""`tac view` during a short Kundur run, seen through a Foxglove-protocol client of our own
(tac_tools.view.client: `websockets` + mcap-ros2-support's decoder, not the SDK): server info,
the advertised channels with their schemas, subscriptions and decoded messages (a PMU sample,
the plant's energy, the decision and its summary); a client that drops its connection without a
close does not stop the view; a non-loopback bind is refused."""

from __future__ import annotations

import math
import signal
import socket
import subprocess
import sys
import threading
import time

import pytest

pytestmark = [pytest.mark.ros, pytest.mark.andes]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _graph(tmp_path, repo, port):
    g = tmp_path / "graph.yaml"
    params = f"{repo}/config/nodes/kundur.yaml"
    g.write_text(f"""
case: kundur
keys: auto
nodes:
  - package: tac_view
    executable: view
    params: {params}
    overrides: {{port: {port}, diagnostics_period_s: 1.0}}
  - package: tac_grid_sim
    executable: grid_sim
    params: {params}
    overrides: {{fault_bus: 8, horizon_s: 8.0, result_path: {tmp_path}/run, wait_for_graph_s: 40.0}}
  - package: tac_supervisor
    executable: supervisor
    params: {params}
  - package: tac_coordinator
    executable: coordinator
    params: {params}
  - package: tac_ibr_agents
    executable: ibr_agent
    params: {params}
    for_each_dc: true
""")
    return g


WANTED = ["/grid/pmu/pmu1", "/grid/energy", "/coordinator/decision", "/tac_view/decision",
          "/clock", "/diagnostics"]


def test_a_foxglove_client_sees_the_run(tmp_path, repo):
    from tac_tools.view.client import FoxgloveClient

    port = _free_port()
    proc = subprocess.Popen([sys.executable, "-m", "tac.cli", "launch",
                             str(_graph(tmp_path, repo, port))],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    lines: list[str] = []
    reader = threading.Thread(target=lambda: lines.extend(proc.stdout), daemon=True)
    reader.start()
    url = f"ws://127.0.0.1:{port}"
    try:
        # a first client subscribes, then vanishes without a close handshake (TCP reset)
        first = FoxgloveClient(url).connect(retry_s=60.0)
        assert first.wait_for(lambda: first.channel("/clock") is not None, 30.0)
        first.subscribe([first.channel("/clock")["id"]])
        first.poll(0.5)
        first.abort()

        c = FoxgloveClient(url).connect()
        assert c.wait_for(lambda: c.server_info is not None, 10.0), "no serverInfo"
        assert c.server_info["name"] == "tac view" and "time" in c.server_info["capabilities"]
        assert c.wait_for(lambda: all(c.channel(t) for t in WANTED), 45.0), \
            sorted(ch["topic"] for ch in c.channels.values())
        pmu, energy, decision = (c.channel(t) for t in WANTED[:3])
        assert (pmu["encoding"], pmu["schemaEncoding"], pmu["schemaName"]) == (
            "cdr", "ros2msg", "tac_msgs/msg/PmuSample")
        assert energy["schemaName"] == "tac_msgs/msg/PlantEnergy"
        assert "MSG: std_msgs/Header" in decision["schema"]
        assert c.channel("/tac_view/decision")["encoding"] == "json"
        c.subscribe([c.channel(t)["id"] for t in WANTED[:4]])
        got: dict[str, object] = {}
        end = time.monotonic() + 60.0
        while time.monotonic() < end and not (
                {"pmu", "decision", "summary"} <= set(got) and "ratio" in got):
            rec = c.poll(1.0)
            if rec is None:
                continue
            msg = c.decode(rec)
            topic = rec.channel["topic"]
            if topic == "/grid/pmu/pmu1":
                got["pmu"] = msg
            elif topic == "/grid/energy" and math.isfinite(msg.ratio):
                got["ratio"] = msg
            elif topic == "/coordinator/decision":
                got["decision"] = msg
            elif topic == "/tac_view/decision":
                got["summary"] = msg
        assert {"pmu", "decision", "summary", "ratio"} <= set(got), (set(got), lines[-30:])
        assert got["pmu"].header.frame_id == "pmu1" and abs(got["pmu"].frequency_hz - 60) < 1
        e = got["ratio"]
        assert e.t0_s == pytest.approx(2.05) and e.energy > 0 and e.energy_t0 > 0
        assert e.ratio == pytest.approx(e.energy / e.energy_t0)
        d = got["decision"]
        assert list(d.dc_ids) == ["dc6", "dc7", "dc9"] and set(d.q) <= {0.0, 1.0}
        on = [k for k, q in zip(d.dc_ids, d.q, strict=True) if q == 1.0]
        assert got["summary"]["text"].startswith(f"decision {d.decision_id} (event 1): on "
                                                 f"{', '.join(on) or 'none'};")
        assert c.time_ns is not None and c.time_ns > 2_000_000_000  # sim time, past the fault
        c.close()
        assert proc.poll() is None, "the graph stopped"
    finally:
        time.sleep(0.2)
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=60)
        reader.join(timeout=10)
    out = "".join(lines)
    assert proc.returncode == 0, out[-3000:]
    assert "graph stopped: exit codes [0, 0, 0, 0, 0, 0, 0]" in out, out[-3000:]


def test_view_refuses_a_non_loopback_host(repo):
    out = subprocess.run([sys.executable, "-m", "tac.cli", "run", "tac_view", "view",
                          "--ros-args", "--params-file", str(repo / "config/nodes/kundur.yaml"),
                          "-p", "host:=0.0.0.0"], capture_output=True, text=True, timeout=60)
    assert out.returncode == 2, out.stdout + out.stderr
    assert "host '0.0.0.0' is not a loopback address" in out.stderr
    assert "allow_remote:=true" in out.stderr
    cli = subprocess.run([sys.executable, "-m", "tac.cli", "view", "--host", "0.0.0.0"],
                         capture_output=True, text=True, timeout=60)
    assert cli.returncode == 1 and "--allow-remote" in cli.stderr
