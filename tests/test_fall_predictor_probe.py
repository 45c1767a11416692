"""benchmarks/fall_predictor_probe.py: how its learned predictor fires, what it reads, and that it can learn."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "benchmarks"))
import fall_predictor_probe as probe  # noqa: E402


def test_fire_tick_waits_for_consecutive_ticks_above_the_threshold():
    prob = np.array([0.9, 0.1, 0.8, 0.95, 0.99, 0.2])
    assert probe.fire_tick(prob, 0.7, 1) == 0
    assert probe.fire_tick(prob, 0.7, 2) == 3  # 0.9 alone is interrupted; 0.8, 0.95 is the first pair
    assert probe.fire_tick(prob, 0.7, 4) is None


def test_stacked_puts_each_reading_beside_its_change_over_two_ticks():
    feats = np.arange(10.0).reshape(5, 2)  # ticks 0..4, two features
    x = probe.stacked(feats)
    assert x.shape == (5, 4)
    np.testing.assert_array_equal(x[:, :2], feats)
    np.testing.assert_array_equal(x[0, 2:], 0.0)  # the first two ticks compare with the first reading
    np.testing.assert_array_equal(x[1, 2:], feats[1] - feats[0])
    np.testing.assert_array_equal(x[2:, 2:], feats[2:] - feats[:-2])


def test_fit_separates_a_separable_set():
    rng = np.random.default_rng(0)
    x = rng.normal(size=(400, 3))
    y = (x[:, 0] - 0.5 * x[:, 2] > 0).astype(float)
    p = probe.logistic(x, probe.fit(x, y))
    assert ((p > 0.5) == (y > 0.5)).mean() > 0.95
