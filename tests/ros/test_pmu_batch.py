"""tac.runtime.pmu_batch: a step's samples packed into one PmuBatch come back as the same samples,
stamped to the nanosecond as the per-PMU topics stamp them; an entry that is no sample of its
PMU costs that entry only."""

from __future__ import annotations

import numpy as np
import pytest

pytestmark = pytest.mark.ros


def _fleet():
    from tac.grid import load_case
    from tac.runtime.plant import fleet_configs

    return fleet_configs(load_case("wecc179", check_network=False), "")


def _samples(pmus, t: float):
    from tac.pmu import PmuSample

    rng = np.random.default_rng(3)
    return [PmuSample(c.pmu_id, 5 + i, c.bus, t - 0.004 * i + rng.uniform(-1e-6, 1e-6),
                      60 + rng.normal(), rng.normal(), 1.0, 0.2, tuple(c.flows),
                      rng.normal(size=len(c.flows)) * 100, stat=i % 3 * 0x2000)
            for i, c in enumerate(pmus)]


def test_pack_then_unpack_gives_the_samples_back():
    from tac.runtime.pmu_batch import pack, unpack
    from tac_msgs.msg import PmuBatch
    from tac_ros.convert import to_stamp

    pmus = _fleet()
    sent = _samples(pmus, 12.3456789)
    m = pack(sent, 12.36, PmuBatch())
    got = list(unpack(m, {c.pmu_id: c for c in pmus}))
    assert [why for _, _, why in got] == [""] * len(sent)
    for s, (pid, r, _) in zip(sent, got, strict=True):
        st = to_stamp(s.stamp)  # as grid_sim stamps a PmuSample
        assert pid == r.pmu_id == s.pmu_id and (r.seq, r.bus, r.stat) == (s.seq, s.bus, s.stat)
        assert r.stamp == st.sec + st.nanosec * 1e-9
        assert (r.frequency, r.rocof, r.vm, r.va) == (s.frequency, s.rocof, s.vm, s.va)
        assert r.flow_ids == s.flow_ids and np.array_equal(r.flows, s.flows)


def test_stamps_round_as_to_stamp_does():
    from tac.runtime.pmu_batch import stamp_parts
    from tac_ros.convert import to_stamp

    t = np.concatenate([np.random.default_rng(0).uniform(0, 1e4, 5000),
                        [0.0, 0.9999999996, 1.9999999995, 3 - 1e-12, 2**20 + 0.5]])
    sec, ns = stamp_parts(t)
    want = [to_stamp(float(x)) for x in t]
    assert list(sec) == [w.sec for w in want] and list(ns) == [w.nanosec for w in want]


def test_a_bad_entry_is_dropped_alone_and_a_stamp_before_zero_is_zero():
    from tac.runtime.pmu_batch import pack, unpack
    from tac_msgs.msg import PmuBatch

    pmus = _fleet()
    sent = _samples(pmus[:3], 0.002)
    m = pack(sent, 0.03, PmuBatch())
    assert (m.stamp_sec[2], m.stamp_nanosec[2]) == (0, 0)  # skewed before t = 0: stamped 0
    m.bus[1] = 999_999
    m.pmu_ids[0] = "pmu_nobody"
    got = list(unpack(m, {c.pmu_id: c for c in pmus}))
    assert got[0][1] is None and "unknown PMU 'pmu_nobody'" in got[0][2]
    assert got[1][1] is None and f"bus 999999, but PMU {pmus[1].pmu_id}" in got[1][2]
    assert got[2][1] is not None and got[2][2] == ""
