"""Node parameter files under config/nodes are valid instances of their schema; bad ones fail
with the file and the key."""

from __future__ import annotations

import pytest

from tac.errors import ConfigError
from tac_ros.params import PARAMS_BY_EXECUTABLE, describe, load_params_file


@pytest.mark.parametrize("executable", sorted(PARAMS_BY_EXECUTABLE))
def test_shipped_params_file_matches_schema(repo, executable):
    model = PARAMS_BY_EXECUTABLE[executable]
    params = load_params_file(repo / "config" / "nodes" / f"{executable}.yaml", model)
    # every declared parameter is spelled out in the shipped file (users edit that file)
    import yaml

    text = yaml.safe_load((repo / "config" / "nodes" / f"{executable}.yaml").read_text())
    assert set(next(iter(text.values()))["ros__parameters"]) - {"use_sim_time"} == set(describe(model))
    assert params.model_dump() == model().model_dump()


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
