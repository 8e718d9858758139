"""`tac data generate` (Algorithm 1) on Kundur with a short horizon: written, resumable, failures
recorded with their reason."""

from __future__ import annotations

import numpy as np
import pytest

from tac.data.dataset import Dataset
from tac.data.generate import generate
from tac.grid import OperatingCondition, load_case

pytestmark = [pytest.mark.andes, pytest.mark.slow]


def test_generate_resume_and_failures(tmp_path):
    case = load_case("kundur")
    ocs = [case.oc("OC2"), OperatingCondition("bad", load_scale=1.6, wind_scale=0.0)]
    out = tmp_path / "ds"
    s1 = generate(case, out, ocs, [8], t_end=4.0, progress=False)
    assert (s1["written"], s1["failed"], s1["sims"]) == (1, 1, 8)
    ds = Dataset.open(out)
    assert ds.meta.case_hash == case.hash and ds.meta.dc_ids == case.dc_ids
    ev = ds.read_event("OC2__f8")
    assert ev.ok.all() and np.all(ev.S > 0) and ev.combos.shape == (8, 3)
    assert ev.oc["name"] == "OC2" and "thermal_scale" in ev.oc
    assert ds.meta.features == "pmu-window/1" and ev.extra["y02_angles"].shape[1] == 5
    (f,) = ds.failures()
    assert f["event_id"] == "bad__f8" and "infeasible" in f["reason"]
    s2 = generate(case, out, ocs, [8], t_end=4.0, progress=False)
    assert s2["skipped"] == 2 and s2["written"] == 0
