"""Per-channel quality flags of a supervisor frame (same values as tac_msgs/PmuFrame QUALITY_*)."""

from __future__ import annotations

from enum import IntEnum

__all__ = [
    "Quality",
    "QUALITY_OK",
    "QUALITY_LATE_ACCEPTED",
    "QUALITY_REPAIRED_STATISTICAL",
    "QUALITY_REPAIRED_MINIMAL_ERROR",
    "QUALITY_REPAIRED_DNN",
    "QUALITY_MISSING",
]


class Quality(IntEnum):
    OK = 0  # measured, arrived before the frame's deadline
    LATE_ACCEPTED = 1  # measured, arrived after T + lag but before the frame went out
    REPAIRED_STATISTICAL = 2
    REPAIRED_MINIMAL_ERROR = 3
    REPAIRED_DNN = 4
    MISSING = 255  # no value (NaN): nothing to repair from yet


QUALITY_OK = int(Quality.OK)
QUALITY_LATE_ACCEPTED = int(Quality.LATE_ACCEPTED)
QUALITY_REPAIRED_STATISTICAL = int(Quality.REPAIRED_STATISTICAL)
QUALITY_REPAIRED_MINIMAL_ERROR = int(Quality.REPAIRED_MINIMAL_ERROR)
QUALITY_REPAIRED_DNN = int(Quality.REPAIRED_DNN)
QUALITY_MISSING = int(Quality.MISSING)
