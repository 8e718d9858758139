"""The shipped `tac experiment delay` configs name a real case, graph and fault, and parse."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from tac.grid.case import load_case
from tac.latency import parse_config
from tac.runtime.switch_delay import SwitchDelay
from tac_ros.params import latency
from tac_tools.experiment_delay import DelayExperiment

REPO = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize("name", ["delay.yaml", "delay_wecc179.yaml", "delay_wecc179_aware.yaml"])
def test_delay_config_is_consistent(name):
    path = REPO / "config" / "experiments" / name
    exp = parse_config(DelayExperiment, yaml.safe_load(path.read_text()), str(path))
    case = load_case(exp.case, check_network=False)
    assert (REPO / exp.graph).is_file()
    assert exp.fault_bus in case.all_fault_buses
    assert case.case_id in Path(exp.graph).stem  # the graph of the same case
    for d in exp.delays:
        latency(d.command_latency, f"{name}: {d.name}")
        if d.expected_latency:
            SwitchDelay.parse(d.expected_latency)
    if exp.model:  # a shipped model of the same case
        assert (REPO / exp.model / "model.json").is_file()
