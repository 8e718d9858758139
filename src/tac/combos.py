"""On/off combinations of n_c damping controllers: one convention for the whole project.

Row k of :func:`all_combos` is the binary code k with bit l = DC l (DC 0 is the least
significant bit); :func:`combo_codes` is its inverse.
"""

from __future__ import annotations

import numpy as np


def all_combos(n_c: int) -> np.ndarray:
    """All 2^n_c combinations as uint8 [2^n_c, n_c]; row k is the binary code k (bit l = DC l)."""
    k = np.arange(2**n_c, dtype=np.int64)
    return ((k[:, None] >> np.arange(n_c, dtype=np.int64)) & 1).astype(np.uint8)


def combo_codes(combos: np.ndarray) -> np.ndarray:
    """Integer code of each 0/1 row (bit l = DC l); [K, n_c] -> [K] int64."""
    combos = np.asarray(combos, dtype=np.int64)
    return (combos << np.arange(combos.shape[1], dtype=np.int64)).sum(axis=1)
