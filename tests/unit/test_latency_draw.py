"""`Latency.draw`: one latency or None (lost); the fixed, lossless kind draws nothing from the
generator (the impairment streams of the others stay as they were)."""

import numpy as np

from tac.latency import Latency


def test_a_fixed_lossless_latency_is_its_value_and_draws_nothing():
    rng = np.random.default_rng(3)
    lat = Latency(kind="fixed", value=0.02)
    assert [lat.draw(rng) for _ in range(3)] == [0.02] * 3
    assert rng.random() == np.random.default_rng(3).random()  # the generator is untouched


def test_draw_agrees_with_sample_and_loses_items():
    for lat in (Latency(kind="fixed", value=0.01, loss=0.5),
                Latency(kind="uniform", low=0.01, high=0.03, loss=0.2)):
        a, b = np.random.default_rng(7), np.random.default_rng(7)
        drawn = [lat.draw(a) for _ in range(200)]
        sampled = [lat.sample(b) for _ in range(200)]
        assert drawn == [None if s == np.inf else s for s in sampled]
        assert 0 < drawn.count(None) < 200
