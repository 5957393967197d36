"""Tests of planning.information against independent oracles.

Oracles: Gaussian entropies from log-determinants (numpy.linalg.slogdet), the naive greedy loop
(direct solves per candidate), the chain rule of mutual information, and greedy vs lazy greedy
where the gains are exactly non-increasing.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from rmipp.planning.information import (
    Selection,
    greedy_mi,
    information_gains,
    lazy_greedy_mi,
    naive_greedy_mi,
)


def grid_points(side: int, spacing: float = 1.0) -> np.ndarray:
    xs = (np.arange(side) + 0.5) * spacing
    gx, gy = np.meshgrid(xs, xs, indexing="xy")
    return np.column_stack([gx.ravel(), gy.ravel()])


def se_covariance(points, signal, length, noise):
    d2 = ((points[:, None, :] - points[None, :, :]) ** 2).sum(-1)
    return signal**2 * np.exp(-d2 / (2 * length**2)) + noise**2 * np.eye(len(points))


def logdet(sigma, idx):
    if len(idx) == 0:
        return 0.0
    sign, value = np.linalg.slogdet(sigma[np.ix_(idx, idx)])
    assert sign > 0
    return value


def entropy_gain(sigma, y, sensed):
    """H(y | A) - H(y | V - A - y) from log-determinants: H(y|B) = H(y + B) - H(B)."""
    n = sigma.shape[0]
    a = sorted(set(int(i) for i in sensed))
    rest = [i for i in range(n) if i not in a and i != y]
    h_given_a = 0.5 * (logdet(sigma, [*a, y]) - logdet(sigma, a))
    h_given_rest = 0.5 * (logdet(sigma, [*rest, y]) - logdet(sigma, rest))
    return h_given_a - h_given_rest


def mutual_information(sigma, a):
    """MI(A) = H(V - A) - H(V - A | A) = 0.5 (log|S_AA| + log|S_BB| - log|S_VV|), B = V - A."""
    n = sigma.shape[0]
    a = sorted(set(int(i) for i in a))
    b = [i for i in range(n) if i not in a]
    return 0.5 * (logdet(sigma, a) + logdet(sigma, b) - logdet(sigma, list(range(n))))


GRID10 = grid_points(10)
SIGMA10 = se_covariance(GRID10, 1.5, 2.0, 0.1)

MASK_RIGHT = GRID10[:, 0] > 4.0
SETTINGS = [
    pytest.param(None, None, id="all"),
    pytest.param(MASK_RIGHT, None, id="mask"),
    pytest.param(np.arange(30, 70), None, id="index-candidates"),
    pytest.param(None, np.array([3, 3, 17, 55, 17]), id="sensed-with-duplicates"),
    pytest.param(MASK_RIGHT, np.array([1, 2, 2, 90, 95]), id="mask-and-sensed"),
]


# --------------------------------------------------------------------------- gains


@pytest.mark.parametrize(
    ("candidates", "sensed"),
    [
        pytest.param(None, None, id="all"),
        pytest.param(grid_points(6)[:, 0] > 2.5, None, id="mask"),
        pytest.param(np.array([3, 4, 5, 20, 20, 21]), None, id="index-candidates"),
        pytest.param(None, np.array([0, 7, 7, 30]), id="sensed-with-duplicates"),
        pytest.param(grid_points(6)[:, 1] < 3.0, np.array([1, 2, 2, 35]), id="mask-and-sensed"),
    ],
)
def test_information_gains_equal_entropy_oracle(candidates, sensed):
    sigma = se_covariance(grid_points(6), 1.2, 1.5, 0.2)
    gains = information_gains(sigma, candidates=candidates, sensed=sensed)
    assert gains.shape == (36,)
    cand = np.ones(36, bool) if candidates is None else np.zeros(36, bool)
    if candidates is not None:
        cand[candidates] = True
    sens = np.zeros(36, bool)
    if sensed is not None:
        sens[sensed] = True
    for y in range(36):
        if cand[y] and not sens[y]:
            expected = entropy_gain(sigma, y, np.flatnonzero(sens))
            assert gains[y] == pytest.approx(expected, abs=1e-9)
        else:
            assert gains[y] == -np.inf


def test_gains_are_half_log_variance_ratio_on_two_points():
    # Two locations with correlation rho: sigma^2(y | {}) = 1, sigma^2(y | other) = 1 - rho^2.
    rho = 0.6
    sigma = np.array([[1.0, rho], [rho, 1.0]])
    gains = information_gains(sigma)
    np.testing.assert_allclose(gains, 0.5 * math.log(1.0 / (1.0 - rho**2)), rtol=1e-12)
    # With the other point sensed, nothing is left unsensed: MI({0, 1}) = 0, so sensing y
    # loses the mutual information I(y; other) = -0.5 log(1 - rho^2).
    np.testing.assert_allclose(
        information_gains(sigma, sensed=[0]), [-np.inf, 0.5 * math.log(1.0 - rho**2)], rtol=1e-12
    )


# --------------------------------------------------------------------------- greedy vs naive


@pytest.mark.parametrize(("candidates", "sensed"), SETTINGS)
def test_greedy_matches_naive_oracle(candidates, sensed):
    fast = greedy_mi(SIGMA10, 8, candidates=candidates, sensed=sensed)
    naive = naive_greedy_mi(SIGMA10, 8, candidates=candidates, sensed=sensed)
    assert isinstance(fast, Selection)
    np.testing.assert_array_equal(fast.indices, naive.indices)
    np.testing.assert_allclose(fast.gains, naive.gains, rtol=0, atol=1e-9)
    if candidates is not None:
        allowed = np.zeros(100, bool)
        allowed[candidates] = True
        assert allowed[fast.indices].all()
    if sensed is not None:
        assert not np.isin(fast.indices, sensed).any()
    assert len(set(fast.indices.tolist())) == len(fast.indices)


@pytest.mark.parametrize(("candidates", "sensed"), SETTINGS)
def test_greedy_gains_obey_the_chain_rule(candidates, sensed):
    # sum of greedy gains = MI(A0 + picks) - MI(A0), independent of the update formulas.
    sel = greedy_mi(SIGMA10, 6, candidates=candidates, sensed=sensed)
    a0 = [] if sensed is None else list(sensed)
    total = mutual_information(SIGMA10, [*a0, *sel.indices]) - mutual_information(SIGMA10, a0)
    assert sel.gains.sum() == pytest.approx(total, abs=1e-8)


@pytest.mark.parametrize(("candidates", "sensed"), SETTINGS)
def test_single_pick_path_matches_multi_pick_path(candidates, sensed):
    # k = 1 forms only the diagonal of the precision matrix; k > 1 forms all of it.
    for method in (greedy_mi, lazy_greedy_mi):
        one = method(SIGMA10, 1, candidates=candidates, sensed=sensed)
        many = method(SIGMA10, 3, candidates=candidates, sensed=sensed)
        assert one.indices[0] == many.indices[0]
        assert one.gains[0] == pytest.approx(many.gains[0], abs=1e-10)


def test_first_pick_is_argmax_of_information_gains():
    gains = information_gains(SIGMA10, candidates=MASK_RIGHT, sensed=[5, 6])
    sel = greedy_mi(SIGMA10, 1, candidates=MASK_RIGHT, sensed=[5, 6])
    assert sel.gains[0] == pytest.approx(gains.max(), abs=1e-12)
    assert gains[sel.indices[0]] >= gains.max() - 1e-10


def test_ties_go_to_the_lowest_index():
    sigma = np.eye(5) * 2.0  # independent, identical locations: every gain ties at 0
    for method in (greedy_mi, lazy_greedy_mi, naive_greedy_mi):
        sel = method(sigma, 3)
        np.testing.assert_array_equal(sel.indices, [0, 1, 2])
        np.testing.assert_allclose(sel.gains, 0.0, atol=1e-12)


def test_selection_stops_when_candidates_run_out():
    for method in (greedy_mi, lazy_greedy_mi, naive_greedy_mi):
        sel = method(SIGMA10, 10, candidates=[4, 5, 6, 7], sensed=[5])
        assert sorted(sel.indices.tolist()) == [4, 6, 7]
        empty = method(SIGMA10, 0)
        assert empty.indices.shape == (0,)
        assert empty.gains.shape == (0,)


def test_ill_conditioned_covariance_agrees_with_naive():
    # Nearly noise-free kernel (condition number ~1e8): the rank-one updates stay accurate.
    sigma = se_covariance(grid_points(6), 1.0, 2.0, 1e-4)
    assert np.linalg.cond(sigma) > 1e7
    fast = greedy_mi(sigma, 6)
    naive = naive_greedy_mi(sigma, 6)
    np.testing.assert_array_equal(fast.indices, naive.indices)
    np.testing.assert_allclose(fast.gains, naive.gains, atol=1e-8)


def test_singular_covariance_is_jittered_not_fatal():
    # Noise-free kernel with duplicated locations is singular: a jitter makes it usable. The
    # gains of such a matrix are dominated by the jitter, so only sanity is checked here.
    points = np.vstack([grid_points(5), grid_points(5)[:5]])
    sigma = se_covariance(points, 1.0, 1.5, 0.0)
    for method in (greedy_mi, lazy_greedy_mi, naive_greedy_mi):
        sel = method(sigma, 5)
        assert np.all(np.isfinite(sel.gains))
        assert len(set(sel.indices.tolist())) == 5
    assert np.isfinite(information_gains(sigma)).all()


# --------------------------------------------------------------------------- monotonicity, lazy


def every_gain_non_increasing(sigma, picks, candidates=None, sensed=None):
    """Whether each candidate's gain is non-increasing along the pick sequence."""
    base = [] if sensed is None else list(sensed)
    prev = information_gains(sigma, candidates=candidates, sensed=base)
    for i in range(1, len(picks)):
        cur = information_gains(sigma, candidates=candidates, sensed=[*base, *picks[:i]])
        live = np.isfinite(cur)
        if np.any(cur[live] > prev[live] + 1e-12):
            return False
        prev = cur
    return True


# Setting: an 8 x 8 grid of unit cells, SE kernel, signal 0.5-3, length 0.5-3 cells, noise
# 0.05-0.5, 12 picks, a random candidate half-plane. On these grids the greedy gains were
# measured to be non-increasing (MI is not submodular in general: Krause et al. 2008, sec. 4).
monotone_settings = settings(max_examples=30, deadline=None)


@monotone_settings
@given(
    signal=st.floats(0.5, 3.0),
    length=st.floats(0.5, 3.0),
    noise=st.floats(0.05, 0.5),
    cut=st.integers(0, 5),
)
def test_greedy_gains_are_non_increasing_on_grids(signal, length, noise, cut):
    points = grid_points(8)
    sigma = se_covariance(points, signal, length, noise)
    sel = greedy_mi(sigma, 12, candidates=points[:, 0] > cut)
    assert np.all(np.diff(sel.gains) <= 1e-12)


@monotone_settings
@given(
    seed=st.integers(0, 2**32 - 1),
    length=st.floats(0.5, 3.0),
    noise=st.floats(0.05, 0.5),
)
def test_lazy_equals_greedy_when_gains_are_non_increasing(seed, length, noise):
    rng = np.random.default_rng(seed)
    points = grid_points(8) + rng.uniform(-0.3, 0.3, size=(64, 2))  # break grid symmetries
    sigma = se_covariance(points, 1.0, length, noise)
    candidates = rng.random(64) < 0.6
    sensed = rng.choice(64, size=4)
    sel = greedy_mi(sigma, 10, candidates=candidates, sensed=sensed)
    assume(every_gain_non_increasing(sigma, list(sel.indices), candidates, sensed))
    lazy = lazy_greedy_mi(sigma, 10, candidates=candidates, sensed=sensed)
    np.testing.assert_array_equal(lazy.indices, sel.indices)
    np.testing.assert_allclose(lazy.gains, sel.gains, atol=1e-12)


@pytest.mark.parametrize(("candidates", "sensed"), SETTINGS)
def test_lazy_equals_greedy_on_the_test_grid(candidates, sensed):
    sel = greedy_mi(SIGMA10, 8, candidates=candidates, sensed=sensed)
    assert every_gain_non_increasing(SIGMA10, list(sel.indices), candidates, sensed)
    lazy = lazy_greedy_mi(SIGMA10, 8, candidates=candidates, sensed=sensed)
    np.testing.assert_array_equal(lazy.indices, sel.indices)
    np.testing.assert_allclose(lazy.gains, sel.gains, atol=1e-12)


# --------------------------------------------------------------------------- validation


@pytest.mark.parametrize("method", [greedy_mi, lazy_greedy_mi, naive_greedy_mi])
def test_bad_inputs_raise(method):
    with pytest.raises(ValueError, match=r"shape \(3, 2\).*square"):
        method(np.zeros((3, 2)), 1)
    with pytest.raises(ValueError, match="not symmetric"):
        method(np.array([[1.0, 0.5], [0.0, 1.0]]), 1)
    with pytest.raises(ValueError, match="NaN or infinite"):
        method(np.array([[1.0, math.nan], [math.nan, 1.0]]), 1)
    with pytest.raises(ValueError, match="k=-1"):
        method(np.eye(3), -1)
    with pytest.raises(ValueError, match="candidates index 7 out of range"):
        method(np.eye(3), 1, candidates=[0, 7])
    with pytest.raises(ValueError, match="sensed index 3 out of range"):
        method(np.eye(3), 1, sensed=[3])  # the first index past the end
    with pytest.raises(ValueError, match=r"sensed mask of shape \(2,\).*\(3,\)"):
        method(np.eye(3), 1, sensed=np.array([True, False]))
    with pytest.raises(ValueError, match="not positive definite"):
        method(np.array([[1.0, 2.0], [2.0, 1.0]]), 1)


def test_information_gains_validates():
    with pytest.raises(ValueError, match="integer indices"):
        information_gains(np.eye(3), sensed=[0.5])


def test_rounding_asymmetry_is_symmetrised_not_fatal():
    """A covariance asymmetric at rounding level is treated as its symmetric part."""
    sym = SIGMA10.copy()
    skew = np.triu(np.full_like(sym, 1e-13), 1)
    assert np.max(np.abs((sym + skew) - (sym + skew).T)) > 0
    np.testing.assert_allclose(information_gains(sym + skew, sensed=[2, 5]),
                               information_gains(sym + 0.5 * (skew + skew.T), sensed=[2, 5]),
                               rtol=1e-9, atol=1e-12)


def test_unchecked_gains_equal_checked_gains_on_a_kernel_the_code_built():
    """check=False skips the finiteness and symmetry passes only: on an SE kernel (exactly
    symmetric, as the mission builds it) the gains are the same to the bit."""
    from rmipp.planning.gp import se_kernel

    pts = grid_points(12)
    cov = se_kernel(pts, None, 1.2, 2.5)
    cov[np.diag_indices_from(cov)] += 0.01
    assert np.array_equal(cov, cov.T)
    rng = np.random.default_rng(0)
    for _ in range(3):
        sensed = rng.choice(len(pts), 20, replace=False)
        cand = rng.random(len(pts)) < 0.4
        checked = information_gains(cov, candidates=cand, sensed=sensed)
        unchecked = information_gains(cov, candidates=cand, sensed=sensed, check=False)
        np.testing.assert_array_equal(checked, unchecked)


def test_the_checks_still_refuse_bad_user_input():
    bad = SIGMA10.copy()
    bad[0, 1] += 1e-3
    with pytest.raises(ValueError, match="not symmetric"):
        information_gains(bad)
    bad = SIGMA10.copy()
    bad[3, 3] = math.nan
    with pytest.raises(ValueError, match="NaN or infinite"):
        information_gains(bad)
    with pytest.raises(ValueError, match=r"expected a square \(N, N\) matrix"):
        information_gains(np.ones((3, 4)), check=False)
