"""E(t), S(tau), S_inf on analytic signals (paper eqs. 1-2)."""

from __future__ import annotations

import numpy as np
import pytest

from tac.energy import (
    W_S_60HZ,
    action,
    coi_speed,
    oscillation_energy,
    total_action,
    total_action_from_speeds,
    total_action_inf_exponential,
)


def _two_machine(t, a=1e-3, H=(2.0, 6.0), sigma=0.0, om=2 * np.pi * 0.7):
    H = np.asarray(H)
    x = a * np.exp(-sigma * t) * np.sin(om * t)
    # opposite swings weighted so that the COI stays at 1 pu
    w = np.stack([1 + x, 1 - H[0] / H[1] * x], axis=-1)
    return w, H, x


def test_coi_is_inertia_weighted_mean():
    w = np.array([[1.0, 1.1, 0.9]])
    H = np.array([1.0, 2.0, 1.0])
    assert coi_speed(w, H)[0] == pytest.approx((1.0 + 2.2 + 0.9) / 4)


def test_energy_of_antiphase_swing_matches_formula():
    t = np.linspace(0, 10, 20001)
    w, H, x = _two_machine(t)
    E = oscillation_energy(w, H)
    expected = W_S_60HZ * (H[0] * x**2 + H[1] * (H[0] / H[1] * x) ** 2)
    np.testing.assert_allclose(E, expected, rtol=1e-9, atol=1e-18)


def test_energy_ignores_common_mode_speed():
    t = np.linspace(0, 5, 501)
    w, H, _ = _two_machine(t)
    common = 0.01 * np.sin(0.3 * t)[:, None]
    np.testing.assert_allclose(oscillation_energy(w + common, H), oscillation_energy(w, H),
                               rtol=1e-9, atol=1e-15)


def test_total_action_of_damped_mode_matches_closed_form():
    sigma, om, a = 0.3, 2 * np.pi * 0.7, 1e-3
    t = np.linspace(0, 60, 600001)
    w, H, _ = _two_machine(t, a=a, sigma=sigma, om=om)
    k = W_S_60HZ * a**2 * (H[0] + H[0] ** 2 / H[1])
    # int_0^inf exp(-2 s t) sin^2(w t) dt = 1/(4 s) - s / (4 (s^2 + w^2))
    s_inf = k * (1 / (4 * sigma) - sigma / (4 * (sigma**2 + om**2)))
    assert total_action_from_speeds(t, w, H) == pytest.approx(s_inf, rel=1e-6)


def test_action_is_monotone_and_respects_t0():
    t = np.linspace(0, 10, 1001)
    E = np.ones_like(t)
    S = action(t, E, t0=2.05)
    assert np.all(np.diff(S) >= -1e-15)
    assert S[t <= 2.05].max() == 0.0
    assert S[-1] == pytest.approx(10 - 2.05)
    assert total_action(t, E, t0=2.05, t_end=5.0) == pytest.approx(5.0 - 2.05)


def test_batched_shapes():
    t = np.linspace(0, 1, 11)
    w = np.ones((4, 11, 3)) + 1e-3 * np.random.default_rng(0).standard_normal((4, 11, 3))
    H = np.array([1.0, 2.0, 3.0])
    assert oscillation_energy(w, H).shape == (4, 11)
    assert total_action_from_speeds(t, w, H).shape == (4,)


def test_tail_correction():
    assert total_action_inf_exponential(1.0, 0.2, 0.5) == pytest.approx(1.2)
    assert total_action_inf_exponential(1.0, 0.2, -0.1) == float("inf")
