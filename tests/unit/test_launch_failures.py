"""The launcher's failure summary lists nodes in the graph's order, whatever order two nodes
killed at once exited in (each node's own exits in the order they came)."""

from tac_tools.launch import NodeProcess, ProcessGroup


def test_failures_are_in_graph_order():
    nodes = [NodeProcess("tac_grid_sim", "grid_sim"),
             *(NodeProcess("tac_ibr_agents", "ibr_agent", tag=f"ibr_agent_{dc}")
               for dc in ("dc6", "dc7", "dc9"))]
    group = ProcessGroup(nodes, env={})
    group.failures = [("ibr_agent_dc7", -9), ("ibr_agent_dc6", -9), ("ibr_agent_dc6", 1)]
    assert group.failed([]) == [("ibr_agent_dc6", -9), ("ibr_agent_dc6", 1), ("ibr_agent_dc7", -9)]


def test_the_plant_graph_ready_line_is_timed_once(monkeypatch, capsys):
    """``graph ready in N s``: from the launch to the plant's own "graph ready" line, said once
    and only for the plant's line (an agent echoing the words does not count)."""
    import sys

    import tac_tools.launch as launch

    script = ("import time; print('up', flush=True); time.sleep(0.3); "
              "print('[INFO] [grid_sim]: graph ready: all agents heard', flush=True); "
              "print('graph ready: again', flush=True)")
    monkeypatch.setattr(launch, "resolve", lambda node, env: sys.executable)
    monkeypatch.setattr(NodeProcess, "args", lambda self: ["-c", script if self.executable ==
                                                            "grid_sim" else "print('graph ready:')"])
    nodes = [NodeProcess("tac_grid_sim", "grid_sim"), NodeProcess("tac_ibr_agents", "ibr_agent")]
    with ProcessGroup(nodes, env={}) as group:  # the agent's line comes first: not the plant's
        for r in group.runs:
            r.popen.wait(10)
            r.reader.join(5)
    out = capsys.readouterr().out
    assert out.count("graph ready in") == 1, out
    assert group.ready_s is not None and 0.3 <= group.ready_s < 10
