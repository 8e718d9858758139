"""The surrogate's input features as the engines measure them (Algorithm 1 and the online path).

y01: the pre-fault tie-line flows (MW, in ``case.tie_lines`` order); y02: the generator-bus
frequencies minus the reference bus's (Hz, in ``case.gen_buses`` order), read at the clearing
instant just before the breaker opens, ``t_clear - CLEAR_EPS``.
"""

from __future__ import annotations

import numpy as np

from tac.grid.engine import Engine, Measurements

CLEAR_EPS = 1e-4


def pre_fault_features(case, eng: Engine) -> np.ndarray:
    m = eng.measure()
    return np.array([m.line_p_mw[tl] for tl in case.tie_lines], float)


def clearing_features(case, m: Measurements) -> np.ndarray:
    ref = m.bus_freq_hz[case.reference_bus]
    return np.array([m.bus_freq_hz[b] - ref for b in case.gen_buses], float)
