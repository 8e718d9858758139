"""`tac bench graph`'s supervisor rate: samples received between the supervisor's first and
last /diagnostics report of the run, per PMU per sim second."""

import math

import pytest

from tac_tools.bench_graph import supervisor_fps


def test_the_rate_is_taken_between_the_first_and_last_report_of_the_run():
    # 55 PMUs at 60 fps from t=1 s to t=20 s; a report before the run (t=0.5) is left out
    reports = [(0.5, 10), *((float(t), 55 * 60 * t) for t in range(1, 21))]
    assert math.isclose(supervisor_fps(reports, 55, t_start=1.0), 60.0)
    # a supervisor that lost two thirds of the samples reads 20 fps, whatever its start count
    lossy = [(float(t), 5000 + 55 * 20 * t) for t in range(1, 21)]
    assert math.isclose(supervisor_fps(lossy, 55, t_start=0.0), 20.0)


def test_fewer_than_two_reports_give_nan():
    assert math.isnan(supervisor_fps([], 55, 0.0))
    assert math.isnan(supervisor_fps([(3.0, 100)], 55, 0.0))
    assert math.isnan(supervisor_fps([(3.0, 100), (4.0, 200)], 0, 0.0))


def test_cpu_per_node_is_read_from_proc_and_agents_are_summed():
    import subprocess
    import sys
    import time
    from types import SimpleNamespace

    from tac_tools.bench_graph import cpu_cores, cpu_line, node_cpu

    busy = subprocess.Popen([sys.executable, "-c", "while True: pass"])
    idle = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])
    try:
        group = SimpleNamespace(runs=[SimpleNamespace(popen=busy, node=SimpleNamespace(label="busy")),
                                      SimpleNamespace(popen=idle, node=SimpleNamespace(label="idle"))])
        time.sleep(1.0)  # both past Python's start-up (whose CPU would count as the idle one's)
        start = (time.perf_counter(), node_cpu(group))
        # at least 1 s, and until the busy one has used 0.2 s of CPU: a loaded (or throttled)
        # machine gives it less than a core, and the figure must still be its share
        end = time.monotonic() + 30.0
        time.sleep(1.0)
        while node_cpu(group)["busy"] - start[1]["busy"] < 0.2 and time.monotonic() < end:
            time.sleep(0.1)
        wall = time.perf_counter() - start[0]
        used = node_cpu(group)
        cores = cpu_cores(start, used)
    finally:
        busy.kill(), idle.kill(), busy.wait(), idle.wait()
    busy_s = used["busy"] - start[1]["busy"]
    assert busy_s >= 0.2, used
    assert cores["busy"] == pytest.approx(busy_s / wall, rel=0.2), cores
    assert cores["idle"] < 0.02 + cores["busy"] / 10, cores
    line = cpu_line({"grid_sim": 0.57, "supervisor": 0.14, "ibr_agent_dc6": 0.05,
                     "ibr_agent_dc7": 0.04})
    assert line == "grid_sim 0.57, supervisor 0.14, 2 agents 0.09; 0.80 in all"
