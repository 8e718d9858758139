"""The live view's pieces without a graph: the loopback rule, the derived channels, the shipped
layouts, the plant's E(t)/E(t0), and the ros2msg schemas (decoded by an independent reader)."""

from __future__ import annotations

import json
import math
from types import SimpleNamespace

import numpy as np
import pytest

from tac.energy import oscillation_energy
from tac.errors import ConfigError
from tac.runtime.energy_live import LiveEnergy
from tac_tools.view.bridge import check_bind
from tac_tools.view.derived import dc_on_off, decision_summary


@pytest.mark.parametrize("host", ["127.0.0.1", "127.0.0.2", "::1", "localhost"])
def test_loopback_hosts_are_served(host):
    check_bind(host, allow_remote=False)


@pytest.mark.parametrize("host", ["0.0.0.0", "192.168.1.7", "::", "example.org"])
def test_other_hosts_are_refused_unless_allowed(host):
    with pytest.raises(ConfigError, match=f"host '{host}' is not a loopback address.*"
                       "allow_remote:=true"):
        check_bind(host, allow_remote=False)
    check_bind(host, allow_remote=True)


def _decision(**kw):
    base = dict(decision_id=2, event_id=1, dc_ids=["dc6", "dc7", "dc9"], q=[1.0, 0.0, 1.0],
                ta_chosen=0.25, ta_all_off=1.0, inference_time_s=0.0012, model_id="m",
                excluded_dc_ids=[])
    return SimpleNamespace(**{**base, **kw})


def test_decision_summary_reads_as_one_line():
    s, why = decision_summary(_decision(excluded_dc_ids=["dc7"]))
    assert why is None
    assert s["text"] == ("decision 2 (event 1): on dc6, dc9; off dc7; excluded dc7; estimated "
                         "S 0.25 vs 1 all off (75.0 % less); 1.20 ms")
    assert (s["on"], s["off"], s["reduction_pct"]) == (["dc6", "dc9"], ["dc7"], 75.0)
    json.dumps(s, allow_nan=False)  # what the JSON channel carries


@pytest.mark.parametrize(("kw", "reason"), [
    ({"q": [1.0, 0.0]}, "3 dc_ids but 2 q values"),
    ({"q": [1.0, 0.5, 0.0]}, "q must be 0 or 1"),
    ({"ta_chosen": math.inf}, "ta_chosen=inf is not finite"),
])
def test_a_malformed_decision_is_dropped_with_the_reason(kw, reason):
    s, why = decision_summary(_decision(**kw))
    assert s is None and reason in why


def _status(**kw):
    stamp = SimpleNamespace(sec=3, nanosec=0)
    base = dict(dc_id="dc6", applied_q=1.0, in_service=True, decision_id=1, p_osc_pu=0.0,
                p_ref_pu=0.0, command_latency_s=0.0, header=SimpleNamespace(stamp=stamp))
    return SimpleNamespace(**{**base, **kw})


def test_dc_on_off():
    assert dc_on_off(_status(), "dc6")[0] == {"dc": "dc6", "on": 1, "in_service": True,
                                             "decision_id": 1}
    assert dc_on_off(_status(in_service=False), "dc6")[0]["on"] == 0  # out of service: off
    assert dc_on_off(_status(applied_q=0.0), "dc6")[0]["on"] == 0
    assert "unknown dc_id 'dc6'" in dc_on_off(_status(), "dc7")[1]  # not the topic's DC
    assert "applied_q=0.3" in dc_on_off(_status(applied_q=0.3), "dc6")[1]


def test_live_energy_is_eq1_normalised_at_the_clearing():
    H = np.array([6.5, 6.5, 6.175, 6.175])
    live = LiveEnergy(H, 60.0)
    w = np.array([1.0, 1.001, 0.999, 1.0])
    before = live.update(1.0, w)
    assert math.isnan(before.ratio) and math.isnan(before.t0)
    assert before.energy == pytest.approx(float(oscillation_energy(w[None], H)[0]))
    live.cleared(2.05)
    assert math.isnan(live.update(2.0, w).ratio)  # the step before the clearing
    at = live.update(2.05, w)
    assert (at.ratio, at.t0, at.energy_t0) == (1.0, 2.05, at.energy)
    later = live.update(2.1, 1 + (w - 1) / 2)
    assert later.ratio == pytest.approx(0.25)  # E is quadratic in the speed deviations
    live.cleared(5.0)  # a second fault: E(t0) is taken again
    assert live.update(5.0, 1 + (w - 1) / 2).ratio == 1.0


@pytest.mark.parametrize("case_id", ["kundur", "wecc179"])
def test_shipped_layout_is_current_and_reads_the_graphs_topics(repo, case_id):
    from tac.grid import load_case
    from tac_tools.view.layout import layout_path, render, selected_pmus

    case = load_case(case_id, check_network=False)
    path = layout_path(case_id)
    assert path == repo / "config" / "foxglove" / f"{case_id}.json"
    assert path.read_text() == render(case), "regenerate: python -m tac_tools.view.layout"
    doc = json.loads(path.read_text())
    cfg = doc["configById"]
    freq = [p["value"] for p in cfg["Plot!frequencies"]["paths"]]
    pmus = selected_pmus(case)
    assert freq == [f"/grid/pmu/{p}.frequency_hz" for p in pmus]
    assert {p.id for p in case.pmus} >= set(pmus) and 2 <= len(pmus) <= 7
    assert cfg["Plot!energy"]["paths"][0]["value"] == "/grid/energy.ratio"
    assert [p["value"] for p in cfg["StateTransitions!dcs"]["paths"]] == [
        f"/ibr/{d}/status.applied_q" for d in case.dc_ids]
    assert cfg["RawMessages!decision"]["topicPath"] == "/coordinator/decision"
    assert cfg["DiagnosticSummary!diagnostics"]["topicToRender"] == "/diagnostics"

    def leaves(node):
        return [node] if isinstance(node, str) else leaves(node["first"]) + leaves(node["second"])
    assert sorted(leaves(doc["layout"])) == sorted(cfg)  # every panel placed, once


@pytest.mark.ros
def test_schemas_decode_rclpy_cdr_with_an_independent_reader():
    from mcap_ros2._dynamic import generate_dynamic
    from rclpy.serialization import serialize_message

    from tac_msgs.msg import PlantEnergy, PmuFrame
    from tac_tools.view.schemas import SEPARATOR, ros2msg_schema

    text = ros2msg_schema("tac_msgs/msg/PmuFrame")
    assert text.count(SEPARATOR) == 2
    assert "MSG: std_msgs/Header" in text and "MSG: builtin_interfaces/Time" in text
    m = PmuFrame(frame_index=7, channel_names=["f[1]", "p[6-7]"], values=[60.01, 401.5],
                 quality=[0, 2], repair_count=1, worst_latency_s=0.02)
    m.header.stamp.sec, m.header.frame_id = 4, "frame"
    dec = generate_dynamic("tac_msgs/msg/PmuFrame", text)["tac_msgs/msg/PmuFrame"]
    out = dec(serialize_message(m))
    assert (out.frame_index, out.channel_names, list(out.values), out.header.stamp.sec) == (
        7, ["f[1]", "p[6-7]"], [60.01, 401.5], 4)
    e = PlantEnergy(energy=0.5, energy_t0=2.0, ratio=0.25, t0_s=2.05)
    dec = generate_dynamic("tac_msgs/msg/PlantEnergy", ros2msg_schema(
        "tac_msgs/msg/PlantEnergy"))["tac_msgs/msg/PlantEnergy"]
    assert dec(serialize_message(e)).ratio == 0.25
