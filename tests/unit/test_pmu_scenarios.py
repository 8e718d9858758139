"""The PMU scenarios shared by the fault campaign and `tac validate impairments` (issue 27)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from tac.errors import ConfigError
from tac.grid import load_case
from tac.pmu import PmuConfig, PmuStream
from tac.pmu.scenarios import SCENARIOS, load_scenarios
from tac.runtime.plant import fleet_configs


@pytest.fixture(scope="module")
def case():
    return load_case("kundur")


def test_the_campaign_scenarios_draw_what_they_drew_before(case):
    """The four scenarios of issue 13 give the impairment configs the campaign made then."""
    ids = [p.id for p in case.pmus]
    seed = 157
    assert SCENARIOS["pmu_loss_20"].fleet(case, seed) == {"seed": seed,
                                                          "defaults": {"drop_prob": 0.2}}
    assert SCENARIOS["nan_storm_10"].fleet(case, seed) == {"seed": seed,
                                                           "defaults": {"nan_prob": 0.1}}
    rng = np.random.default_rng(seed)
    assert SCENARIOS["skew_50ms"].fleet(case, seed) == {"seed": seed, "pmus": [
        {"pmu_id": p, "skew": float(rng.choice([-0.05, 0.05]))} for p in ids]}
    rng = np.random.default_rng(seed)
    hit = sorted(str(p) for p in rng.choice(ids, size=max(1, len(ids) // 3), replace=False))
    assert SCENARIOS["bursts_third"].fleet(case, seed) == {"seed": seed, "pmus": [
        {"pmu_id": p, "burst": {"p_enter": 0.02, "p_exit": 0.1, "loss_bad": 1.0}} for p in hit]}


def test_every_scenario_builds_a_fleet_and_the_harsh_ones_hit_what_they_say(case):
    gens, tie = set(case.gen_buses), set(case.tie_lines)
    bus = {p.id: p for p in case.pmus}
    for name, sc in SCENARIOS.items():
        cfgs = fleet_configs(case, sc.fleet(case, 3))
        assert len(cfgs) == len(case.pmus), name
    (g,) = SCENARIOS["gen_pmu_dead"].victims(case, 3)
    assert bus[g].bus in gens
    (t,) = SCENARIOS["tie_pmu_dead"].victims(case, 3)
    assert tie & set(bus[t].lines)
    dead = {c.pmu_id: c for c in fleet_configs(case, SCENARIOS["tie_pmu_dead"].fleet(case, 3))}
    assert dead[t].drop_prob == 1.0
    assert len(SCENARIOS["skew_100ms_third"].victims(case, 3)) == max(1, len(case.pmus) // 3)


def test_a_stuck_pmu_repeats_its_value_with_fresh_stamps():
    s = PmuStream(PmuConfig(pmu_id="p", bus=1, flows=["1-2"], stuck_from=0.05))
    out = [s.measure(t, 60.0 + t, 0.0, 1.0, t, [100.0 + t]) for t in (0.0, 1 / 60, 0.05, 0.1, 0.2)]
    assert [o.frequency for o in out[:2]] == [60.0, 60.0 + 1 / 60]
    assert {o.frequency for o in out[2:]} == {60.05} and {o.va for o in out[2:]} == {0.05}
    assert [o.stamp for o in out[2:]] == [0.05, 0.1, 0.2]
    assert [o.seq for o in out] == [0, 1, 2, 3, 4]


@pytest.mark.parametrize("bad, named", [
    ({"kind": "jam", "rate": 0.1}, "unknown impairment 'jam'"),
    ({"kind": "loss", "rate": -0.2}, "rate -0.2 is negative"),
    ({"kind": "loss", "rate": 0.2, "pmus": ["pmu1", "pmu999"]}, "['pmu999'] are not PMUs"),
    ({"kind": "skew", "rate": 0.1, "pmus": "some"}, "pmus 'some'"),
])
def test_a_bad_scenario_file_is_refused_naming_what_is_wrong(case, tmp_path, bad, named):
    f = tmp_path / "sc.json"
    f.write_text(json.dumps({"scenarios": [{"name": "x", "impairments": [bad]}]}))
    with pytest.raises(ConfigError) as err:
        load_scenarios(f, case)
    assert named in str(err.value) and str(f) in str(err.value)


def test_a_scenario_file_in_yaml_loads(case, tmp_path):
    f = tmp_path / "sc.yaml"
    f.write_text("scenarios:\n  - name: mine\n    impairments:\n"
                 "      - {kind: loss, rate: 0.3, pmus: [pmu1]}\n      - {kind: nan, rate: 0.1}\n")
    (sc,) = load_scenarios(f, case)
    assert sc.fleet(case, 0) == {"seed": 0, "defaults": {"nan_prob": 0.1},
                                 "pmus": [{"pmu_id": "pmu1", "drop_prob": 0.3}]}
