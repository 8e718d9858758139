"""The demo tells the truth when a node dies: which node, its exit code, its last log lines and
the --verbose hint; "did not reach the horizon" only on a real timeout."""

from __future__ import annotations

import pytest

pytestmark = [pytest.mark.ros, pytest.mark.andes]


def _graph(tmp_path, repo, plant_over: dict):
    import yaml

    params = str(repo / "config" / "nodes" / "kundur.yaml")
    g = tmp_path / "graph.yaml"
    g.write_text(yaml.safe_dump({"case": "kundur", "keys": "auto", "nodes": [
        {"package": "tac_grid_sim", "executable": "grid_sim", "params": params,
         "overrides": plant_over},
        {"package": "tac_supervisor", "executable": "supervisor", "params": params}]}))
    return g


def test_a_dead_plant_is_named_with_its_code_and_last_lines(tmp_path, repo):
    from tac.errors import TacError
    from tac.grid import load_case
    from tac_tools.demo import run_closed_loop
    from tac_tools.graph import load_graph

    g = _graph(tmp_path, repo, {"operating_condition": "NOPE"})
    with pytest.raises(TacError) as err:
        run_closed_loop(load_graph(g), g, load_case("kundur"), tmp_path / "out", 8, 2.0, 0.0,
                        timeout=120.0)
    msg = str(err.value)
    assert "required node grid_sim exited with code 2" in msg
    assert "node grid_sim (pid" in msg and "NOPE" in msg  # its last lines
    assert "--verbose" in msg and "did not reach the horizon" not in msg


def test_a_real_timeout_says_so(tmp_path, repo):
    from tac.errors import TacError
    from tac.grid import load_case
    from tac_tools.demo import run_closed_loop
    from tac_tools.graph import load_graph

    g = _graph(tmp_path, repo, {"wait_for_graph_s": 60.0})  # waits for agents that never come
    with pytest.raises(TacError, match=r"did not reach the horizon in 8s \(timed out\)"):
        run_closed_loop(load_graph(g), g, load_case("kundur"), tmp_path / "out", 8, 2.0, 0.0,
                        timeout=8.0)
