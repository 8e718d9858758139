"""DC design: the residue-method arithmetic and the case's DC design overlays."""

from __future__ import annotations

import math
import re
import shutil

import numpy as np
import pytest

from tac.design.leadlag import compensate, gain_for_damping, leadlag, shift, stage
from tac.errors import ConfigError
from tac.grid.case import config_dir, load_case

MU = complex(-0.09, 2 * math.pi * 0.9)


@pytest.mark.parametrize("angle", [-170, -120, -83, -39, 0, 45, 107, 160])
def test_compensation_turns_the_shift_into_pure_damping(angle):
    R = 3e-5 * np.exp(1j * math.radians(angle))
    comp = compensate(R, MU, Tw=10.0)
    assert abs(comp.phi_deg) <= 90.0 and len(comp.stages) <= 2
    d = shift(R, complex(0, MU.imag), comp.sign, 10.0, comp.stages)  # designed at j omega
    assert abs(abs(math.degrees(np.angle(d))) - 180.0) < 1.0  # straight into the left half-plane


def test_stage_gives_its_phase_and_gain_reaches_the_target():
    w = 5.0
    T1, T2 = stage(40.0, w)
    assert math.degrees(np.angle(leadlag(1j * w, [(T1, T2)]))) == pytest.approx(40.0, abs=1e-9)
    R = 2e-5 * np.exp(-1j * math.radians(70))
    comp = compensate(R, MU, 10.0)
    k = gain_for_damping(R, MU, comp, 10.0, zeta_target=0.066)
    lam = MU + shift(R, MU, comp.sign * k, 10.0, comp.stages)
    assert -lam.real / abs(lam) == pytest.approx(0.066, abs=1e-6)
    assert gain_for_damping(R, MU, comp, 10.0, 0.066, k_max=k / 2) == k / 2  # the cap binds


def test_frequency_gain_design_is_the_plant_of_the_shipped_data():
    a = load_case("wecc179@frequency-gain", check_network=False)
    assert a.design == "frequency-gain" and a.name == "wecc179@frequency-gain"
    assert [d.K for d in a.dcs] == [6000, 6000, 6000, 2000, 600, 3000, 3000]
    b = load_case("wecc179@residue", check_network=False)
    assert b.hash != a.hash and any(d.T1 > 0 for d in b.dcs)
    assert load_case(b.ref, check_network=False).hash == b.hash  # what workers load


def test_bad_design_overlays_are_refused_with_the_reason(tmp_path, monkeypatch):
    cfg = tmp_path / "config"
    shutil.copytree(config_dir() / "cases", cfg / "cases")
    monkeypatch.setenv("TAC_CONFIG_DIR", str(cfg))
    with pytest.raises(ConfigError, match=r"dc_design 'nope'.*designs: \['frequency-gain'"):
        load_case("wecc179@nope", check_network=False)
    over = cfg / "cases" / "dc_designs" / "wecc179" / "frequency-gain.yaml"
    text = over.read_text()
    over.write_text(text.replace("dc63: {input: local,", "dc63: {inputs: local,"))
    with pytest.raises(ConfigError, match=r"dcs.dc63: \['inputs'\] are not DC tuning fields"):
        load_case("wecc179@frequency-gain", check_network=False)
    over.write_text("\n".join(ln for ln in text.splitlines() if "dc79:" not in ln))
    with pytest.raises(ConfigError, match="must map every DC of the case"):
        load_case("wecc179@frequency-gain", check_network=False)
    over.write_text(text.replace("K: 6000,", "K: 0,", 1))
    with pytest.raises(ConfigError, match="with DC design .*K must not be 0"):
        load_case("wecc179@frequency-gain", check_network=False)


def test_a_data_set_records_the_dc_design_it_was_made_with():
    from tac.data.generate import make_meta

    a = make_meta(load_case("wecc179@frequency-gain", check_network=False), 2.55, 20.0)
    b = make_meta(load_case("wecc179@residue", check_network=False), 2.55, 20.0)
    assert a.dc_design == "frequency-gain" and a.case_name == "wecc179@frequency-gain"
    assert load_case(b.case_name, check_network=False).hash == b.case_hash
    assert not a.compatible(b)  # other tuning, other hash
    old = a.model_copy(update={"dc_design": ""})  # a set made before the field existed
    assert old.compatible(a) and old.case_name == "wecc179"


@pytest.mark.parametrize("argv, message", [
    (["--points", "-5"], r"--points -5: must be in \(0, 1\)"),
    (["--points", "0"], r"--points 0: must be in \(0, 1\)"),
    (["--points", "1.5"], r"--points 1.5: must be in \(0, 1\)"),
    (["--points", "nan"], r"--points nan: must be in \(0, 1\)"),
    (["--swing-mhz", "0"], r"--swing-mhz 0: must be in \(0, inf\)"),
    (["--swing-mhz", "-20"], r"--swing-mhz -20: must be in \(0, inf\)"),
    (["--tw", "0"], r"--tw 0: must be in \(0, inf\)"),
    (["--tw", "inf"], r"--tw inf: must be in \(0, inf\)"),
    (["--modes", "2"], r"--modes 2: must be an integer >= 3 .*3 DCs"),
    (["--modes", "-1"], r"--modes -1: must be an integer >= 3"),
    (["--name", "../x"], r"--name '\.\./x': must be letters"),
    (["--k", "1,2", "--margin", "0"], r"--margin 0: must be in \[1, inf\)"),
    (["--k", "1,2", "--points", "-5"], r"--points -5: must be in \(0, 1\)"),
    (["--oc", "OC99"], r"operating condition 'OC99' not in case kundur"),
])
def test_design_dcs_bad_option_names_it_and_writes_nothing(argv, message, tmp_path, monkeypatch,
                                                           capsys):
    from tac.cli import main

    cfg = tmp_path / "config"
    shutil.copytree(config_dir(), cfg)
    monkeypatch.setenv("TAC_CONFIG_DIR", str(cfg))
    monkeypatch.chdir(tmp_path)
    before = sorted(p for p in tmp_path.rglob("*"))
    rc = main(["design", "dcs", "--case", "kundur", "--out", str(tmp_path / "rep"), *argv])
    err = capsys.readouterr().err
    assert rc == 1 and "Traceback" not in err
    assert re.search(message, err), err
    assert sorted(p for p in tmp_path.rglob("*")) == before  # no overlay, no report
