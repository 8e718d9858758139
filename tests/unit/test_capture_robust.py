"""The capture under impaired frames (issue 27): y0 from measured values, the partial-y0 record,
the thin-data guard; and the offline chain (tac.experiments.impairments) on a synthetic plant."""

from __future__ import annotations

import numpy as np
import pytest

from tac.grid.features import FEATURES
from tac.repair.quality import Quality
from tac.runtime import FeatureCapture

OK, REP = int(Quality.OK), int(Quality.REPAIRED_MINIMAL_ERROR)
CH = ["p[6-7]", "f[10]", "f[12]", "f[14]"]


def _feed(cap, frame):
    """Frames at 60 fps from ``frame(k, t) -> (values, quality)``, the fault at 2.0 s (heard
    with report 121), cleared at 2.05 s (with report 124); the y0 captured."""
    got = None
    for k in range(0, 160):
        t = k / 60
        if k == 121:
            cap.fault_applied(2.0)
        if k == 124:
            cap.fault_cleared(2.05)
        got = got or cap.add_frame(t, *frame(k, t))
    return got


def _run(cap, repaired_at=(), dead=(), f_rep=61.0):
    """Frames at 60 fps: steady before the fault at 2.0 s; after clearing (2.05 s) f[10] = 60.1,
    f[12] = 59.9, f[14] (reference) = 60.0. ``repaired_at``: (channel, frame time) pairs that
    the supervisor repaired with ``f_rep`` (a stale estimate); ``dead``: channels never there."""
    def frame(k, t):
        post = t > 2.05
        vals = {"p[6-7]": 100.0, "f[10]": 60.1 if post else 60.0,
                "f[12]": 59.9 if post else 60.0, "f[14]": 60.0}
        qual = dict.fromkeys(CH, OK)
        for c, tr in repaired_at:
            if abs(tr - t) < 1e-9:
                vals[c], qual[c] = f_rep, REP
        for c in dead:
            vals[c], qual[c] = float("nan"), int(Quality.MISSING)
        return vals, qual

    return _feed(cap, frame)


def _span_times():
    return [float(t) for t in FEATURES.report_times(2.05, 60.0)]


def test_measured_y02_leaves_out_repaired_reports_the_shipped_capture_averages_them():
    ts = _span_times()
    rep = [("f[10]", ts[1]), ("f[10]", ts[4]), ("f[14]", ts[2])]
    old = _run(FeatureCapture(["6-7"], [10, 12], 14), rep)
    new = _run(FeatureCapture(["6-7"], [10, 12], 14, measured=True), rep)
    assert new.y0 == pytest.approx([100.0, 0.1, -0.1], abs=1e-9)
    assert abs(old.y0[1] - 0.1) > 0.1  # the stale repairs pulled the shipped capture off
    assert set(new.partial_channels) == {"f[10]", "f[12]"}  # f[12]: the reference repaired once
    assert new.unmeasured_channels == () and new.filled_channels == ()
    assert set(old.partial_channels) == {"f[10]", "f[12]"}  # said so either way


def test_measured_y02_uses_repaired_values_only_where_a_channel_has_no_measured_one():
    rep = [("f[12]", t) for t in _span_times()]
    got = _run(FeatureCapture(["6-7"], [10, 12], 14, measured=True), rep, f_rep=59.95)
    assert got.y0 == pytest.approx([100.0, 0.1, -0.05], abs=1e-9)
    assert got.unmeasured_channels == ("f[12]",) and "f[12]" in got.partial_channels


def test_clean_frames_give_the_shipped_y0_bit_for_bit():
    a = _run(FeatureCapture(["6-7"], [10, 12], 14))
    b = _run(FeatureCapture(["6-7"], [10, 12], 14, measured=True))
    assert np.array_equal(a.y0, b.y0) and b.partial_channels == () and not b.partial


def test_thin_data_guard_decides_on_a_dead_channel_and_names_it():
    fill = np.array([90.0, 0.0, 0.0])
    assert _run(FeatureCapture(["6-7"], [10, 12], 14, measured=True), dead=["f[12]"]) is None
    assert _run(FeatureCapture(["6-7"], [10, 12], 14), dead=["p[6-7]"]) is None
    got = _run(FeatureCapture(["6-7"], [10, 12], 14, measured=True, fill=fill), dead=["f[12]"])
    assert got.y0 == pytest.approx([100.0, 0.1, 0.0], abs=1e-9)
    assert got.filled_channels == ("f[12]",) and got.partial
    got = _run(FeatureCapture(["6-7"], [10, 12], 14, measured=True, fill=fill), dead=["p[6-7]"])
    assert got.y0 == pytest.approx([90.0, 0.1, -0.1], abs=1e-9)
    assert got.filled_channels == ("p[6-7]",) and got.unmeasured_channels == ("p[6-7]",)


def test_the_offline_chain_replays_a_plant_through_supervisor_and_capture():
    """A recorded plant (synthetic truths: steady, then each generator bus at its own offset
    after clearing) replayed with and without loss: clean gives the truth's y02 exactly; with
    loss, measured-only stays on it while the shipped capture averages repaired values."""
    from types import SimpleNamespace

    from tac.experiments.impairments import Recording, replay
    from tac.pmu import PmuTruth
    from tac.runtime.plant import APPLIED, CLEARED

    pmus = [SimpleNamespace(id="pmu6", bus=6, lines=["6-7"]),
            SimpleNamespace(id="pmu10", bus=10, lines=[]),
            SimpleNamespace(id="pmu12", bus=12, lines=[]),
            SimpleNamespace(id="pmu14", bus=14, lines=[])]
    case = SimpleNamespace(pmus=pmus, case_id="toy", gen_buses=[10, 12], tie_lines=["6-7"])
    off = {6: 0.0, 10: 0.2, 12: -0.1, 14: 0.0}
    rec = Recording()
    step = 1 / 30
    for k in range(1, 80):
        t = k * step
        post = t > 2.05 + 1e-9
        truth = {p.id: PmuTruth(60.0 + (off[p.bus] if post else 0.0), 0.0, 1.0, 0.0,
                                [100.0] if p.lines else []) for p in pmus}
        rec.ops.append(("s", t, truth))
        if abs(t - 2.0) < 1e-9:
            rec.ops.append(("e", t, APPLIED, 2.0))
        if abs(t - 2.0667) < 1e-3:
            rec.ops.append(("e", t, CLEARED, 2.05))
        rec.ops.append(("d", t))

    def caps():
        return {"frames": FeatureCapture(["6-7"], [10, 12], 14),
                "measured": FeatureCapture(["6-7"], [10, 12], 14, measured=True)}

    import tac.runtime.plant as plant_mod

    real = plant_mod.fleet_configs

    def fleet_configs(case_, imp):  # the toy case's placement (no ANDES case behind it)
        from tac.pmu import PmuFleetConfig
        rows = [{**{k: v for k, v in imp.get("defaults", {}).items()}, "pmu_id": p.id,
                 "bus": p.bus, "flows": p.lines} for p in pmus]
        return PmuFleetConfig(seed=imp.get("seed", 0), pmus=rows).build()

    plant_mod.fleet_configs = fleet_configs
    try:
        clean = replay(rec, case, {}, caps())["captured"]
        lossy = replay(rec, case, {"seed": 4, "defaults": {"drop_prob": 0.3}}, caps())
    finally:
        plant_mod.fleet_configs = real
    for v in ("frames", "measured"):
        assert clean[v].y0 == pytest.approx([100.0, 0.2, -0.1], abs=1e-9)
        assert clean[v].partial_channels == ()
    got = lossy["captured"]
    assert got["measured"].y0 == pytest.approx([100.0, 0.2, -0.1], abs=1e-9)
    assert got["measured"].partial
    assert np.abs(got["frames"].y0[1:] - [0.2, -0.1]).max() > 1e-3


def _f_true(t, slope):
    """A bus frequency: steady, a spike at the fault's inception (2.0 s), low during the fault,
    a ramp after clearing (2.05 s), so that a report read at the wrong instant is off."""
    if t <= 2.0 + 1e-9:
        return 60.0
    if t <= 2.0 + 1 / 30 + 1e-9:
        return 61.0
    if t <= 2.05 + 1e-9:
        return 60.5
    return 60.0 + slope * (t - 2.05)


def _vm_true(t):
    """A bus voltage: it jumps down at the fault's inception (2.0 s) and back at its clearing
    (2.05 s), at every bus in the same instant."""
    if t <= 2.0 + 1e-9:
        return 1.0
    if t <= 2.05 + 1e-9:
        return 0.7
    return 0.98 - 0.01 * (t - 2.05)


VM = ["vm[10]", "vm[12]", "vm[14]"]


def _run_skewed(cap, skew, slopes, delay=None, drop=()):
    """Frames at 60 fps with each PMU's clock off by ``skew`` s; ``delay``: a frequency that
    answers the fault late (a far bus), with its voltage on time; ``drop``: (channel, report)
    pairs lost (quality MISSING)."""
    def frame(k, t):
        vals = {"p[6-7]": 100.0}
        for c, sl in slopes.items():
            vals[c] = _f_true(t - skew[c] - (delay or {}).get(c, 0.0), sl)
            vals["vm" + c[1:]] = _vm_true(t - skew[c])
        qual = dict.fromkeys([*CH, *VM], OK)
        for c, kk in drop:
            if kk == k:
                vals[c], qual[c] = float("nan"), int(Quality.MISSING)
        return vals, qual

    return _feed(cap, frame)


SLOPES = {"f[10]": 1.0, "f[12]": -0.5, "f[14]": 0.2}
NO_SKEW = dict.fromkeys(SLOPES, 0.0)


def test_deskew_reads_a_skewed_clock_at_its_offset_found_from_the_voltage_jumps():
    skew = {"f[10]": 0.05, "f[12]": -0.1, "f[14]": 0.0}  # +3 and -6 reports at 60 fps
    clean = _run_skewed(FeatureCapture(["6-7"], [10, 12], 14, measured=True), NO_SKEW, SLOPES)
    plain = _run_skewed(FeatureCapture(["6-7"], [10, 12], 14, measured=True), skew, SLOPES)
    cap = FeatureCapture(["6-7"], [10, 12], 14, measured=True, deskew=True)
    fixed = _run_skewed(cap, skew, SLOPES)
    assert list(cap.skews) == [3, -6, 0]
    assert fixed.y0 == pytest.approx(clean.y0, abs=1e-12)
    assert np.abs(plain.y0[1:] - clean.y0[1:]).max() > 0.02
    assert fixed.frame_time >= clean.frame_time  # the late clock's span was waited for
    unskewed = FeatureCapture(["6-7"], [10, 12], 14, measured=True, deskew=True)
    got = _run_skewed(unskewed, NO_SKEW, SLOPES)
    assert np.array_equal(got.y0, clean.y0) and list(unskewed.skews) == [0, 0, 0]


def test_deskew_takes_no_offset_from_a_frequency_that_answers_the_fault_late():
    """A far bus's frequency steps late (inertia), its voltage on time: the clock is right
    (the capture before found a false offset from the frequency, reports/impairments)."""
    cap = FeatureCapture(["6-7"], [10, 12], 14, measured=True, deskew=True)
    _run_skewed(cap, NO_SKEW, SLOPES, delay={"f[12]": 4 / 60})
    assert list(cap.skews) == [0, 0, 0]


def test_deskew_leaves_a_clock_whose_evidence_is_ambiguous_uncorrected():
    """A skewed PMU whose reports at both jumps were dropped: each jump shows half at two
    offsets, a tie, so no offset is taken (a wrong one would move y02 further)."""
    skew = {"f[10]": 0.05, "f[12]": 0.0, "f[14]": 0.0}
    cap = FeatureCapture(["6-7"], [10, 12], 14, measured=True, deskew=True)
    _run_skewed(cap, skew, SLOPES, drop=[("vm[10]", 124), ("vm[10]", 127)])
    assert list(cap.skews) == [0, 0, 0]
    cap = FeatureCapture(["6-7"], [10, 12], 14, measured=True, deskew=True)
    _run_skewed(cap, skew, SLOPES, drop=[("vm[10]", 124)])  # one jump whole: still found
    assert list(cap.skews) == [3, 0, 0]


def test_stuck_takes_a_pmu_that_repeats_one_value_through_the_fault_as_no_measurement():
    def frame(k, t):
        vals = {"p[6-7]": 100.0, "f[14]": _f_true(t, 0.2), "f[10]": _f_true(t, 1.0),
                "f[12]": 60.0 if k >= 60 else _f_true(t, -0.5),  # stuck from 1 s
                "f[13]": _f_true(t, -0.5) + 0.001}  # f[12]'s neighbour, alive
        return vals, dict.fromkeys([*CH, "f[13]"], OK)

    def run(cap):
        return _feed(cap, frame)

    fill = np.array([100.0, 0.3, 0.3])
    plain = run(FeatureCapture(["6-7"], [10, 12], 14, measured=True, fill=fill))
    cap = FeatureCapture(["6-7"], [10, 12], 14, measured=True, fill=fill, stuck=True)
    got = run(cap)
    assert plain.y0[2] == pytest.approx(60.0 - np.mean([_f_true(t, 0.2) for t in _span_times()]))
    assert cap.stuck_channels == ("f[12]",)
    assert got.y0[2] == 0.3 and "f[12]" in got.filled_channels and "f[12]" in got.partial_channels
    prox = FeatureCapture(["6-7"], [10, 12], 14, measured=True, fill=fill, stuck=True,
                          proxies={12: 13})
    got = run(prox)
    want = np.mean([_f_true(t, -0.5) + 0.001 - _f_true(t, 0.2) for t in _span_times()])
    assert got.y0[2] == pytest.approx(want, abs=1e-12)  # read at the neighbour bus
    assert "f[12]" in got.partial_channels and "f[12]" not in got.filled_channels


def test_proxy_reads_a_reference_missing_from_the_span_at_its_neighbour():
    """A loss burst over the reference's whole span: every generator's deviation needs it;
    with ``proxy`` they are read against the nearest PMU bus at the same instants, and every
    one is marked partial."""
    def frame(k, t):
        post = t > 2.05
        ref = 60.0 + (0.3 * (t - 2.05) if post else 0.0)  # the reference swings
        vals = {"p[6-7]": 100.0, "f[10]": ref + (0.1 if post else 0.0),
                "f[12]": ref - (0.1 if post else 0.0), "f[14]": ref, "f[15]": ref}
        qual = dict.fromkeys([*CH, "f[15]"], OK)
        if 2.05 < t < 2.5:
            vals["f[14]"], qual["f[14]"] = float("nan"), int(Quality.MISSING)
        return vals, qual

    def run(cap):
        return _feed(cap, frame)

    ext = run(FeatureCapture(["6-7"], [10, 12], 14, measured=True, extend=12,
                             fill=np.zeros(3)))
    got = run(FeatureCapture(["6-7"], [10, 12], 14, measured=True, extend=12,
                             fill=np.zeros(3), proxies={14: 15}))
    assert got.y0 == pytest.approx([100.0, 0.1, -0.1], abs=1e-9)
    assert np.abs(ext.y0[1:] - [0.1, -0.1]).max() > 0.05  # its later reports: off
    assert set(got.partial_channels) == {"f[10]", "f[12]"}


def test_capture_kinds_are_checked_and_frequency_proxies_are_neighbours():
    from tac.errors import ConfigError
    from tac.grid import load_case
    from tac.runtime.capture import CAPTURES, capture_steps, frequency_proxies

    for k in CAPTURES:
        capture_steps(k)
    for bad in ("measured+bogus", "fill+measured", "extend", "measured+fill+fill", ""):
        with pytest.raises(ConfigError, match="capture"):
            capture_steps(bad)
    case = load_case("wecc179")
    prox = frequency_proxies(case)
    pairs = {tuple(sorted(p)) for p in case.network["line_pairs"]}
    assert prox[case.reference_bus] in {p.bus for p in case.pmus}
    assert tuple(sorted((case.reference_bus, prox[case.reference_bus]))) in pairs
    assert set(prox) == {p.bus for p in case.pmus}


def test_extend_takes_a_generator_unmeasured_in_the_span_from_the_reports_after_it():
    rep = [("f[12]", t) for t in _span_times()]  # a loss burst over f[12]'s whole span
    plain = _run(FeatureCapture(["6-7"], [10, 12], 14, measured=True), rep, f_rep=59.95)
    got = _run(FeatureCapture(["6-7"], [10, 12], 14, measured=True, extend=12), rep,
               f_rep=59.95)
    assert plain.y0[2] == pytest.approx(-0.05, abs=1e-9)  # the repaired values
    assert got.y0 == pytest.approx([100.0, 0.1, -0.1], abs=1e-9)  # measured, just after
    assert "f[12]" in got.partial_channels


def test_the_offline_table_scores_each_pick_against_the_clean_pick_the_best_and_the_fixed_set(
        tmp_path):
    from tac.experiments.impairments import last_line, summarise, write_report

    def row(scenario, pick, S, clean_S=1.0, best=0.9, fixed=1.1):
        return {"scenario": scenario, "clean_pick": 3, "clean_S": clean_S, "best": best,
                "S_fixed_pre": fixed, "clean_y0": [1.0, 2.0, 3.0], "repaired_share": 0.0,
                "variants": {"v": {"decided": True, "pick": pick, "S": S, "y0": [1.0, 2.0, 3.3],
                                   "partial": [], "unmeasured": [], "filled": []}}}

    rows = [row("unimpaired", 3, 1.0), row("unimpaired", 3, 1.0),
            row("loss", 3, 1.0), row("loss", 5, 1.2)]
    table = summarise(rows, 1, ["v"])
    loss = next(t for t in table if t["scenario"] == "loss")
    assert loss["same_pick_pct"] == 50.0
    assert loss["ta_vs_clean_mean"] == pytest.approx(1.1) and loss["ta_vs_clean_max"] == 1.2
    assert loss["regret_max_pct"] == pytest.approx(100 * (1.2 - 0.9) / 0.9)
    assert loss["worse_than_fixed"] == 1 and loss["y02_err_mean"] == pytest.approx(0.3 / 13 ** 0.5)
    assert last_line(table, "v") == ("impairments worst_same_pick=50.0 worst_regret_mean="
                                     f"{(100 * 0.1 / 0.9 + 100 * 0.3 / 0.9) / 2:.2f} "
                                     f"worst_vs_fixed_mean={(100 * (1 - 1 / 1.1) + 100 * (1 - 1.2 / 1.1)) / 2:.2f}")
    meta = {"case": "kundur", "command": "tac validate impairments --case kundur", "model": "m",
            "ocs": ["OC2"], "faults": [8], "n_events": 2, "failed": [], "data": "data/x",
            "wall_s": 1.0, "fixed_set": ["dc6"], "what": {"loss": "random loss"}}
    write_report(tmp_path, rows, table, meta, ["v"], last_line(table, "v"))
    text = (tmp_path / "README.md").read_text()
    assert "| loss | v | 50 % | 1.1000 / 1.2000 |" in text and str(tmp_path) not in text
