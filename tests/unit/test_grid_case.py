"""Case files: schema and network validation, clear errors on bad input."""

from __future__ import annotations

import copy

import pytest
import yaml

from tac.combos import all_combos
from tac.errors import ConfigError
from tac.grid import load_case
from tac.grid.case import resolve_case_path
from tac.grid.factory import sample_oc
from tac.grid.fault import Fault
from tac.grid.oc import OperatingCondition


@pytest.fixture(scope="module")
def kundur_raw():
    return yaml.safe_load(resolve_case_path("kundur").read_text())


def _write(tmp_path, raw, name="c.yaml"):
    p = tmp_path / name
    p.write_text(yaml.safe_dump(raw))
    return p


def test_kundur_loads_with_its_views():
    c = load_case("kundur")
    assert c.case_id == "kundur" and len(c.hash) == 64
    assert c.dc_ids == ["dc6", "dc7", "dc9"]
    assert c.gen_buses == [1, 2, 3, 4] and c.reference_bus == 7
    assert "7-8" in c.tie_lines
    assert len(c.operating_conditions()) == 13 and c.base_oc.name == "OC2"
    assert {p.bus for p in c.pmus} >= {1, 2, 3, 4, 6, 7, 9, 8}


def test_wecc_case_matches_the_paper():
    c = load_case("wecc179")
    assert len(c.ibrs) == 11 and len(c.dc_ids) == 7
    assert {i.bus for i in c.ibrs if any(d.ibr == i.id for d in c.dcs)} >= {63, 79, 107, 140}
    assert c.tie_lines == ["6-7", "4-16", "4-159", "77-79", "83-84", "82-167", "82-169", "82-171",
                           "107-173", "107-175", "107-177"]
    assert len(c.fault_buses) == 11 and set(c.fault_buses) >= {57, 157, 69, 107, 154, 85, 13, 7}
    assert c.spec.generalisation_fault_buses == [28, 27, 6]
    assert c.xf(107) == 1e-2 and c.xf(57) == 1e-4
    assert c.spec.pss_keep_buses == [10, 29, 64, 69, 78, 139, 161]
    assert len(c.gen_buses) == 29 and len(c.operating_conditions()) == 13
    oc10, oc6 = c.oc("OC10"), c.oc("OC6")
    assert (oc10.load_scale, oc10.wind_scale) == (0.9, 0.69)
    assert (oc6.load_scale, oc6.wind_scale) == (0.7, 0.0)


def test_hash_is_content_based(tmp_path, kundur_raw):
    a = load_case(_write(tmp_path, kundur_raw, "a.yaml"))
    b = load_case(_write(tmp_path, kundur_raw, "b.yaml"))
    assert a.hash == b.hash
    raw = copy.deepcopy(kundur_raw)
    raw["dcs"][0]["K"] = 99
    assert load_case(_write(tmp_path, raw, "c.yaml")).hash != a.hash


@pytest.mark.parametrize("mutate, match", [
    (lambda r: r.update(bogus=1), "bogus: Extra inputs are not permitted"),
    (lambda r: r["dcs"][0].update(ibr="nope"), "dcs\\[dc6\\].ibr: 'nope' is not an IBR"),
    (lambda r: r["dcs"][1].pop("bus2"), "input 'diff' needs bus2"),
    (lambda r: r.update(base_oc="OC99"), "base_oc: 'OC99' not in operating_conditions"),
    (lambda r: r["dcs"][0].update(K=0), "DC dc6: K must not be 0"),
    (lambda r: r.update(t_switch=1.0), "timing"),
])
def test_schema_errors_name_the_key(tmp_path, kundur_raw, mutate, match):
    raw = copy.deepcopy(kundur_raw)
    mutate(raw)
    with pytest.raises(ConfigError, match=match):
        load_case(_write(tmp_path, raw), check_network=False)


@pytest.mark.parametrize("mutate, match", [
    (lambda r: r["ibrs"][0].update(bus=999), r"ibrs\[w6\].bus: bus 999 is not in the network"),
    (lambda r: r.update(tie_lines=["7-10"]), "no line between buses 7 and 10"),
    (lambda r: r.update(fault_buses=[5, 42]), "fault_buses: bus 42"),
    (lambda r: r.update(pss_keep_buses=[7]), "pss_keep_buses: bus 7 has no synchronous generator"),
])
def test_network_errors_name_bus_or_line(tmp_path, kundur_raw, mutate, match):
    raw = copy.deepcopy(kundur_raw)
    mutate(raw)
    with pytest.raises(ConfigError, match=match):
        load_case(_write(tmp_path, raw))


def test_unknown_case_name():
    with pytest.raises(ConfigError, match="available"):
        load_case("no_such_case")


def test_faults_ocs_combos():
    c = load_case("kundur")
    f = Fault.for_case(c, 8)
    assert (f.t_fault, f.t_clear, f.xf) == (2.0, 2.05, 1e-3)
    with pytest.raises(ValueError):
        Fault(8, 2.0, 1.9)
    combos = all_combos(3)
    assert combos.shape == (8, 3) and combos[5].tolist() == [1, 0, 1]
    a, b = sample_oc(c, 7, check=False), sample_oc(c, 7, check=False)
    assert a == b and 0.7 <= a.load_scale <= 1.08
    assert OperatingCondition.from_dict(a.to_dict()) == a


def test_fixed_set_names_dcs_and_leaves_the_hash_alone(tmp_path):
    import yaml

    from tac.errors import ConfigError
    from tac.grid import load_case
    from tac.grid.case import resolve_case_path

    base = load_case("kundur")
    doc = yaml.safe_load(resolve_case_path("kundur").read_text())
    doc["fixed_set"] = ["dc7"]
    p = tmp_path / "k.yaml"
    p.write_text(yaml.safe_dump(doc))
    assert load_case(p).hash == base.hash  # a comparison scheme, not the plant
    doc["fixed_set"] = ["dc99"]
    p.write_text(yaml.safe_dump(doc))
    with pytest.raises(ConfigError, match="fixed_set"):
        load_case(p)
