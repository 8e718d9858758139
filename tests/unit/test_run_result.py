"""tac.runtime.run_result.RunResult: what grid_sim writes at its horizon reads back the same, and
a file that is not one is refused with its name and the reason."""

from __future__ import annotations

import json

import numpy as np
import pytest

from tac.errors import ArtifactError
from tac.runtime.run_result import CLEARED, QChange, RunEvent, RunResult


def _res() -> RunResult:
    return RunResult(case="kundur", S=0.0123, t0=2.05,
                     q_log=[QChange(2.3, "dc6", 1.0), QChange(2.3, "dc7", 0.0)],
                     events=[RunEvent(1, 0, 8, 2.0), RunEvent(1, CLEARED, 8, 2.05)],
                     real_time_factor=0.98, lockstep={"dropped": []},
                     t=np.linspace(0, 4, 5), E=np.arange(5.0))


def test_written_and_read_back(tmp_path):
    _res().write(tmp_path / "run")
    got = RunResult.read(tmp_path / "run", with_trace=True)
    want = _res()
    assert (got.case, got.S, got.t0, got.q_log, got.events, got.real_time_factor,
            got.failed, got.lockstep) == (want.case, want.S, want.t0, want.q_log, want.events,
                                          want.real_time_factor, "", want.lockstep)
    assert got.clearings() == [2.05]
    assert np.array_equal(got.t, want.t) and np.array_equal(got.E, want.E)


@pytest.mark.parametrize(("content", "why"), [
    ("{not json", "not a plant run result (JSONDecodeError"),
    (json.dumps({"case": "kundur", "S": 1.0}), "not a plant run result (KeyError"),
    (json.dumps({"case": "k", "S": "nan", "t0": 0, "q_log": [], "events": [],
                 "real_time_factor": 1.0}), "S is nan but the run did not fail"),
])
def test_a_bad_file_is_refused_with_its_name_and_reason(tmp_path, content, why):
    (tmp_path / "run.json").write_text(content)
    with pytest.raises(ArtifactError) as err:
        RunResult.read(tmp_path / "run")
    assert str(tmp_path / "run.json") in str(err.value) and why in str(err.value)


def test_a_missing_file_is_named(tmp_path):
    with pytest.raises(ArtifactError, match=r"run\.json: cannot read the plant's run result"):
        RunResult.read(tmp_path / "run")
