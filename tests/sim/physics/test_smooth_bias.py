"""SmoothBiasInjection (sim.physics.field): the shared GP-shaped bias of colluding attackers;
its covariance against the SE kernel by Monte Carlo, its constant part, bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rmipp.sim.physics.field import FalseDataInjection, SmoothBiasInjection


def test_deterministic_by_seed_and_the_same_for_every_attacker_that_shares_it():
    a = SmoothBiasInjection(0.0, 0.0, 0.5, 2.0, seed=3)
    b = SmoothBiasInjection(0.0, 0.0, 0.5, 2.0, seed=3)
    pts = np.random.default_rng(0).uniform(0, 25, (40, 2))
    np.testing.assert_array_equal(a.offsets(pts), b.offsets(pts))
    # one instance, two attackers at the same place: the same offset, no per-reading draw
    np.testing.assert_array_equal(a.corrupt(np.zeros(40), pts), a.corrupt(np.zeros(40), pts))
    assert not np.array_equal(a.offsets(pts), SmoothBiasInjection(0, 0, 0.5, 2.0, seed=4)
                              .offsets(pts))


def test_covariance_is_the_se_kernel():
    # Monte Carlo over 4000 bias draws at distances 0, l, 2l: E[g(x) g(y)] = s^2 exp(-d^2/2l^2);
    # the standard error of each estimate is below 0.03 s^2 (4 sigma tolerance below)
    s, length = 0.8, 2.0
    x = np.array([[5.0, 5.0], [5.0, 5.0], [5.0 + length, 5.0], [5.0, 5.0 + 2 * length]])
    draws = np.array([SmoothBiasInjection(0, 0, s, length, seed=k, n_features=500).offsets(x)
                      for k in range(4000)])
    for j, d in ((1, 0.0), (2, length), (3, 2 * length)):
        want = s**2 * math.exp(-d * d / (2 * length**2))
        assert np.mean(draws[:, 0] * draws[:, j]) == pytest.approx(want, abs=4 * 0.03 * s**2)
    assert abs(draws.mean()) < 0.05


def test_the_constant_part_is_drawn_once_from_the_range():
    offsets = [SmoothBiasInjection(1.0, 3.0, 0.1, 1.0, seed=k, n_features=50).offset
               for k in range(400)]
    assert min(offsets) >= 1.0
    assert max(offsets) <= 3.0
    assert np.mean(offsets) == pytest.approx(2.0, abs=0.1)  # U(1, 3): sd/sqrt(400) = 0.03
    fixed = SmoothBiasInjection(0.5, 0.5, 0.1, 1.0, seed=0)
    assert fixed.offset == 0.5
    pts = np.array([[1.0, 2.0], [3.0, 4.0]])
    np.testing.assert_allclose(fixed.corrupt([1.0, 1.0], pts) - 1.0, fixed.offsets(pts))


def test_the_uniform_injection_ignores_positions():
    a = FalseDataInjection(2.0, 4.0, seed=1).corrupt(np.zeros(5))
    b = FalseDataInjection(2.0, 4.0, seed=1).corrupt(np.zeros(5), np.ones((5, 2)))
    np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: SmoothBiasInjection(2.0, 1.0, 1.0, 1.0, seed=0), "low <= high"),
        (lambda: SmoothBiasInjection(0.0, 1.0, 0.0, 1.0, seed=0), "signal must be a positive"),
        (lambda: SmoothBiasInjection(0.0, 1.0, 1.0, -1.0, seed=0), "length must be a positive"),
        (lambda: SmoothBiasInjection(0, 0, 1, 1, seed=0).corrupt([1.0]), "needs the positions"),
        (lambda: SmoothBiasInjection(0, 0, 1, 1, seed=0).corrupt([1.0, 2.0], [[0.0, 0.0]]),
         "do not match"),
    ],
)
def test_bad_input_is_refused(call, match):
    with pytest.raises(ValueError, match=match):
        call()
