"""Key provisioning for graphs (tac_tools.graph, `tac keys init`): the coordinator gets the private
key, every agent the public one; `keys: auto` makes a pair per run; a graph without keys refuses
to start, naming its file, unless it says `insecure: true`."""

from __future__ import annotations

import os

import pytest

from tac.errors import ConfigError
from tac_tools.graph import expand, load_graph

NODES = """nodes:
  - {package: tac_grid_sim, executable: grid_sim, params: config/nodes/kundur.yaml}
  - {package: tac_coordinator, executable: coordinator, params: config/nodes/kundur.yaml}
  - {package: tac_ibr_agents, executable: ibr_agent, params: config/nodes/kundur.yaml,
     for_each_dc: true}
"""


def _graph(tmp_path, head: str, nodes: str = NODES):
    g = tmp_path / "g.yaml"
    g.write_text(f"case: kundur\n{head}\n{nodes}")
    return g


def _keys(g):
    return {p.tag: {k: v[k] for k in ("signing_key", "verify_key", "insecure") if k in v}
            for p, _, v in expand(load_graph(g))}


def test_auto_gives_one_fresh_pair_per_run_to_coordinator_and_agents(tmp_path):
    from tac.runtime.auth import check_keypair

    g = _graph(tmp_path, "keys: auto")
    k = _keys(g)
    priv = k["coordinator"]["signing_key"]
    pubs = {k[f"ibr_agent_{dc}"]["verify_key"] for dc in ("dc6", "dc7", "dc9")}
    assert len(pubs) == 1 and k["grid_sim"] == {}
    assert check_keypair(priv, pubs.pop())
    assert oct(os.stat(priv).st_mode & 0o777) == "0o600"
    assert _keys(g)["coordinator"]["signing_key"] != priv  # another run, another pair


def test_named_keys_are_checked_and_injected(tmp_path, repo):
    from tac.runtime.auth import write_keypair

    kp = write_keypair(tmp_path / "k")
    g = _graph(tmp_path, f"keys: {{private: {kp.private}, public: {kp.public}}}")
    k = _keys(g)
    assert k["coordinator"] == {"signing_key": str(kp.private), "insecure": False}
    assert k["ibr_agent_dc6"]["verify_key"] == str(kp.public)
    os.chmod(kp.private, 0o640)
    with pytest.raises(ConfigError) as err:
        _keys(g)
    assert str(g) in str(err.value) and "chmod 600" in str(err.value)
    g = _graph(tmp_path, f"keys: {{private: {tmp_path}/none.key, public: {kp.public}}}")
    with pytest.raises(ConfigError, match=f"{g}: keys: private key file .*none.key: missing"):
        _keys(g)


def test_a_graph_without_keys_refuses_unless_insecure(tmp_path):
    g = _graph(tmp_path, "")
    with pytest.raises(ConfigError) as err:
        _keys(g)
    msg = str(err.value)
    assert msg.startswith(f"{g}: no keys") and "keys: auto" in msg and "insecure: true" in msg
    k = _keys(_graph(tmp_path, "insecure: true"))
    assert k["coordinator"] == {"signing_key": "", "insecure": True}
    assert k["ibr_agent_dc7"]["insecure"] is True
    with pytest.raises(ConfigError, match="keep one"):
        _keys(_graph(tmp_path, "insecure: true\nkeys: auto"))
    plant_only = "nodes:\n  - {package: tac_grid_sim, executable: grid_sim}\n"
    assert _keys(_graph(tmp_path, "", plant_only)) == {"grid_sim": {}}  # nothing to sign


def test_shipped_graphs_run_with_keys(repo):
    for name in ("kundur", "wecc179"):
        spec = load_graph(repo / "config" / "graph" / f"{name}.yaml")
        assert spec.keys == "auto" and not spec.insecure


def test_keys_init_for_a_graph_prints_the_paths_and_the_graph_lines(tmp_path, monkeypatch,
                                                                    capsys):
    from tac.cli import main
    from tac.runtime.auth import check_keypair

    monkeypatch.setenv("TAC_ROOT", str(tmp_path))
    assert main(["keys", "init", "--graph", "config/graph/wecc179.yaml"]) == 0
    out = capsys.readouterr().out
    priv, pub = tmp_path / "keys/wecc179/coordinator.key", tmp_path / "keys/wecc179/coordinator.pub"
    assert str(priv) in out and str(pub) in out
    assert ("keys: {private: keys/wecc179/coordinator.key, public: "
            "keys/wecc179/coordinator.pub}") in out
    assert oct(priv.stat().st_mode & 0o777) == "0o600" and check_keypair(priv, pub)
    assert main(["keys", "init", "--graph", "config/graph/wecc179.yaml"]) == 1  # no overwrite
    assert "exists; give --force" in capsys.readouterr().err
    monkeypatch.chdir(tmp_path)
    assert main(["keys", "init", "--out", "mine"]) == 0
    assert (tmp_path / "mine" / "coordinator.key").is_file()
