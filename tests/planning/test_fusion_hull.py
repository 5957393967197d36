"""Do no harm (planning.fusion.hull): the trimmed hull against a brute-force definition, and the
theorem of docs/fusion.md as a property: whatever at most b attackers send, the fused value lies
between the honest maps at every cell."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rmipp.planning.fusion import clip_to_hull, trimmed_hull


def _brute(values: np.ndarray, b: int) -> tuple[float, float]:
    """U: the largest candidate with at least b + 1 values >= it; L: the smallest candidate
    with at least b + 1 values <= it (the order statistics, by counting)."""
    upper = max(u for u in values if np.sum(values >= u) >= b + 1)
    lower = min(u for u in values if np.sum(values <= u) >= b + 1)
    return min(lower, upper), max(lower, upper)


@settings(max_examples=200, deadline=None)
@given(st.integers(0, 3), st.integers(0, 4), st.integers(0, 2**16))
def test_trimmed_hull_is_the_order_statistics(b, extra, seed):
    rng = np.random.default_rng(seed)
    n = 2 * b + 1 + extra
    values = rng.standard_normal((n, 6))
    values[rng.random((n, 6)) < 0.3] = 0.0  # ties, as uninformed peers give
    lo, hi = trimmed_hull(values[0], values[1:], b)
    for c in range(6):
        assert (lo[c], hi[c]) == pytest.approx(_brute(values[:, c], b))


@settings(max_examples=300, deadline=None)
@given(st.integers(1, 3), st.integers(0, 3), st.integers(0, 2**16), st.floats(0.1, 100.0),
       st.sampled_from(["high", "low", "split", "random", "honest-copy"]))
def test_fused_values_stay_between_the_honest_maps(b, extra, seed, size, style):
    """The theorem: own map and n - 1 peers, b of them attackers sending anything (a chosen
    style of the worst kind, scaled by ``size``), any proposal: the clipped value at every cell
    lies in [min, max] of the honest maps (own map included)."""
    rng = np.random.default_rng(seed)
    n = 2 * b + 1 + extra
    cells = 8
    honest = rng.standard_normal((n - b, cells))  # row 0 is the robot's own map
    if style == "high":
        lies = np.full((b, cells), size)
    elif style == "low":
        lies = np.full((b, cells), -size)
    elif style == "split":
        lies = np.where(np.arange(b)[:, None] % 2 == 0, size, -size) * np.ones((b, cells))
    elif style == "honest-copy":
        lies = honest[rng.integers(0, n - b, b)] + size * 1e-3
    else:
        lies = size * rng.standard_normal((b, cells))
    peers = np.vstack([honest[1:], lies])[rng.permutation(n - 1)]
    proposal = size * rng.standard_normal(cells)  # the attackers may have shaped it too
    mean, var, clipped = clip_to_hull(proposal, np.ones(cells), honest[0], peers, b)
    assert np.all(mean >= honest.min(axis=0) - 1e-12)
    assert np.all(mean <= honest.max(axis=0) + 1e-12)
    np.testing.assert_allclose(var, 1.0 + (mean - proposal) ** 2)
    np.testing.assert_array_equal(clipped, mean != proposal)


def test_a_value_only_one_source_supports_is_trimmed_and_two_keep_it():
    """At a cell only one peer informs (value 2, the others predict 0), b = 1 trims it; when a
    second peer agrees (redundancy), the value survives the clip."""
    own = np.zeros(1)
    alone = np.array([[2.0], [0.0], [0.0]])
    mean, _, _ = clip_to_hull(np.array([2.0]), np.ones(1), own, alone, 1)
    assert mean[0] == 0.0
    pair = np.array([[2.0], [1.9], [0.0]])
    mean, _, _ = clip_to_hull(np.array([1.95]), np.ones(1), own, pair, 1)
    assert mean[0] == pytest.approx(1.9)


def test_budget_zero_returns_the_proposal_and_bad_budgets_raise():
    prop = np.array([1.0, -2.0])
    mean, var, clipped = clip_to_hull(prop, np.array([0.1, 0.2]), np.zeros(2),
                                      np.zeros((1, 2)), 0)
    np.testing.assert_array_equal(mean, prop)
    np.testing.assert_array_equal(var, [0.1, 0.2])
    assert not clipped.any()
    with pytest.raises(ValueError, match="budget"):
        trimmed_hull(np.zeros(2), np.zeros((1, 2)), -1)
    with pytest.raises(ValueError, match="outvote"):
        trimmed_hull(np.zeros(2), np.zeros((3, 2)), 2)
