"""`tac experiment faults`, short: one Kundur event, unimpaired, under NaN storms and with an
agent killed before the fault, in lockstep in one process; the report and its last line."""

from __future__ import annotations

import argparse
import json
import re

import pytest

pytestmark = pytest.mark.ros


def test_short_fault_campaign_on_kundur(tmp_path, capsys, monkeypatch):
    from tac_tools.experiment_faults import run

    cfg = tmp_path / "faults.yaml"
    cfg.write_text("case: kundur\ngraph: config/graph/kundur.yaml\nocs: [OC2]\nfaults: [8]\n"
                   "horizon_s: 3.5\nscenarios: [unimpaired, nan_storm_10, agent_killed]\n")
    out = tmp_path / "report"
    args = argparse.Namespace(config=str(cfg), events=0, out=str(out), report_only=False)
    assert run(args) == 0
    last = capsys.readouterr().out.strip().splitlines()[-1]
    assert re.fullmatch(r"faults runs=3 events=1 min_same_decision=[0-9.]+ "
                        r"worst_ta_vs_unimpaired=[0-9.]+ worse_than_nodc=\d+ worse_than_fixed=\d+",
                        last), last
    rows = {r["scenario"]: r for r in json.loads((out / "runs.json").read_text())["rows"]}
    ref, killed = rows["unimpaired"], rows["agent_killed"]
    assert ref["q"] is not None and ref["samples_sent"] == ref["samples_received"]
    assert killed["victim"] in killed["excluded"]  # left out of the search, and switched off
    assert 0 < killed["t_excluded"] - killed["killed_at"] <= 1.3  # heartbeat timeout 1 s
    assert killed["victim"] not in [dc for _, dc, q in killed["q_log"] if q == 1.0]
    text = (out / "README.md").read_text()
    assert "| agent_killed | 1 |" in text and (out / "faults_ta.png").stat().st_size > 0
    saved = json.loads((out / "runs.json").read_text())
    assert saved["fixed_pre"]["OC2:8"] > 0 and "TA / fixed set on before the fault" in text
    assert str(tmp_path) not in text.replace(str(cfg), "")
    (out / "README.md").unlink()  # the report again from runs.json, no runs
    assert run(argparse.Namespace(**{**vars(args), "report_only": True})) == 0
    assert (out / "README.md").read_text().split("| scenario |")[1] == text.split("| scenario |")[1]
