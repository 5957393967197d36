"""The retry protocol at a meeting (sim.meeting) against the exact expected rounds."""

from __future__ import annotations

import numpy as np
import pytest

from rmipp.resilience.consensus import ByzantineAttacker, PaperAttacker, StubbornAttacker
from rmipp.resilience.probability import expected_rounds
from rmipp.resilience.robustness import is_rs_robust
from rmipp.sim.mission.meeting import capped_rounds, make_attacker, rounds_until_robust
from rmipp.sim.physics.comms import RadioModel


def no_walls(a, b):
    return np.zeros(len(a), dtype=int)


RADIO = RadioModel()
SQUARE = np.array([[0.0, 0.0], [10.0, 0.0], [0.0, 10.0], [10.0, 10.0], [5.0, 5.0]])


def test_mean_rounds_equal_the_exact_expectation():
    """Monte Carlo of the protocol = E[min(T, cap)] from the BDD, within 4 standard errors."""
    cap = 30
    p = RADIO.probability_matrix(SQUARE, no_walls)
    exact = expected_rounds(p, 2, 2, method="exact", max_rounds=cap)
    rng = np.random.default_rng(7)
    rounds = np.array([
        rounds_until_robust(RADIO, SQUARE, no_walls, rng, cap=cap, r=2, s=2).rounds
        for _ in range(3000)
    ])
    stderr = rounds.std(ddof=1) / np.sqrt(len(rounds))
    assert exact.value > 1.2  # the case is not trivial
    assert abs(rounds.mean() - exact.value) < 4 * stderr


def test_union_is_robust_exactly_when_the_protocol_stops_early():
    rng = np.random.default_rng(3)
    seen = []
    out = rounds_until_robust(
        RADIO, SQUARE, no_walls, rng, cap=30, r=2, s=2,
        on_round=lambda k, realised, union, robust: seen.append((k, union, robust)),
    )
    assert [k for k, _, _ in seen] == list(range(1, out.rounds + 1))
    assert out.robust == bool(is_rs_robust(out.union, 2, 2))
    assert all(not robust for _, _, robust in seen[:-1])
    assert np.array_equal(seen[-1][1], out.union)


def test_an_isolated_robot_exhausts_the_cap():
    far = SQUARE.copy()
    far[4] = [200.0, 200.0]  # no link reaches it
    out = rounds_until_robust(RADIO, far, no_walls, np.random.default_rng(0), cap=12, r=2, s=2)
    assert (out.rounds, out.robust) == (12, False)
    assert not out.union[:, 4].any()


def test_same_seed_same_rounds():
    a = rounds_until_robust(RADIO, SQUARE, no_walls, np.random.default_rng(5), cap=30, r=2, s=2)
    b = rounds_until_robust(RADIO, SQUARE, no_walls, np.random.default_rng(5), cap=30, r=2, s=2)
    assert a.rounds == b.rounds
    assert np.array_equal(a.union, b.union)


def test_make_attacker_builds_each_behaviour():
    estimate = np.array([2.0, 3.0])
    assert isinstance(make_attacker("paper", estimate), PaperAttacker)
    stubborn = make_attacker("stubborn", estimate, stubborn_value=(5.0, 6.0))
    assert isinstance(stubborn, StubbornAttacker)
    np.testing.assert_array_equal(stubborn.start(estimate), [5.0, 6.0])
    byz = make_attacker("byzantine", estimate, byzantine_factors=(0.5, 2.0))
    assert isinstance(byz, ByzantineAttacker)
    np.testing.assert_array_equal(byz.low, [1.0, 1.5])
    np.testing.assert_array_equal(byz.high, [4.0, 6.0])
    with pytest.raises(ValueError, match="attack behaviour must be paper, stubborn or byzantine"):
        make_attacker("sneaky", estimate)


def test_capped_rounds_counts_impossible_placements_at_the_cap():
    class Score:
        rounds = np.array([1.5, np.inf, 2.5])

    assert capped_rounds(Score(), 30.0) == pytest.approx((1.5 + 30.0 + 2.5) / 3)
