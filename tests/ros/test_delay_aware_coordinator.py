"""The coordinator with a delay-aware model: it asks the model for switching at its decision time
+ the expected command latency after clearing, and says so in the decision it publishes."""

from __future__ import annotations

import numpy as np
import pytest

from tac.learn.artifact import load_model, save_model
from tac.learn.data import DELAY_FEATURE
from tac.learn.models import StructuredNet
from tac.learn.scaling import Scaler
from tac_ros.workspace import repo_root
from tac_tools.testing import inject_fault, wait_for_decision


@pytest.fixture(scope="module")
def aware_kundur(tmp_path_factory):
    """The shipped Kundur model's plant, DCs and features, plus the delay input (untrained net:
    this checks the wiring, not the decision)."""
    base = load_model(repo_root() / "models" / "kundur" / "default")
    base.net = StructuredNet(base.n_features + 1, base.n_c, width=8, enc_hidden=[8],
                             combo_hidden=[8])
    base.scaler = Scaler(np.append(base.scaler.mean, 1.0), np.append(base.scaler.std, 0.5))
    base.feature_names = base.feature_names + [DELAY_FEATURE]
    base.info = {"switch_delays": [0.2, 2.0]}
    base.model_id = "kundur-delay-aware-test"
    return str(save_model(base, tmp_path_factory.mktemp("aware") / "m"))


def test_the_decision_is_made_for_the_expected_switching_delay(tac_graph, aware_kundur):
    g = tac_graph("kundur", extra={
        "grid_sim": {"real_time_factor": 0.0, "horizon_s": 3.5, "fault_bus": 0},
        "coordinator": {"model": aware_kundur, "expected_latency": "0.7"}})
    res = inject_fault(g.harness, bus=8, at=1.5, duration_s=0.05)
    assert res.accepted, res.message
    d = wait_for_decision(g.harness, g["/coordinator"], timeout=45.0)
    assert d is not None, "no decision after the fault"
    assert d.model_id == "kundur-delay-aware-test"
    decided_at = d.header.stamp.sec + 1e-9 * d.header.stamp.nanosec  # sim time
    assert d.switch_delay_s == pytest.approx(decided_at - 1.55 + 0.7, abs=0.02)
    assert d.switch_delay_s > 0.7 + 0.16  # at least the features' span (~0.17 s) + 0.7 s
