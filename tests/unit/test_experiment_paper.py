"""`tac experiment paper` (tac.experiments.paper) on the shipped Kundur dataset and model."""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np
import pytest

from tac.combos import combo_codes
from tac.errors import ConfigError
from tac.experiments.paper import g_differences
from tac.experiments.paper.config import PaperConfig
from tac.experiments.paper.context import load_inputs
from tac.experiments.paper.runner import run_paper
from tac.experiments.paper.spectra import coi_spectrum

REPO = Path(__file__).resolve().parents[2]
DATA = REPO / "data" / "kundur"
MODEL = REPO / "models" / "kundur" / "default"  # shipped, trained on the Kundur case
if not (DATA / "dataset.json").is_file() or os.environ.get("TAC_TEST_FRESH_DATA"):
    # a clean clone has no data/ (git-ignored): a small Kundur data set of the same case, made
    # here with the batch engine (6 OCs x 6 faults x 8 combinations, ~1 min)
    DATA = Path(tempfile.gettempdir()) / f"tac-test-kundur-{os.getpid()}"


@pytest.fixture(scope="module", autouse=True)
def _dataset():
    if not (DATA / "dataset.json").is_file():
        from tac.data.generate import generate
        from tac.grid.case import load_case

        case = load_case("kundur")
        ocs = [case.oc(n) for n in ("OC1", "OC2", "OC3", "OC6", "OC9", "OC10")]
        generate(case, str(DATA), ocs, list(case.fault_buses), progress=False, engine="batch")
    yield


def _cfg(out: Path, **kw) -> PaperConfig:
    base = {"case": "kundur", "data": str(DATA), "model": str(MODEL), "out": str(out),
            "progress": False, "mbc": False}
    return PaperConfig(**{**base, **kw})


@pytest.fixture(scope="module")
def report_af(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("paper_af")
    run_paper(_cfg(out, sections="a,f,g", n_decide=50))
    return out


def _load(out: Path, s: str) -> dict:
    return json.loads((out / "results" / f"{s}.json").read_text())


def test_section_list_is_honoured(report_af):
    res = {p.stem for p in (report_af / "results").glob("*.json")}
    assert res == {"a", "f", "g"}
    pngs = {p.name for p in report_af.glob("*.png")}
    assert pngs == {"a_ta_schemes.png"}
    md = (report_af / "README.md").read_text()
    assert "## a." in md and "## f." in md and "## g." in md
    assert "## b." not in md and "## e." not in md
    assert "--sections a" in md  # the command regenerating the section's figure


def test_rerun_of_one_section_keeps_the_others(report_af, tmp_path):
    out = tmp_path / "r"
    shutil.copytree(report_af, out)
    before = _load(out, "a")["created"]
    run_paper(_cfg(out, sections="f", n_decide=20))
    assert _load(out, "a")["created"] == before
    md = (out / "README.md").read_text()
    assert "## a." in md and "## f." in md


def test_table_best_is_lowest_and_dic_is_dataset_S_of_its_pick(report_af):
    from tac.coordinate import Coordinator
    from tac.data.dataset import Dataset
    from tac.learn.artifact import load_model

    a = _load(report_af, "a")
    ds = Dataset.open(DATA)
    coord = Coordinator(load_model(MODEL), threads=1)
    assert a["rows_base"] and all(r["oc"] == "OC2" for r in a["rows_base"])
    assert [r["fault_bus"] for r in a["rows_paper"]] == a["paper_faults"]
    for r in a["rows_base"]:
        assert "MBC" not in r["codes"]  # --no-mbc
        for s, v in r["S"].items():
            assert r["S"]["best"] <= v + 1e-15, s
        assert r["S"]["no DC"] == pytest.approx(r["S"]["no DC"])
        ev = ds.read_event(r["event_id"])
        S = dict(zip(combo_codes(ev.combos).tolist(), ev.S.tolist(), strict=True))
        assert r["S"]["DIC"] == pytest.approx(S[r["codes"]["DIC"]], rel=1e-12)
        assert r["S"]["fixed set"] == pytest.approx(S[7], rel=1e-12)  # kundur: every DC on
        assert r["S"]["no DC"] == pytest.approx(S[0], rel=1e-12)
        assert r["codes"]["DIC"] == coord.decide(np.concatenate([ev.y01, ev.y02])).code
        assert r["reduction_pct"]["DIC"] == pytest.approx(
            100 * (1 - S[r["codes"]["DIC"]] / S[0]))
    s = a["summary_all"]
    assert s["n"] == len(Dataset.open(DATA).event_ids()) and 0 <= s["dic_top1"] <= s["n"]
    assert "mean_red_MBC" not in s


def test_decision_time_section(report_af):
    f = _load(report_af, "f")
    assert f["n"] == 50 and f["n_combos"] == 8
    assert 0 < f["p50_ms"] <= f["p99_ms"] <= f["max_ms"]


def test_bad_inputs_raise_config_error(tmp_path):
    with pytest.raises(ConfigError, match="--sections"):
        _cfg(tmp_path, sections="a,z").section_list()
    with pytest.raises(ConfigError, match="--data"):
        load_inputs(_cfg(tmp_path / "o", data=str(tmp_path / "missing")))
    with pytest.raises(ConfigError, match="--model"):
        load_inputs(_cfg(tmp_path / "o", model=str(tmp_path / "missing")))
    # a dataset of another case
    bad = tmp_path / "data_wecc"
    bad.mkdir()
    meta = json.loads((DATA / "dataset.json").read_text())
    meta["case_id"] = "wecc179"
    (bad / "dataset.json").write_text(json.dumps(meta))
    with pytest.raises(ConfigError, match="dataset is for case 'wecc179'"):
        load_inputs(_cfg(tmp_path / "o", data=str(bad)))
    # a model of another case
    m = tmp_path / "model_wecc"
    shutil.copytree(MODEL, m)
    mj = json.loads((m / "model.json").read_text())
    mj["case_id"] = "wecc179"
    (m / "model.json").write_text(json.dumps(mj))
    with pytest.raises(ConfigError, match="model is for case 'wecc179'"):
        load_inputs(_cfg(tmp_path / "o", model=str(m)))
    # same case id, other case version
    mj["case_id"], mj["case_hash"] = "kundur", "0" * 64
    (m / "model.json").write_text(json.dumps(mj))
    with pytest.raises(ConfigError, match="--model"):
        load_inputs(_cfg(tmp_path / "o", model=str(m)))
    with pytest.raises(ConfigError, match="no event"):
        ctx = load_inputs(_cfg(tmp_path / "o"))
        ctx.event("OC2", 107)


def test_command_line_round_trip(tmp_path):
    from tac.cli import build

    cfg = _cfg(tmp_path, lc_epochs=5, mbc_linearisation="andes")
    cmd = cfg.command("b")
    assert "--sections b" in cmd and "--no-mbc" in cmd and "--lc-epochs 5" in cmd
    assert "--mbc-linearisation andes" in cmd and "linearisation" not in _cfg(tmp_path).command()
    args = build().parser.parse_args(cmd.split()[1:])
    assert args.sections == "b" and args.no_mbc and args.lc_epochs == 5
    assert args.mbc_linearisation == "andes"
    assert args.func.__module__ == "tac.experiments.paper_commands"


def test_coi_spectrum_peak_and_common_mode():
    t = np.arange(2.05, 20.0, 1 / 30)
    H = np.array([3.0, 3.0])
    f0 = 0.7
    osc = 1e-3 * np.sin(2 * np.pi * f0 * t) * np.exp(-0.1 * (t - 2))
    f, a = coi_spectrum(t, np.stack([1 + osc, 1 - osc], 1), H, 2.05)
    assert abs(f[np.argmax(a)] - f0) < 0.06
    _, a0 = coi_spectrum(t, np.stack([1 + osc, 1 + osc], 1), H, 2.05)  # no relative motion
    assert a0.max() < 1e-12


def test_section_g_says_where_dic_loses():
    row = {"fault_bus": 5, "oc": "OC2", "codes": {"no DC": 0, "fixed set": 7, "DIC": 3, "best": 6},
           "S": {"no DC": 1.0, "fixed set": 0.7, "DIC": 0.8, "best": 0.6},
           "reduction_pct": {"no DC": 0.0, "fixed set": 30.0, "DIC": 20.0, "best": 40.0},
           "dic_regret_pct": 33.3}
    summ = {"n": 1, "dic_beats_fixed": 0, "dic_top1": 0, "dic_mean_regret_pct": 33.3,
            "dic_max_regret_pct": 33.3, "fixed_worse_than_none": 0, "dic_worse_than_none": 0}
    info = {"case": "kundur", "engine": "andes", "n_events": 1, "n_combos": 8, "t_end": 20.0,
            "t_switch": 2.55, "model_structure": {"kind": "structured"}, "model_params": 10}
    g = g_differences.run({"a": {"summary_all": summ, "rows_paper": [row], "rows_base": [row]}}, info)
    text = "\n".join(g["bullets"])
    assert "DIC does not beat the fixed set here" in text
    assert "DIC loses to the fixed set at the base OC for faults 5" in text


def test_learning_curve_section(tmp_path):
    run_paper(_cfg(tmp_path, sections="d", lc_epochs=3, lc_counts="2,4",
                   lc_test_ocs="OC6,OC10"))
    d = _load(tmp_path, "d")
    assert [c["n_ocs"] for c in d["curve"]] == [2, 4]
    assert d["test_ocs"] == ["OC6", "OC10"]
    assert all(np.isfinite(c["mean_mape"]) for c in d["curve"])
    assert (tmp_path / "d_learning_curve.png").is_file()


@pytest.mark.slow
@pytest.mark.andes
def test_case_study_and_delay_resimulate_consistently(tmp_path):
    run_paper(_cfg(tmp_path, sections="b,e", cases_b="OC2:6", delays="0.149,0.5"))
    b = _load(tmp_path, "b")
    (c,) = b["cases"]
    assert (tmp_path / c["figure"]).is_file()
    for s, v in c["S_resim"].items():  # batch engine vs the dataset's ANDES S
        assert v == pytest.approx(c["row"]["S"][s], rel=0.05), s
    e = _load(tmp_path, "e")
    assert {r["fault_bus"] for r in e["rows"]} == {5, 6, 7, 8, 9, 10}
    for r in e["rows"]:  # tau = t_switch - t_clear is the nominal switching instant
        assert r["S_dic"]["0.5"] == pytest.approx(r["S_dic_t_switch"], rel=1e-9)
        assert r["S_loss"] == r["S_none"]


@pytest.mark.slow
@pytest.mark.andes
def test_generalisation_section(tmp_path):
    run_paper(_cfg(tmp_path, sections="c", gen_train_faults="5,6", lc_epochs=5))
    c = _load(tmp_path, "c")
    assert c["gen_faults"] == [1, 3]
    assert len(c["models"]) == 2 and c["corridor"]["train_faults"] == [5, 6]
    for r in c["rows"]:
        for m in r["models"].values():
            assert -1 <= m["spearman"] <= 1 and m["regret_pct"] >= 0
    assert {s["fault_bus"] for s in c["spectra"] if s["unseen"]} == {1, 3}


def test_every_section_module_has_title_run_and_render():
    from tac.experiments.paper.config import SECTIONS
    from tac.experiments.paper.report import section

    for key in SECTIONS:
        mod = section(key)
        assert mod.TITLE and callable(mod.run) and callable(mod.render), key


def test_delay_summary_has_the_deployed_fixed_set_row():
    from tac.experiments.paper.e_delay import ROWS, _summary, render

    rows = [{"oc": "OC2", "fault_bus": b, "dic": 3, "S_none": 1.0, "S_fixed": 0.8,
             "S_fixed_pre": sp, "S_dic_t_switch": 0.7, "S_dic": {"0.5": sd}, "S_loss": 1.0}
            for b, sp, sd in ((5, 0.6, 0.7), (6, 0.9, 0.7))]
    s = _summary(rows, [0.5])
    assert s["fixed_pre"]["mean_vs_fixed_pct"] == pytest.approx(100 * (0.25 - 0.125) / 2)
    assert s["0.5"]["worse_than_fixed_pre"] == 1 and s["0.5"]["worse_than_fixed"] == 0
    assert s["loss"]["worse_than_fixed_pre"] == 2
    text = "\n".join(render({"t_clear": 2.05, "t_switch": 2.55, "rows": rows, "summary": s,
                             "taus": [0.5]}, {"case": "kundur"}))
    assert ROWS["fixed_pre"] in text
    g = "\n".join(g_differences._e({"summary": s, "t_switch": 2.55}, False))
    assert "as deployed (on before the fault)" in g and "wins on the mean at every delay" in g


def test_learning_curve_on_a_separate_data_set_with_a_count_of_test_ocs(tmp_path):
    run_paper(_cfg(tmp_path, sections="d", lc_epochs=2, lc_counts="2", lc_test_ocs="2",
                   lc_data=str(DATA)))
    d = _load(tmp_path, "d")
    assert len(d["test_ocs"]) == 2 and d["data"] == str(DATA)
    with pytest.raises(ConfigError, match="--lc-test-ocs 99"):
        run_paper(_cfg(tmp_path, sections="d", lc_test_ocs="99"))


def test_designs_section_puts_other_reports_beside_this_one(report_af, tmp_path):
    """h: this plant's summary from section a, a held-out model's metrics, other reports."""
    out = tmp_path / "this"
    shutil.copytree(report_af, out)
    other = tmp_path / "other"
    (other / "results").mkdir(parents=True)
    h_other = {"design": "other-design", "case": "kundur@x", "case_hash": "0" * 64,
               "data": "d", "model": "m", "base_oc": "OC2",
               "summary_all": {**_load(report_af, "a")["summary_all"], "mean_red_DIC": 12.5},
               "paper_faults": {}, "fixed_pre": None, "heldout": None}
    (other / "results" / "h.json").write_text(json.dumps(h_other))
    with pytest.raises(ConfigError, match="none of its test events"):  # trained on every event
        run_paper(_cfg(out, sections="h", heldout_model=str(MODEL)))
    run_paper(_cfg(out, sections="h", compare=f"{other},{tmp_path / 'missing'}"))
    h = _load(out, "h")
    assert h["heldout"] is None
    assert h["summary_all"] == _load(report_af, "a")["summary_all"]
    text = (out / "README.md").read_text()
    assert "`other-design`" in text and "+12.5 %" in text and "no `results/h.json`" in text
    assert (out / "h_designs.png").is_file()
    with pytest.raises(ConfigError, match="needs section a"):
        run_paper(_cfg(tmp_path / "empty", sections="h"))


def test_delay_section_puts_delay_aware_dic_beside_delay_blind():
    from tac.experiments.paper.e_delay import AWARE, BEST, _summary, render, row_name

    rows = [{"oc": "OC2", "fault_bus": b, "dic": 3, "S_none": 1.0, "S_fixed": 0.8,
             "S_fixed_pre": 0.6, "S_dic_t_switch": 0.7, "S_dic": {"0.5": 0.7, "2": 0.9},
             "S_loss": 1.0, "aware": {"0.5": 3, "2": 1}, "S_aware": {"0.5": 0.7, "2": sa},
             "S_best": {"0.5": 0.7, "2": 0.62}}
            for b, sa in ((5, 0.5), (6, 0.55))]
    s = _summary(rows, [0.5, 2.0])
    assert s[f"{AWARE}2"]["worse_than_fixed_pre"] == 0 and s["2"]["worse_than_fixed_pre"] == 2
    assert s[f"{AWARE}0.5"]["mean_vs_none_pct"] == s["0.5"]["mean_vs_none_pct"]
    res = {"t_clear": 2.05, "t_switch": 2.55, "rows": rows, "summary": s, "taus": [0.5, 2.0],
           "model": {"id": "blind", "switch_delays": [0.5]},
           "delay_model": {"path": "models/x", "id": "aware-id", "switch_delays": [0.2, 2.0]}}
    text = "\n".join(render(res, {"case": "kundur"}))
    assert row_name(f"{AWARE}2") in text and "`aware-id`" in text
    assert row_name(f"{BEST}2") in text and s[f"{BEST}2"]["worse_than_fixed_pre"] == 2
    g = "\n".join(g_differences._e({"summary": s, "t_switch": 2.55}, False))
    assert "Delay-aware DIC" in g and "tau 2 s +12.5 % (blind -50.0 %)" in g
    assert "Even the best combination for the delay" in g and "2 s (-3.3 %)" in g


def test_interaction_section_says_where_the_fixed_set_starts_to_hurt(report_af, tmp_path):
    """i: this plant's events from section a, other designs of a gain sweep beside it, and the
    statement of the first k where the fixed set is worse than no DC."""
    from tac.experiments.paper.i_interaction import gain_factor

    out = tmp_path / "this"
    shutil.copytree(report_af, out)
    run_paper(_cfg(out, sections="i"))
    i, a = _load(out, "i"), _load(report_af, "a")
    ev = i["events_all"]
    assert i["k"] is None and ev["n"] == a["n_events"]
    assert ev["fixed_hurts"] == a["summary_all"]["fixed_worse_than_none"]
    assert ev["headroom_mean_pts"] >= 0 and ev["dic_gap_to_best_mean_pts"] >= 0
    assert i["delay"] is None  # no section e here
    others = []
    for k, hurts in ((1.0, 0), (2.0, 3)):
        d = out.parent / f"k{k:g}"
        (d / "results").mkdir(parents=True)
        hurt = [{"oc": "OC2", "fault_bus": 7, "fixed_red_pct": -4.0}] * hurts
        (d / "results" / "i.json").write_text(json.dumps(
            {**i, "design": f"x-k{k:g}", "k": k, "compare": [],
             "events_all": {**ev, "fixed_hurts": hurts, "hurt_events": hurt}}))
        others.append(str(d))
    run_paper(_cfg(out, sections="i", compare=",".join(others + [str(tmp_path / "nope")])))
    text = (out / "README.md").read_text()
    assert "## i." in text and "`x-k1`" in text and "`x-k2`" in text
    assert "The fixed set starts to hurt at k = 2: worse than no DC on 3/" in text
    assert "worse than no DC 0/" in text and "no `results/i.json`" in text
    assert (out / "i_interaction.png").is_file()
    with pytest.raises(ConfigError, match="needs section a"):
        run_paper(_cfg(tmp_path / "empty", sections="i"))
    assert gain_factor("independent-k1.5") == 1.5 and gain_factor("residue") is None


def test_delay_section_on_chosen_faults_only(tmp_path):
    """e with --delay-faults: only those events of the delay OCs are re-simulated."""
    from tac.grid.case import load_case

    bus = load_case("kundur").fault_buses[0]
    run_paper(_cfg(tmp_path, sections="e", delays="0.5", delay_faults=str(bus),
                   delay_model="none"))
    e = _load(tmp_path, "e")
    assert [r["fault_bus"] for r in e["rows"]] == [bus] and e["delay_model"] is None
    assert e["summary"]["0.5"]["n"] == 1
