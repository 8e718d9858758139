"""Key provisioning for graphs (tac_tools.graph, `tac keys init`): a key ring per graph, a key
pair per node (the plant, the supervisor, the coordinator, each agent by its DC); each node
gets its own private key and the ring's folder for the public keys; `keys: auto` makes a ring
per run; a graph without keys refuses to start, naming its file, unless it says
`insecure: true`."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from tac.errors import ConfigError
from tac_tools.graph import expand, load_graph

NODES = """nodes:
  - {package: tac_grid_sim, executable: grid_sim, params: config/nodes/kundur.yaml}
  - {package: tac_supervisor, executable: supervisor, params: config/nodes/kundur.yaml}
  - {package: tac_coordinator, executable: coordinator, params: config/nodes/kundur.yaml}
  - {package: tac_ibr_agents, executable: ibr_agent, params: config/nodes/kundur.yaml,
     for_each_dc: true}
"""
OWN = {"grid_sim": "plant", "supervisor": "supervisor", "coordinator": "coordinator",
       "ibr_agent_dc6": "dc6", "ibr_agent_dc7": "dc7", "ibr_agent_dc9": "dc9"}


def _graph(tmp_path, head: str, nodes: str = NODES):
    g = tmp_path / "g.yaml"
    g.write_text(f"case: kundur\n{head}\n{nodes}")
    return g


def _keys(g):
    return {p.tag: {k: v[k] for k in ("signing_key", "trusted_keys", "insecure") if k in v}
            for p, _, v in expand(load_graph(g))}


def test_auto_gives_every_node_its_own_key_and_one_ring_per_run(tmp_path):
    from tac.runtime.auth import check_keypair

    g = _graph(tmp_path, "keys: auto")
    k = _keys(g)
    rings = {v["trusted_keys"] for v in k.values()}
    assert len(rings) == 1
    ring = Path(rings.pop())
    for tag, name in OWN.items():
        priv = Path(k[tag]["signing_key"])
        assert priv == ring / f"{name}.key", tag
        assert oct(os.stat(priv).st_mode & 0o777) == "0o600"
        assert check_keypair(priv, ring / f"{name}.pub")
    assert oct(ring.stat().st_mode & 0o777) == "0o700"
    assert _keys(g)["coordinator"]["trusted_keys"] != str(ring)  # another run, another ring


def test_a_named_ring_is_checked_and_injected(tmp_path, repo):
    from tac.runtime.auth import ring_names, write_keyring

    ring = write_keyring(tmp_path / "k", ring_names(["dc6", "dc7", "dc9"]))
    g = _graph(tmp_path, f"keys: {{dir: {ring.dir}}}")
    k = _keys(g)
    assert k["coordinator"] == {"signing_key": str(ring.private("coordinator")),
                                "trusted_keys": str(ring.dir), "insecure": False}
    assert k["ibr_agent_dc6"]["signing_key"] == str(ring.private("dc6"))
    os.chmod(ring.private("dc7"), 0o640)
    with pytest.raises(ConfigError) as err:
        _keys(g)
    assert str(g) in str(err.value) and "dc7.key" in str(err.value) \
        and "chmod 600" in str(err.value)
    os.chmod(ring.private("dc7"), 0o600)
    ring.public("supervisor").unlink()
    with pytest.raises(ConfigError, match=f"{g}: keys: public key file .*supervisor.pub: "
                                          "missing"):
        _keys(g)
    g = _graph(tmp_path, f"keys: {{dir: {tmp_path}/none}}")
    with pytest.raises(ConfigError, match=f"{g}: keys: key folder .*none: missing"):
        _keys(g)


def test_the_old_coordinator_only_keys_are_refused_saying_what_to_do(tmp_path):
    g = _graph(tmp_path, "keys: {private: k/coordinator.key, public: k/coordinator.pub}")
    with pytest.raises(ConfigError, match="tac keys init --graph"):
        _keys(g)


def test_a_graph_without_keys_refuses_unless_insecure(tmp_path):
    g = _graph(tmp_path, "")
    with pytest.raises(ConfigError) as err:
        _keys(g)
    msg = str(err.value)
    assert msg.startswith(f"{g}: no keys") and "keys: auto" in msg and "insecure: true" in msg
    k = _keys(_graph(tmp_path, "insecure: true"))
    assert k["coordinator"] == {"signing_key": "", "trusted_keys": "", "insecure": True}
    assert k["ibr_agent_dc7"]["insecure"] is True and k["grid_sim"]["insecure"] is True
    with pytest.raises(ConfigError, match="keep one"):
        _keys(_graph(tmp_path, "insecure: true\nkeys: auto"))


def test_shipped_graphs_run_with_keys(repo):
    for name in ("kundur", "wecc179"):
        spec = load_graph(repo / "config" / "graph" / f"{name}.yaml")
        assert spec.keys == "auto" and not spec.insecure


def test_keys_init_for_a_graph_prints_the_paths_and_the_graph_line(tmp_path, monkeypatch,
                                                                   capsys):
    from tac.cli import main
    from tac.runtime.auth import check_keyring, ring_names

    monkeypatch.setenv("TAC_ROOT", str(tmp_path))
    assert main(["keys", "init", "--graph", "config/graph/wecc179.yaml"]) == 0
    out = capsys.readouterr().out
    d = tmp_path / "keys/wecc179"
    assert str(d) in out and "keys: {dir: keys/wecc179}" in out
    from tac.grid import load_case

    names = ring_names(load_case("wecc179", check_network=False).dc_ids)
    ring = check_keyring(d, names)
    for n in names:
        assert n in out and ring.key_ids[n] in out
        assert oct(ring.private(n).stat().st_mode & 0o777) == "0o600"
    assert main(["keys", "init", "--graph", "config/graph/wecc179.yaml"]) == 1  # no overwrite
    assert "exists; give --force" in capsys.readouterr().err
    monkeypatch.chdir(tmp_path)
    assert main(["keys", "init", "--out", "mine", "--case", "kundur"]) == 0
    assert (tmp_path / "mine" / "dc9.key").is_file()
    assert main(["keys", "init", "--out", "mine2"]) == 1
    assert "give --case CASE" in capsys.readouterr().err


def test_keys_init_into_a_folder_that_cannot_be_made_names_it(tmp_path, capsys):
    from tac.cli import main

    assert main(["keys", "init", "--out", "/proc/tac-keys", "--case", "kundur"]) == 1
    err = capsys.readouterr().err
    assert "key folder /proc/tac-keys: cannot be made" in err and "Traceback" not in err
    ro = tmp_path / "ro"
    ro.mkdir()
    os.chmod(ro, 0o500)
    try:
        if os.access(ro, os.W_OK):  # root ignores the mode
            pytest.skip("this user may write any folder")
        assert main(["keys", "init", "--out", str(ro), "--case", "kundur"]) == 1
        assert "not writable" in capsys.readouterr().err
    finally:
        os.chmod(ro, 0o700)
