"""The per-case node parameter files under config/nodes: each resolves, for every node, to a valid
instance of its schema with every parameter spelled out and the case given once; bad files fail
with the file and the key."""

from __future__ import annotations

import pytest
import yaml

from tac.errors import ConfigError
from tac_ros.params import (
    KEYS,
    PARAMS_BY_EXECUTABLE,
    describe,
    load_params_file,
    params_file_values,
)

NODES = {"grid_sim": "/grid_sim", "supervisor": "/supervisor", "coordinator": "/coordinator",
         "ibr_agent": "/ibr/dc6/ibr_agent", "view": "/view", "c37_server": "/c37_server",
         "c37_client": "/c37_client"}


@pytest.mark.parametrize("case", ["kundur", "wecc179"])
@pytest.mark.parametrize("executable", sorted(PARAMS_BY_EXECUTABLE))
def test_shipped_case_file_gives_every_node_its_full_parameters(repo, case, executable):
    path = repo / "config" / "nodes" / f"{case}.yaml"
    model = PARAMS_BY_EXECUTABLE[executable]
    params = load_params_file(path, model, NODES[executable])
    raw = params_file_values(path, NODES[executable])
    shared = {"case"} - set(describe(model))  # the graph's case, for nodes that have one
    # dc_id: per agent; the keys: per node, from the graph file's keys or the command line
    assert set(raw) - {"use_sim_time"} - shared == set(describe(model)) - {"dc_id"} - set(KEYS)
    assert getattr(params, "case", case) == case  # the view has no case: it serves any graph
    assert raw["use_sim_time"] is (executable != "grid_sim")
    doc = yaml.safe_load(path.read_text())
    assert [k for k, s in doc.items() if "case" in s["ros__parameters"]] == ["/**"]  # one place


def test_wildcards_follow_rcl(tmp_path):
    f = tmp_path / "p.yaml"
    f.write_text("/**:\n  ros__parameters: {case: wecc179}\n"
                 "/**/ibr_agent:\n  ros__parameters: {dc_id: dc63}\n"
                 "/area_a/*/ibr_agent:\n  ros__parameters: {seed: 4}\n")
    assert params_file_values(f, "/ibr/dc63/ibr_agent") == {"case": "wecc179", "dc_id": "dc63"}
    assert params_file_values(f, "/area_a/dc1/ibr_agent")["seed"] == 4
    assert params_file_values(f, "/grid_sim") == {"case": "wecc179"}


def test_bad_params_file_names_file_and_key(tmp_path):
    bad = tmp_path / "grid_sim.yaml"
    bad.write_text("/**:\n  ros__parameters:\n    real_time_factor: -1\n    bogus: 3\n")
    with pytest.raises(ConfigError) as err:
        load_params_file(bad, PARAMS_BY_EXECUTABLE["grid_sim"])
    msg = str(err.value)
    assert str(bad) in msg and "real_time_factor" in msg and "bogus" in msg


def test_params_file_without_section(tmp_path):
    bad = tmp_path / "x.yaml"
    bad.write_text("grid_sim:\n  case: kundur\n")
    with pytest.raises(ConfigError, match="ros__parameters"):
        load_params_file(bad, PARAMS_BY_EXECUTABLE["grid_sim"])


def test_param_set_passes_text_to_a_string_parameter():
    """`tac param set /coordinator expected_latency 0.8`: a latency is a string parameter, so
    the text goes as it is, not as the float YAML would make of it."""
    from rcl_interfaces.msg import ParameterType

    from tac_tools.param_cli import coerce

    assert coerce("0.8", ParameterType.PARAMETER_STRING) == "0.8"
    assert coerce("{kind: fixed, value: 0.2}", ParameterType.PARAMETER_STRING).startswith("{")
    assert coerce("0.25", ParameterType.PARAMETER_DOUBLE) == 0.25
    assert coerce("false", ParameterType.PARAMETER_BOOL) is False
