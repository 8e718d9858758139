"""Supervisor: alignment deadline, late/duplicate/future/malformed intake, flags, statistics."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tac.errors import ConfigError
from tac.pmu import STAT_DATA_INVALID, PmuFleet, PmuSample
from tac.pmu.synthetic import SyntheticGrid
from tac.repair import Quality, Supervisor, SupervisorConfig
from tac.repair.bench import run_synthetic


def _sup(**kw) -> Supervisor:
    pmus = [{"pmu_id": "a", "bus": 1, "flows": ["1-2"]}, {"pmu_id": "b", "bus": 2}]
    return Supervisor(SupervisorConfig.model_validate({"pmus": pmus, "fps": 50, **kw}))


def _s(pid: str, stamp: float, f: float = 50.0, seq: int = 0, **kw) -> PmuSample:
    flows = kw.pop("flows", np.array([10.0]) if pid == "a" else np.zeros(0))
    ids = kw.pop("flow_ids", ("1-2",) if pid == "a" else ())
    return PmuSample(pid, seq, 1, stamp, f, 0.0, 1.0, 0.0, ids, np.asarray(flows), **kw)


def test_channels_fixed_by_config():
    sup = _sup()
    assert sup.channels == (
        "f[1]",
        "rocof[1]",
        "vm[1]",
        "va[1]",
        "p[1-2]",
        "f[2]",
        "rocof[2]",
        "vm[2]",
        "va[2]",
    )


def test_frame_waits_for_lag_then_publishes_what_arrived():
    sup = _sup(lag=0.1)
    assert sup.push(_s("a", 1.0), now=1.01) == "accepted"
    assert sup.poll(1.099) == []  # deadline 1.1 not reached
    frames = sup.poll(1.1)
    assert [f.index for f in frames] == [50]
    f = frames[0]
    assert f.time == 1.0 and f.pmus_present == 1
    assert f.value("f[1]") == 50.0 and f.quality[0] == Quality.OK
    assert np.all(f.quality[5:] == Quality.MISSING)  # b never seen: nothing to repair from
    assert math.isnan(f.value("f[2]"))
    assert f.worst_latency == pytest.approx(0.01)


def test_late_accepted_late_dropped_duplicate_future():
    sup = _sup(lag=0.1)
    sup.push(_s("a", 1.0), now=1.0)
    # b's sample for T=1.0 arrives after the deadline but before the poll: late-accepted
    assert sup.push(_s("b", 1.0), now=1.15) == "accepted"
    assert sup.push(_s("b", 1.0), now=1.15) == "duplicate"
    f = sup.poll(1.15)
    assert f[0].quality[5] == Quality.LATE_ACCEPTED and f[0].quality[0] == Quality.OK
    assert f[0].late_accepted == 1
    # after the frame is out, a sample for it is late
    assert sup.push(_s("a", 1.0, seq=1), now=1.2) in ("late", "duplicate")
    assert sup.push(_s("b", 1.02, seq=1), now=1.2) == "late"  # 1.02 + lag < 1.15: went out
    assert sup.push(_s("b", 1.06, seq=3), now=1.2) == "accepted"
    f = sup.poll(1.2)
    assert [x.index for x in f] == [53, 54, 55] and f[0].quality[5] == Quality.LATE_ACCEPTED
    assert sup.push(_s("a", 1.06, seq=3), now=1.3) == "late"
    assert sup.push(_s("a", 9.0), now=1.3) == "future"
    d = sup.diagnostics()
    assert d["late"] >= 1 and d["future"] == 1 and d["pmu.a.late"] >= 1


def test_skewed_stamps_land_in_the_nearest_slot():
    sup = _sup(lag=0.05)
    sup.push(_s("a", 1.0 + 0.004), now=1.01)  # 4 ms skew at 50 fps (20 ms period)
    sup.push(_s("b", 1.0 - 0.006), now=1.01)
    f = sup.poll(1.06)
    assert [x.index for x in f] == [50] and f[0].pmus_present == 2


def test_unknown_malformed_invalid():
    sup = _sup()
    assert sup.push(_s("zz", 1.0), now=1.0) == "unknown"
    bad = _s("a", 1.0, flows=np.array([1.0, 2.0]))  # 1 flow id, 2 flows
    assert sup.push(bad, now=1.0) == "malformed"
    assert sup.push(_s("a", float("nan")), now=1.0) == "malformed"
    assert sup.push(_s("b", 1.0, stat=STAT_DATA_INVALID), now=1.0) == "accepted"
    d = sup.diagnostics()
    assert d["unknown"] == 1 and d["malformed"] == 2 and d["pmu.b.invalid"] == 1
    assert "last_reject" in d
    f = sup.poll(2.0)[0]
    assert np.all(f.quality[5:] == Quality.MISSING)  # invalid data is not used


def test_flows_mapped_by_id_not_position():
    sup = Supervisor(
        SupervisorConfig.model_validate(
            {"pmus": [{"pmu_id": "a", "bus": 1, "flows": ["1-2", "1-3"]}], "fps": 50}
        )
    )
    sup.push(_s("a", 1.0, flows=[3.0, 2.0], flow_ids=("1-3", "1-2")), now=1.0)
    f = sup.poll(2.0)[0]
    assert f.value("p[1-2]") == 2.0 and f.value("p[1-3]") == 3.0


def _synthetic(method: str, drop: float, seconds: float = 12.0, n: int = 8, **kw):
    grid = SyntheticGrid(n, 2, seed=1)
    cfgs = grid.pmu_configs(
        fps=60, drop_prob=drop, latency={"kind": "uniform", "low": 0.005, "high": 0.06}
    )
    sup = Supervisor(SupervisorConfig.for_pmus(cfgs, fps=60, lag=0.1, method=method, **kw))
    fleet = PmuFleet(cfgs)
    frames, n_samples = run_synthetic(grid, sup, fleet, seconds)
    return grid, sup, fleet, frames


@pytest.mark.parametrize("method", ["statistical", "minimal-error"])
def test_frames_complete_under_20pct_drops(method):
    grid, sup, fleet, frames = _synthetic(method, 0.2)
    assert len(frames) == 12 * 60 - 5  # every slot from the first up to now - lag
    idx = [f.index for f in frames]
    assert idx == list(range(idx[0], idx[0] + len(idx)))
    after = [f for f in frames if f.time > 1.0]  # once history exists
    assert all(f.complete for f in after)
    q = np.array([f.quality for f in after])
    flag = (
        Quality.REPAIRED_STATISTICAL if method == "statistical" else Quality.REPAIRED_MINIMAL_ERROR
    )
    assert abs(np.mean(q != Quality.OK) - 0.2) < 0.03  # ~20 % of values repaired
    assert np.mean(q == flag) > 0.15
    d = sup.diagnostics()
    assert d["frames"] == len(frames) and d[f"repairs.{sup.method.name}"] > 0
    for pid, s in fleet.streams.items():  # supervisor's drop rate agrees with the stream's
        assert abs(d[f"pmu.{pid}.drop_rate"] - s.stats.drop_rate) < 0.01
        assert abs(d[f"pmu.{pid}.drop_rate"] - 0.2) < 0.05
    assert 0.005 <= d["latency.p50"] <= d["latency.p90"] <= d["latency.p99"] <= 0.06


def test_measured_values_pass_through_untouched():
    grid, sup, fleet, frames = _synthetic("minimal-error", 0.2, seconds=3.0)
    for f in frames[-20:]:
        ok = f.quality == Quality.OK
        assert np.allclose(f.values[ok], grid.values(f.time).reshape(-1)[ok])


def test_late_policy_history_writes_late_values_into_history():
    sup = _sup(lag=0.02, late_policy="history")
    sup.push(_s("a", 1.0), now=1.0)
    sup.poll(1.03)
    assert sup.push(_s("b", 1.0, f=49.9), now=1.05) == "late"
    assert sup.late_used == 1
    assert sup.history.last(1)[0, 5] == 49.9
    sup2 = _sup(lag=0.02, late_policy="drop")
    sup2.push(_s("a", 1.0), now=1.0)
    sup2.poll(1.03)
    sup2.push(_s("b", 1.0, f=49.9), now=1.05)
    assert np.isnan(sup2.history.last(1)[0, 5])


@pytest.mark.parametrize(
    "bad, key",
    [
        ({"method": "kriging"}, "method"),
        ({"fps": 7}, "fps"),
        ({"lag": -0.1}, "lag"),
        ({"statistical": {"statistic": "mode"}}, "statistical.statistic"),
        ({"dnn": {"hidden": 0}}, "dnn.hidden"),
        ({"pmus": []}, "pmus"),
    ],
)
def test_bad_supervisor_config_names_key(bad, key):
    data = {"pmus": [{"pmu_id": "a", "bus": 1}], **bad}
    with pytest.raises(ConfigError, match=rf"^sup.yaml: {key}: "):
        SupervisorConfig.from_dict(data, "sup.yaml")


def test_channel_collision_is_rejected_with_a_hint():
    data = {"pmus": [{"pmu_id": "a", "bus": 1}, {"pmu_id": "b", "bus": 1}]}
    with pytest.raises(ConfigError, match="channel_naming: pmu"):
        SupervisorConfig.from_dict(data)
    cfg = SupervisorConfig.from_dict({**data, "channel_naming": "pmu"})
    assert cfg.channel_names[0] == "f[a]"
