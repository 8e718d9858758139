"""PMU and latency configuration: validation names the key; fleet defaults merge."""

from __future__ import annotations

import numpy as np
import pytest

from tac.errors import ConfigError
from tac.latency import Latency, parse_config
from tac.pmu import PmuConfig, PmuFleetConfig


@pytest.mark.parametrize(
    "bad, key, reason",
    [
        ({"fps": 45}, "fps", "45 fps is not one of"),
        ({"drop_prob": 1.5}, "drop_prob", "less than or equal to 1"),
        ({"nan_prob": -0.1}, "nan_prob", "greater than or equal to 0"),
        ({"latency": {"kind": "normal", "std": -1}}, "latency.std", "greater than or equal"),
        ({"latency": {"kind": "gamma"}}, "latency.kind", "Input should be"),
        ({"burst": {"p_exit": 0}}, "burst.p_exit", "greater than 0"),
        ({"colour": "red"}, "colour", "Extra inputs are not permitted"),
        ({"flows": ["1-2", "1-2"]}, "flows", "metered twice"),
    ],
)
def test_bad_pmu_config_names_key(bad, key, reason):
    data = {"pmu_id": "a", "bus": 1, **bad}
    with pytest.raises(ConfigError) as exc:
        PmuConfig.from_dict(data, source="graph.yaml")
    msg = str(exc.value)
    assert msg.startswith(f"graph.yaml: {key}: ")
    assert reason in msg


def test_uniform_needs_high_above_low():
    with pytest.raises(ConfigError, match="high >= low"):
        parse_config(Latency, {"kind": "uniform", "low": 0.2, "high": 0.1}, "x.yaml")


def test_latency_scalar_and_sampling():
    lat = Latency.model_validate(0.149)
    assert lat.kind == "fixed" and lat.value == 0.149 and lat.expected == 0.149
    rng = np.random.default_rng(0)
    assert lat.draw(rng) == 0.149
    lossy = Latency.fixed(0.1, loss=1.0)
    assert lossy.draw(rng) is None
    assert np.isinf(lossy.sample(rng, 3)).all()
    n = Latency.normal(0.01, 0.05).sample(rng, 2000)
    assert n.min() >= 0.0  # clipped at min (default 0)


def test_fleet_defaults_overrides_and_seeds():
    fleet = {
        "seed": 10,
        "defaults": {
            "fps": 30,
            "drop_prob": 0.1,
            "latency": {"kind": "uniform", "low": 0.01, "high": 0.02},
        },
        "pmus": [
            {"pmu_id": "a", "bus": 1},
            {"pmu_id": "b", "bus": 2, "latency": {"high": 0.05}, "skew": 0.002},
        ],
    }
    a, b = PmuFleetConfig.from_dict(fleet)
    assert (a.fps, a.drop_prob, a.seed, b.seed) == (30, 0.1, 10, 11)
    assert b.latency.low == 0.01 and b.latency.high == 0.05 and b.skew == 0.002
    fleet["pmus"][1]["latency"] = {"std": -1.0}
    with pytest.raises(ConfigError, match=r"^f.yaml: pmus\[1\]\.latency\.std: "):
        PmuFleetConfig.from_dict(fleet, source="f.yaml")
    fleet["pmus"][1] = {"pmu_id": "a", "bus": 3}
    with pytest.raises(ConfigError, match="duplicate pmu_id"):
        PmuFleetConfig.from_dict(fleet, source="f.yaml")


def test_fleet_from_yaml_names_file(tmp_path):
    p = tmp_path / "pmus.yaml"
    p.write_text("pmu:\n  pmus:\n    - {pmu_id: a, bus: 1, fps: 61}\n")
    with pytest.raises(ConfigError) as exc:
        PmuFleetConfig.from_yaml(p, key="pmu")
    assert str(exc.value).startswith(f"{p}: pmus[0].fps: ")
    with pytest.raises(ConfigError, match="nope: missing"):
        PmuFleetConfig.from_yaml(p, key="nope")
