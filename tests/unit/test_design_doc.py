"""docs/DESIGN.md's claims that code can check: the interface count and list, the topic and
service tables against tac.runtime.topics, the node packages and their executables against their
setup.cfg, the node parameter tables against tac_ros.params (generated: a stale table fails here
and `python -m tac_ros.params` prints the true one)."""

from __future__ import annotations

import configparser
import re
from pathlib import Path

from tac.runtime import topics
from tac_ros.params import markdown_tables

ROOT = Path(__file__).resolve().parents[2]
DESIGN = (ROOT / "docs" / "DESIGN.md").read_text()


def _section(title: str) -> str:
    start = DESIGN.index(f"\n## {title}")
    end = DESIGN.find("\n## ", start + 1)
    return DESIGN[start:end if end > 0 else None]


def _first_cells(text: str) -> list[str]:
    """The first cell of each table row in ``text`` (header and rule rows left out)."""
    cells = []
    for line in text.splitlines():
        m = re.match(r"^\| `([^`]+)` \|", line)
        if m:
            cells.append(m[1])
    return cells


def test_the_message_and_service_count_and_names():
    msgs = sorted(p.stem for p in (ROOT / "tac_msgs" / "msg").glob("*.msg"))
    srvs = sorted(p.stem for p in (ROOT / "tac_msgs" / "srv").glob("*.srv"))
    assert f"{len(msgs)} messages, {len(srvs)} services" in DESIGN
    interfaces = _section("Interfaces (`tac_msgs`)")
    for name in msgs + srvs:
        assert name in interfaces, f"tac_msgs {name} is not described under Interfaces"


def test_the_topic_table_is_the_graph_topics():
    graph_ns = "/"
    want = {topics.join(graph_ns, t) for t in (
        topics.CLOCK, topics.DIAGNOSTICS, topics.EVENTS, topics.ENERGY, topics.PMU_BATCH,
        topics.FRAMES, topics.DECISION, topics.LOCKSTEP_TICK, topics.LOCKSTEP_ACK,
        topics.pmu("<pmu_id>"), topics.q_cmd("<dc>"), topics.dc_status("<dc>"))}
    want_services = {topics.join(graph_ns, topics.INJECT_FAULT),
                     topics.join(graph_ns, topics.set_in_service("<dc>"))}
    table = _first_cells(_section("Topics and services"))
    rows = set(table)
    assert len(table) == len(rows), "a topic listed twice"
    assert rows == want | want_services, (sorted(rows - want - want_services),
                                          sorted(want | want_services - rows))


def test_the_node_packages_and_executables():
    rows = {}
    for line in _section("Layout").splitlines():
        m = re.match(r"^\| `(tac_\w+)` \| ament_python \| ([^|]+)\|", line)
        if m:
            rows[m[1]] = set(re.findall(r"`(\w+)`", m[2]))
    packages = {}
    for cfg in sorted(ROOT.glob("tac_*/setup.cfg")):
        parser = configparser.ConfigParser()
        parser.read(cfg)
        scripts = parser["options.entry_points"]["console_scripts"].strip().splitlines()
        packages[cfg.parent.name] = {s.split("=")[0].strip() for s in scripts}
    assert rows == packages


def test_the_parameter_tables_are_the_models():
    m = re.search(r"<!-- params:begin -->\n(.*?)<!-- params:end -->", DESIGN, re.S)
    assert m, "docs/DESIGN.md has no params:begin/end block"
    assert m[1] == markdown_tables(), (
        "docs/DESIGN.md's parameter tables are stale: replace the block with the output of "
        "`python -m tac_ros.params`")
