"""The shipped Foxglove layouts (``config/foxglove/<case>.json``): one per case, built from its
PMU placement and DCs. Every panel reads real topics of the graph (what a bag records too), so
one layout serves a live connection to `tac view` and a recorded bag; only the decision-summary
panel reads a channel of the view's own (empty when a bag is opened).

    python -m tac_tools.view.layout            # rewrite config/foxglove/*.json from the cases

Format: the layout JSON that the Foxglove app imports and exports (``configById`` + a
``layout`` tree of splits).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from tac.runtime import topics
from tac.runtime.topics import join

MAX_PMUS = 6  #: frequency traces in the PMU plot: generator buses, evenly spread, + reference
CASES = ("kundur", "wecc179")


def selected_pmus(case, n: int = MAX_PMUS) -> list[str]:
    """PMU ids of up to ``n`` generator buses (evenly spread over the case's list), then the
    reference bus's."""
    by_bus = {p.bus: p.id for p in case.pmus}
    gens = [b for b in case.gen_buses if b in by_bus and b != case.reference_bus]
    step = max(len(gens) / n, 1.0)
    picked = [gens[int(i * step)] for i in range(min(n, len(gens)))]
    return [by_bus[b] for b in picked] + [by_bus[case.reference_bus]]


def _series(path: str, label: str) -> dict:
    return {"value": path, "enabled": True, "timestampMethod": "receiveTime", "label": label}


def _plot(title: str, series: list[dict], **extra) -> dict:
    return {"foxglovePanelTitle": title, "paths": series, "showLegend": True,
            "legendDisplay": "floating", "showXAxisLabels": True, "showYAxisLabels": True,
            "isSynced": True, "xAxisVal": "timestamp", **extra}


def panels(case) -> dict[str, dict]:
    """configById: panel id -> config."""
    abs_ = lambda rel: join("", rel)  # noqa: E731  (the root-namespace name of a topic)
    pmus = selected_pmus(case)
    dcs = case.dc_ids
    return {
        "Plot!frequencies": _plot("PMU frequencies (Hz)", [
            _series(f"{abs_(topics.pmu(p))}.frequency_hz", p) for p in pmus]),
        "Plot!energy": _plot("E(t) / E(t0)", [
            _series(f"{abs_(topics.ENERGY)}.ratio", "E(t)/E(t0)")], minYValue=0),
        "StateTransitions!dcs": {
            "foxglovePanelTitle": "DC on/off (applied q)", "isSynced": True,
            "paths": [{"value": f"{abs_(topics.dc_status(d))}.applied_q", "label": d,
                       "timestampMethod": "receiveTime"} for d in dcs]},
        "RawMessages!summary": {"foxglovePanelTitle": "Decision (summary; live view only)",
                                "topicPath": f"{topics.VIEW_DECISION}.text", "expansion": "all"},
        "RawMessages!decision": {"foxglovePanelTitle": "Decision (message)",
                                 "topicPath": abs_(topics.DECISION), "expansion": "all",
                                 "diffEnabled": False},
        "DiagnosticSummary!diagnostics": {"foxglovePanelTitle": "/diagnostics",
                                          "topicToRender": topics.DIAGNOSTICS,
                                          "sortByLevel": True, "minLevel": 0, "pinnedIds": [],
                                          "hardwareIdFilter": ""},
    }


def layout(case) -> dict:
    """The whole layout: plots on the left (frequencies, energy, DC states), the decision and
    /diagnostics on the right."""
    left = {"direction": "column", "splitPercentage": 40, "first": "Plot!frequencies",
            "second": {"direction": "column", "splitPercentage": 55, "first": "Plot!energy",
                       "second": "StateTransitions!dcs"}}
    right = {"direction": "column", "splitPercentage": 45,
             "first": {"direction": "column", "splitPercentage": 30,
                       "first": "RawMessages!summary", "second": "RawMessages!decision"},
             "second": "DiagnosticSummary!diagnostics"}
    return {"configById": panels(case), "globalVariables": {}, "userNodes": {},
            "playbackConfig": {"speed": 1.0},
            "layout": {"direction": "row", "splitPercentage": 62, "first": left,
                       "second": right}}


def layout_path(case_id: str) -> Path:
    from tac_ros.workspace import repo_root

    return repo_root() / "config" / "foxglove" / f"{case_id}.json"


def render(case) -> str:
    return json.dumps(layout(case), indent=2) + "\n"


def main(argv: list[str] | None = None) -> int:
    from tac.grid import load_case

    for name in argv or list(CASES):
        case = load_case(name, check_network=False)
        path = layout_path(case.case_id)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(render(case))
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
