"""`tac bench graph`'s latency part runs and measures: a lone coordinator and its agents as
processes decide on every event it plays (it once timed nothing: its frames lacked quality
flags and were dropped, and a wall-time span was missed by float rounding)."""

from __future__ import annotations

from tac_tools.bench_graph import bench


def test_bench_graph_latency_completes_every_event_on_kundur():
    r = bench("kundur", 3, 60.0)
    assert r["completed"] == r["events"] == 3 and r["n_dc"] == 3
    assert 0 < r["p50_ms"] <= r["p99_ms"] <= r["max_ms"] < 5000
