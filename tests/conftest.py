"""Project-only fixtures. The ROS ones (``ros``, ``ros_mt``, ``tac_graph``, the random
ROS_DOMAIN_ID and loopback discovery) come from the ``tac_ros`` pytest plugin
(src/tac_ros/pytest_plugin.py, installed with the package), the one users get."""

from __future__ import annotations

from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture
def repo() -> Path:
    return REPO
