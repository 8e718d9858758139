"""Project-only fixtures. The ROS ones (``ros``, ``ros_mt``, ``tac_graph``, the random
ROS_DOMAIN_ID and loopback discovery) come from the ``tac_tools`` pytest plugin
(src/tac_tools/pytest_plugin.py, installed with the package), the one users get."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]

# the batch engine compiles its step for large batches (minutes on 2 cores, once per machine):
# the tests step eagerly, in this process and the ones they start, except
# tests/unit/test_grid_batch.py::test_compiled_step_matches_eager, which compiles
os.environ.setdefault("TAC_BATCH_JIT", "eager")


@pytest.fixture
def repo() -> Path:
    return REPO
