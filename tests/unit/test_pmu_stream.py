"""PMU stream model: drops, bursts, latency, skew, noise, NaNs, reporting instants."""

from __future__ import annotations

import numpy as np
import pytest

from tac.latency import DelayQueue, Latency
from tac.pmu import STAT_SYNC_LOST, PmuConfig, PmuFleet, PmuStream


def _cfg(**kw) -> PmuConfig:
    base = {"pmu_id": "p1", "bus": 7, "flows": ["6-7", "7-8"], "fps": 60, "seed": 3}
    return PmuConfig.model_validate({**base, **kw})


def _run(stream: PmuStream, n: int, flows=(100.0, -50.0)):
    out = []
    for k in range(n):
        t = k / stream.cfg.fps
        out.append((t, stream.measure(t, 60.0, 0.0, 1.0, 0.1, flows)))
    return out


def test_random_drop_rate_matches_config():
    s = PmuStream(_cfg(drop_prob=0.2))
    res = _run(s, 6000)
    lost = np.mean([x is None for _, x in res])
    assert abs(lost - 0.2) < 0.02
    assert s.stats.dropped_random == sum(x is None for _, x in res)
    assert abs(s.cfg.expected_drop_rate - 0.2) < 1e-12


def test_burst_drops_come_in_runs_of_the_configured_length():
    cfg = _cfg(burst={"p_enter": 0.02, "p_exit": 0.2, "loss_bad": 1.0})
    s = PmuStream(cfg)
    lost = np.array([x is None for _, x in _run(s, 20000)])
    expect = 0.02 / 0.22
    assert abs(cfg.expected_drop_rate - expect) < 1e-12
    assert abs(lost.mean() - expect) < 0.025
    # run lengths of consecutive losses: geometric with mean 1/p_exit = 5
    edges = np.flatnonzero(np.diff(np.concatenate(([0], lost.astype(int), [0]))))
    runs = edges[1::2] - edges[::2]
    assert 3.5 < runs.mean() < 6.5
    # an i.i.d. channel with the same loss rate would have mean run ~ 1 / (1 - p) ~ 1.1
    assert runs.mean() > 2.5


def test_stamp_carries_skew_and_arrival_is_true_time_plus_latency():
    s = PmuStream(_cfg(skew=0.004, latency=0.03, sync_lost_skew=0.001))
    for t, x in _run(s, 50):
        assert x is not None
        assert x.stamp == pytest.approx(t + 0.004)
        assert x.arrival == pytest.approx(t + 0.03)
        assert x.stat & STAT_SYNC_LOST
    ok = PmuStream(_cfg(skew=0.0005, sync_lost_skew=0.001))
    assert _run(ok, 1)[0][1].stat & STAT_SYNC_LOST == 0


@pytest.mark.parametrize(
    "lat, lo, hi, mean",
    [
        ({"kind": "fixed", "value": 0.02}, 0.02, 0.02, 0.02),
        ({"kind": "uniform", "low": 0.01, "high": 0.05}, 0.01, 0.05, 0.03),
        ({"kind": "normal", "mean": 0.05, "std": 0.01}, 0.0, np.inf, 0.05),
        ({"kind": "exponential", "offset": 0.02, "mean": 0.03}, 0.02, np.inf, 0.05),
    ],
)
def test_latency_distribution(lat, lo, hi, mean):
    s = PmuStream(_cfg(latency=lat))
    d = np.array([x.arrival - t for t, x in _run(s, 4000)])
    assert d.min() >= lo - 1e-12 and d.max() <= hi + 1e-12
    assert abs(d.mean() - mean) < 0.003
    assert Latency.model_validate(lat).expected == pytest.approx(mean)


def test_latency_loss_counts_as_drop():
    s = PmuStream(_cfg(latency={"kind": "fixed", "value": 0.01, "loss": 0.1}))
    lost = np.mean([x is None for _, x in _run(s, 5000)])
    assert abs(lost - 0.1) < 0.015
    assert s.stats.lost_latency > 0 and s.stats.dropped_random == 0


def test_random_latency_reorders_and_delay_queue_delivers_in_arrival_order():
    cfgs = [
        _cfg(pmu_id=f"p{i}", bus=i, seed=i, latency={"kind": "uniform", "low": 0.0, "high": 0.1})
        for i in range(3)
    ]
    fleet = PmuFleet(cfgs)
    truth = {c.pmu_id: (60.0, 0.0, 1.0, 0.0, (1.0, 2.0)) for c in cfgs}
    from tac.pmu import PmuTruth

    truth = {k: PmuTruth(*v) for k, v in truth.items()}
    got = []
    for k in range(200):
        t = k / 120
        fleet.step(t, truth)
        got += fleet.deliver(t)
    arrivals = [s.arrival for s in got]
    assert arrivals == sorted(arrivals)
    stamps = [s.stamp for s in got if s.pmu_id == "p0"]
    assert stamps != sorted(stamps)  # out-of-order arrival per PMU does happen
    # fixed latency keeps order
    q: DelayQueue[int] = DelayQueue()
    for i in range(10):
        q.push(i * 0.1 + 0.05, i)
    assert [x for _, x in q.pop_due(10.0)] == list(range(10))


def test_noise_and_nan():
    s = PmuStream(_cfg(noise={"frequency": 0.001, "p": 2.0}, nan_prob=0.05))
    res = [x for _, x in _run(s, 4000)]
    f = np.array([x.frequency for x in res])
    p = np.array([x.flows[0] for x in res])
    assert np.nanstd(f) == pytest.approx(0.001, rel=0.1)
    assert np.nanstd(p) == pytest.approx(2.0, rel=0.1)
    vm = np.array([x.vm for x in res])
    assert np.all(vm[~np.isnan(vm)] == 1.0)  # zero noise configured on vm
    frac = np.mean(np.isnan(np.concatenate([x.values for x in res])))
    assert abs(frac - 0.05) < 0.01


def test_seeded_and_impairments_independent():
    a = [x is None for _, x in _run(PmuStream(_cfg(drop_prob=0.3)), 500)]
    b = [x is None for _, x in _run(PmuStream(_cfg(drop_prob=0.3, noise={"vm": 0.1})), 500)]
    c = [x is None for _, x in _run(PmuStream(_cfg(drop_prob=0.3, seed=4)), 500)]
    assert a == b  # noise does not change the drop pattern
    assert a != c


def test_due_gives_every_reporting_instant_once():
    s = PmuStream(_cfg(fps=30))
    got = []
    for t in np.cumsum(np.random.default_rng(0).uniform(0.001, 0.1, 200)):
        got += s.due(float(t))
    k = np.round(np.array(got) * 30)
    assert np.array_equal(k, np.arange(len(k)))
    assert s.next_time == pytest.approx(len(k) / 30)


def test_wrong_flow_count_is_an_error_and_mapping_is_accepted():
    s = PmuStream(_cfg())
    with pytest.raises(ValueError, match="1 flows given, config meters 2"):
        s.measure(0.0, 60.0, 0.0, 1.0, 0.0, [1.0])
    x = s.measure(0.0, 60.0, 0.0, 1.0, 0.0, {"7-8": 2.0, "6-7": 1.0})
    assert list(x.flows) == [1.0, 2.0] and x.flow_ids == ("6-7", "7-8")
    assert x.seq == 0  # the rejected call did not consume a reporting instant


def test_fleet_interpolates_a_coarse_snapshot_to_each_reporting_instant():
    from tac.pmu import PmuTruth

    cfg = _cfg(flows=["1-2"], fps=60)
    for interpolate, mid in ((True, 60.5), (False, 61.0)):
        fleet = PmuFleet([cfg], interpolate=interpolate)
        fleet.step(0.0, {"p1": PmuTruth(60.0, 0.0, 1.0, 0.0, [10.0])})
        fleet.step(1 / 30, {"p1": PmuTruth(61.0, 0.0, 1.0, 0.0, [20.0])})  # plant step 1/30 s
        got = {round(s.stamp * 60): s for s in fleet.deliver(1.0)}
        assert sorted(got) == [0, 1, 2]
        assert got[1].frequency == pytest.approx(mid)
        assert got[2].frequency == 61.0 and got[2].flows[0] == 20.0
    assert got[1].flows[0] == 20.0  # (no interpolation: the later snapshot, as it is)
