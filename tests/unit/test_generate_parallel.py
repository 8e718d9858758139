"""`tac data generate` uses the whole machine by default: the parallelism chosen per engine, the
batch tasks split over the workers, the cluster on loopback, and the same data set as one worker."""

from __future__ import annotations

import os

import numpy as np
import pytest

from tac.data.generate import Task, batch_groups, default_parallelism, machine_cores


def test_default_parallelism_uses_every_core():
    n = len(os.sched_getaffinity(0))
    assert machine_cores() == n
    for engine in ("andes", "batch"):
        w, t = default_parallelism(engine)
        assert w * t == n and w >= 1 and t >= 1
        assert default_parallelism(engine, 16) == (16, 1)
    assert default_parallelism("andes", 1) == (1, 1)


def test_batch_tasks_are_split_over_the_workers_when_ocs_are_few():
    def task(oc, bus):
        return Task("kundur", {"name": oc}, {"bus": bus}, 2.55, 20.0, False)

    one_oc = [task("OC2", b) for b in (5, 6, 7, 8, 9)]
    assert [len(g) for g in batch_groups(one_oc, 1)] == [5]
    assert [len(g) for g in batch_groups(one_oc, 2)] == [3, 2]
    assert [len(g) for g in batch_groups(one_oc, 16)] == [1] * 5  # no more chunks than faults
    many = [task(oc, b) for oc in ("OC1", "OC2", "OC3") for b in (5, 6)]
    groups = batch_groups(many, 2)  # enough OCs: one task per OC, in plan order
    assert [[t.event_id for t in g] for g in groups] == [
        ["OC1__f5", "OC1__f6"], ["OC2__f5", "OC2__f6"], ["OC3__f5", "OC3__f6"]]


def test_the_local_cluster_listens_on_loopback_only():
    from tac.data.generate import dask_client

    with dask_client(2, threads=1) as client:
        addrs = [client.scheduler.address, *client.nthreads()]
        threads = client.run(_torch_threads)
    assert len(addrs) == 3 and all(a.startswith("tcp://127.0.0.1:") for a in addrs), addrs
    assert set(threads.values()) == {1}


def _torch_threads() -> int:
    import torch

    return torch.get_num_threads()


@pytest.mark.andes
@pytest.mark.slow
@pytest.mark.parametrize("engine", ["batch", "andes"])
def test_default_workers_give_the_same_dataset_as_one_worker(tmp_path, engine):
    from tac.data.dataset import Dataset
    from tac.data.generate import generate
    from tac.grid import load_case

    case = load_case("kundur")
    ocs, faults = [case.oc("OC2")], [8, 9]
    t_end = 3.0 if engine == "andes" else 4.0
    s1 = generate(case, tmp_path / "one", ocs, faults, t_end=t_end, workers=1, progress=False,
                  engine=engine)
    sn = generate(case, tmp_path / "all", ocs, faults, t_end=t_end, progress=False, engine=engine)
    assert (s1["workers"], s1["threads"]) == (1, 1)
    assert (sn["workers"], sn["threads"]) == default_parallelism(engine)
    for s in (s1, sn):
        assert (s["written"], s["failed"], s["sims"]) == (2, 0, 16)
        assert s["scheduler"].startswith("tcp://127.0.0.1:")  # the cluster stays on loopback
        assert s["peak_rss_mb"] > 0
    a, b = Dataset.open(tmp_path / "one"), Dataset.open(tmp_path / "all")
    assert a.event_ids() == b.event_ids() == ["OC2__f8", "OC2__f9"]
    for eid in a.event_ids():
        ea, eb = a.read_event(eid), b.read_event(eid)
        np.testing.assert_array_equal(ea.combos, eb.combos)
        np.testing.assert_array_equal(ea.ok, eb.ok)
        assert ea.ok.all()
        np.testing.assert_allclose(eb.S, ea.S, rtol=1e-9, atol=0)
        np.testing.assert_allclose(eb.y01, ea.y01, rtol=1e-9)
        np.testing.assert_allclose(eb.y02, ea.y02, rtol=1e-9, atol=1e-12)
    # resumed: nothing left to do
    s2 = generate(case, tmp_path / "all", ocs, faults, t_end=t_end, progress=False, engine=engine)
    assert s2["skipped"] == 2 and s2["written"] == 0
