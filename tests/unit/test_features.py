"""The y0 definition (tac.grid.features): the PMU estimator, the span after clearing, one
function offline and online, the same y02 from both engines, and refusal of other definitions."""

from __future__ import annotations

import json
import math
import shutil

import numpy as np
import pytest

from tac.errors import ArtifactError
from tac.grid.features import (
    FEATURES,
    LEGACY_FEATURES,
    angle_times,
    check_features,
    pmu_frequency,
    reports_from_angles,
    y02_from_angles,
    y02_from_reports,
)


@pytest.fixture(scope="module")
def kundur():
    from tac.grid.case import load_case

    return load_case("kundur")


def test_the_span_starts_after_clearing_and_holds_six_reports_at_60_fps():
    T = FEATURES.window_s(60.0)
    for t_clear in (2.05, 2.0537, 1.0 + 1 / 120):
        tr = FEATURES.report_times(t_clear, 60.0)
        assert len(tr) == 6 and np.allclose(np.diff(tr), 1 / 60)
        assert np.all(tr - T > t_clear + FEATURES.margin_s - 1e-9)  # every window after it
        assert np.allclose(tr * 60, np.round(tr * 60))  # on the reporting grid
        assert np.all(angle_times(FEATURES, t_clear, 60.0) > t_clear)
    assert FEATURES.ready_time(2.05, 60.0) == pytest.approx(2.2)
    assert FEATURES.tag == "pmu-window/1" != LEGACY_FEATURES


def test_the_estimator_is_exact_on_a_ramp_and_takes_wrapped_angles():
    T = 1 / 30
    f = pmu_frequency(0.3, 0.3 - 2 * math.pi * 0.25 * T, T, 60.0)
    assert f == pytest.approx(60.25)
    a0 = math.pi - 0.01  # across the +-pi seam
    a1 = a0 + 2 * math.pi * 0.1 * T - 2 * math.pi
    assert pmu_frequency(a1, a0, T, 60.0) == pytest.approx(60.1)


def test_y02_ignores_the_jump_at_clearing_and_equals_the_reports_mean():
    t_clear = 2.05
    t = np.round(np.arange(2.05, 2.4, 1 / 120), 9)
    df = np.array([0.02, -0.01])  # Hz, generator buses; reference at +0.005 Hz
    a_gen = 2 * math.pi * np.outer(t, df) + 0.3
    a_ref = 2 * math.pi * 0.005 * t
    a_gen[0] += 0.4  # the solution at the clearing instant itself (a jump): never used
    y = y02_from_angles(FEATURES, t_clear, 60.0, t, a_gen, a_ref)
    np.testing.assert_allclose(y, df - 0.005, atol=1e-12)
    f = reports_from_angles(FEATURES, t_clear, 60.0, t, a_gen, a_ref, shift_reports=1)
    assert f.shape == (6, 3)
    np.testing.assert_allclose(y02_from_reports(f[:, :-1], f[:, -1]), df - 0.005, atol=1e-12)
    with pytest.raises(ValueError, match="the span needs"):
        y02_from_angles(FEATURES, t_clear, 60.0, t[t < 2.15], a_gen[t < 2.15], a_ref[t < 2.15])


def test_reports_with_a_missing_value_are_left_out():
    f_gen = np.array([[60.1, 60.2], [np.nan, 60.2], [60.3, 60.2]])
    y = y02_from_reports(f_gen, [60.0, 60.0, 60.0])
    np.testing.assert_allclose(y, [0.2, 0.2])
    assert np.isnan(y02_from_reports([[np.nan]], [60.0])).all()


def test_other_definitions_are_refused_by_name():
    check_features(FEATURES.tag, "x")
    with pytest.raises(ArtifactError, match="busfreq-at-clearing/1.*pmu-window/1.*retrain"):
        check_features(LEGACY_FEATURES, "model m")


def test_a_model_of_the_old_definition_is_refused_on_load(tmp_path):
    from tac.learn.artifact import load_model

    src = load_model("models/kundur/default")
    assert src.features == FEATURES.tag
    old = tmp_path / "old"
    shutil.copytree("models/kundur/default", old)
    d = json.loads((old / "model.json").read_text())
    del d["features"]  # as written before the field existed
    (old / "model.json").write_text(json.dumps(d))
    with pytest.raises(ArtifactError, match=f"model {old}: its features are "
                       f"'{LEGACY_FEATURES}'"):
        load_model(old)
    assert load_model(old, features=None).features == LEGACY_FEATURES


def test_both_engines_read_the_same_y02(kundur):
    """ANDES and the batch engine integrate the same event differently (the old BusFreq-at-
    clearing feature was 44-58 % apart on WECC-179); the PMU-window feature agrees. Measured
    (fault 9): ANDES at 1/30, 1/120, 1/480 s and the batch engine at 1/60, 1/240, 1/960 s all
    within 0.5 % of each other but ANDES at its coarse 1/30 s (8 % off its own 1/480 s)."""
    from tac.grid.andes_engine import AndesEngine
    from tac.grid.batch.run import BatchPlant, run_events
    from tac.grid.fault import Fault
    from tac.grid.features import y02_of_engine

    buses = [7, 9]
    plant = BatchPlant.build(kundur)
    res = run_events(plant, buses, np.zeros((1, len(kundur.dc_ids)), np.uint8), t_end=2.6)
    eng = AndesEngine(kundur, kundur.base_oc, dt=1 / 120)
    for bus, b in zip(buses, res, strict=True):
        fault = Fault.for_case(kundur, bus)
        eng.reset()
        eng.schedule_fault(fault)
        eng.advance_to(fault.t_clear)
        a = y02_of_engine(kundur, eng)
        rel = np.linalg.norm(a - b.y02) / np.linalg.norm(a)
        assert rel < 0.03, (bus, rel, a, b.y02)
        assert np.linalg.norm(a) > 1e-2  # a real deviation, not two zeros


def test_validate_features_scores_the_three_sources_and_prints_the_last_line(tmp_path):
    import re
    import subprocess
    import sys

    out = subprocess.run(
        [sys.executable, "-m", "tac.cli", "validate", "features", "--case", "kundur", "--ocs",
         "OC2", "--faults", "8,9", "--t-end", "4", "--out", str(tmp_path)],
        capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-2000:]
    last = out.stdout.strip().splitlines()[-1]
    m = re.fullmatch(r"features spearman_andes=(\S+) regret_andes_mean=(\S+) "
                     r"same_pick_andes=(\S+) spearman_pmu=(\S+) regret_pmu_mean=(\S+)", last)
    assert m, last
    rho_a, reg_a, same, rho_p, reg_p = map(float, m.groups())
    assert -1 <= rho_a <= 1 and -1 <= rho_p <= 1 and reg_a >= 0 and reg_p >= 0
    assert 0 <= same <= 1
    rep = json.loads((tmp_path / "features.json").read_text())
    assert rep["summary"]["andes"]["n"] == rep["summary"]["pmu"]["n"] == 2
    assert (tmp_path / "features.png").stat().st_size > 0
    md = (tmp_path / "features.md").read_text()
    assert "tac validate features --case kundur" in md and "| andes | 2 |" in md
