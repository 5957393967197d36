"""Tests of resilience.probability: exact vs brute force, Monte Carlo vs exact, derivatives."""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rmipp.resilience.probability import (
    DEFAULT_MAX_UNCERTAIN,
    RobustnessDiagram,
    diagram_for,
    expected_rounds,
    link_sensitivity,
    probability_rs_robust,
)
from tests.resilience import brute_force as bf

GRAPHS4 = bf.all_digraphs(4)


def _random_p(n: int, seed: int, fixed: float = 0.0) -> np.ndarray:
    """Heterogeneous probabilities; a fraction ``fixed`` of the entries set exactly to 0 or 1."""
    rng = np.random.default_rng(seed)
    P = rng.uniform(0.05, 0.95, size=(n, n))
    mask = rng.random((n, n)) < fixed
    P[mask] = rng.random(mask.sum()) < 0.7
    np.fill_diagonal(P, 0.0)
    return P


@functools.cache
def _robust_graphs4(r: int, s: int) -> np.ndarray:
    return GRAPHS4[[bf.rs_robust(g, r, s) for g in GRAPHS4]]


def _brute_force_probability(P: np.ndarray, r: int, s: int) -> float:
    """Sum of the probabilities of the robust graphs among all 4096 digraphs on 4 nodes."""
    robust = _robust_graphs4(r, s)
    off = ~np.eye(4, dtype=bool)
    return float(np.prod(np.where(robust, P, 1.0 - P)[:, off], axis=1).sum())


def test_graph_probability_helpers_agree() -> None:
    P = _random_p(4, 0, fixed=0.2)
    robust = _robust_graphs4(2, 2)
    assert sum(bf.graph_probability(g, P) for g in robust) == pytest.approx(
        _brute_force_probability(P, 2, 2), abs=1e-12
    )
    assert sum(bf.graph_probability(g, P) for g in GRAPHS4) == pytest.approx(1.0, abs=1e-12)


@pytest.mark.parametrize(
    ("r", "s", "fixed", "seed"), [(1, 1, 0.0, 1), (2, 2, 0.0, 2), (1, 3, 0.3, 3), (2, 1, 0.4, 4)]
)
def test_exact_equals_brute_force_sum_n4(r: int, s: int, fixed: float, seed: int) -> None:
    P = _random_p(4, seed, fixed)
    expected = _brute_force_probability(P, r, s)
    result = probability_rs_robust(P, r, s, method="exact")
    assert result.method == "exact"
    assert result.stderr == 0.0
    assert result.value == pytest.approx(expected, abs=1e-12)


@pytest.mark.parametrize(("n", "r", "s"), [(4, 2, 2), (5, 2, 2), (5, 1, 3), (5, 3, 3)])
def test_autoref_equals_cudd(n: int, r: int, s: int) -> None:
    P = _random_p(n, 10 + n, fixed=0.2)
    pattern = np.where((P == 0) | (P == 1), P, -1).astype(np.int8)
    cudd = RobustnessDiagram(n, r, s, pattern, backend="cudd")
    auto = RobustnessDiagram(n, r, s, pattern, backend="autoref")
    assert cudd.backend == "cudd"
    assert auto.backend == "autoref"
    assert cudd.probability(P) == pytest.approx(auto.probability(P), abs=1e-12)
    np.testing.assert_allclose(cudd.gradient(P), auto.gradient(P), atol=1e-12)


@pytest.mark.parametrize(("n", "r", "s", "fixed"), [(5, 2, 2, 0.0), (6, 2, 2, 0.5), (6, 3, 3, 0.0)])
def test_monte_carlo_agrees_with_exact(n: int, r: int, s: int, fixed: float) -> None:
    P = _random_p(n, 20 + n, fixed)
    P = np.where((P > 0) & (P < 1), 0.5 + 0.5 * P, P)  # keep P_r away from 0
    exact = probability_rs_robust(P, r, s, method="exact").value
    mc = probability_rs_robust(P, r, s, method="monte_carlo", samples=40_000, seed=5)
    assert mc.method == "monte_carlo"
    assert mc.samples == 40_000
    assert mc.stderr == pytest.approx(math.sqrt(mc.value * (1 - mc.value) / 40_000))
    assert abs(mc.value - exact) < 4 * mc.stderr


def test_monte_carlo_is_seeded() -> None:
    P = _random_p(5, 1)
    a = probability_rs_robust(P, 2, 2, method="monte_carlo", samples=5000, seed=9)
    b = probability_rs_robust(P, 2, 2, method="monte_carlo", samples=5000, seed=9)
    c = probability_rs_robust(P, 2, 2, method="monte_carlo", samples=5000, seed=10)
    assert a == b
    assert a.value != c.value


def test_auto_method_choice() -> None:
    small = probability_rs_robust(_random_p(5, 2), 2, 2)
    assert small.method == "exact"
    assert small.node_count > 0
    big = _random_p(7, 3)
    assert np.count_nonzero(big) - 0 > DEFAULT_MAX_UNCERTAIN
    assert probability_rs_robust(big, 3, 3, samples=2000, seed=1).method == "monte_carlo"
    tiny_budget = probability_rs_robust(_random_p(5, 4), 2, 2, samples=2000, seed=1, node_budget=10)
    assert tiny_budget.method == "monte_carlo"


def test_diagram_reuse_and_stacks() -> None:
    P = _random_p(5, 6, fixed=0.3)
    d = diagram_for(P, 2, 2)
    uncertain = (P > 0) & (P < 1)
    assert diagram_for(np.where(uncertain, 0.9 * P + 0.05, P), 2, 2) is d  # same pattern
    stack = np.stack([P, np.where((P > 0) & (P < 1), 0.9, P)])
    values = d.probability(stack)
    assert values.shape == (2,)
    assert values[0] == pytest.approx(d.probability(stack[0]), abs=1e-15)
    assert values[1] == pytest.approx(d.probability(stack[1]), abs=1e-15)


def test_constant_diagrams() -> None:
    full = np.ones((4, 4))
    assert probability_rs_robust(full, 2, 4, method="exact").value == 1.0
    assert probability_rs_robust(np.zeros((4, 4)), 1, 1, method="exact").value == 0.0
    assert diagram_for(full, 2, 2).node_count == 0


@settings(max_examples=25, deadline=None)
@given(
    seed=st.integers(0, 10_000),
    u=st.integers(0, 3),
    v=st.integers(0, 3),
    rs=st.sampled_from([(1, 1), (1, 2), (2, 2), (2, 1)]),
    bump=st.floats(0.0, 1.0),
)
def test_probability_non_decreasing_in_each_link(seed, u, v, rs, bump) -> None:
    if u == v:
        return
    P = _random_p(4, seed, fixed=0.3)
    Q = P.copy()
    Q[u, v] = P[u, v] + bump * (1.0 - P[u, v])
    r, s = rs
    assert (
        probability_rs_robust(Q, r, s, method="exact").value
        >= probability_rs_robust(P, r, s, method="exact").value - 1e-12
    )


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10_000), data=st.data())
def test_probability_relabelling_invariant(seed, data) -> None:
    P = _random_p(5, seed, fixed=0.3)
    perm = np.array(data.draw(st.permutations(range(5))))
    a = probability_rs_robust(P, 2, 2, method="exact").value
    b = probability_rs_robust(P[np.ix_(perm, perm)], 2, 2, method="exact").value
    assert a == pytest.approx(b, abs=1e-12)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10_000), rs=st.sampled_from([(1, 1), (2, 2), (2, 3), (3, 3)]))
def test_probability_monotone_in_r_and_s(seed, rs) -> None:
    P = _random_p(5, seed, fixed=0.2)
    r, s = rs
    p = probability_rs_robust(P, r, s, method="exact").value
    if s > 1:
        assert probability_rs_robust(P, r, s - 1, method="exact").value >= p - 1e-12
    if r > 1:
        assert probability_rs_robust(P, r - 1, s, method="exact").value >= p - 1e-12


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 10_000), rs=st.sampled_from([(1, 1), (2, 2), (2, 3)]))
def test_expected_rounds_at_least_one_plus_failure(seed, rs) -> None:
    P = _random_p(5, seed, fixed=0.2)
    r, s = rs
    rounds = expected_rounds(P, r, s, method="exact")
    p = probability_rs_robust(P, r, s, method="exact").value
    assert rounds.value >= 1.0 + (1.0 - p) - 1e-12


def test_expected_rounds_matches_brute_force_series() -> None:
    P = _random_p(4, 31, fixed=0.2)
    rounds = expected_rounds(P, 2, 2, method="exact", tol=1e-9)
    assert not rounds.truncated
    assert rounds.possible
    series, k = 1.0, 1
    while True:  # E[T] = sum_k Pr[union of k rounds not robust], brute force per k
        term = 1.0 - _brute_force_probability(1.0 - (1.0 - P) ** k, 2, 2)
        if term < 1e-7:
            break
        series += term
        k += 1
    assert rounds.value == pytest.approx(series, abs=1e-5)


@pytest.mark.parametrize(("n", "r", "s"), [(5, 2, 2), (6, 3, 3)])
def test_expected_rounds_exact_vs_simulation(n: int, r: int, s: int) -> None:
    P = _random_p(n, 40 + n, fixed=0.2) * 0.8
    exact = expected_rounds(P, r, s, method="exact")
    sim = expected_rounds(P, r, s, method="monte_carlo", samples=4000, seed=3)
    assert sim.method == "monte_carlo"
    assert exact.method == "exact"
    assert exact.stderr == 0.0
    assert not sim.truncated
    assert abs(sim.value - exact.value) < 4 * sim.stderr


def test_expected_rounds_cap_and_impossible() -> None:
    P = _random_p(5, 50)
    P = np.where((P > 0) & (P < 1), 0.5 + 0.5 * P, P)
    capped = expected_rounds(P, 2, 2, method="exact", max_rounds=2)
    assert capped.truncated
    assert capped.max_rounds == 2
    p1 = probability_rs_robust(P, 2, 2, method="exact").value
    p2 = probability_rs_robust(1 - (1 - P) ** 2, 2, 2, method="exact").value
    assert 0.05 < p1 < 0.95
    assert capped.value == pytest.approx(1.0 + (1.0 - p1), abs=1e-12)
    assert capped.tail == pytest.approx(1.0 - p2, abs=1e-12)
    sim = expected_rounds(P, 2, 2, method="monte_carlo", max_rounds=2, samples=3000, seed=1)
    assert sim.truncated
    assert abs(sim.value - capped.value) < 4 * sim.stderr
    assert abs(sim.tail - capped.tail) < 4 * math.sqrt(capped.tail * (1 - capped.tail) / 3000)
    # A robot that can never talk nor listen: no number of rounds makes the union robust.
    Q = _random_p(5, 51)
    Q[:, 0] = Q[0, :] = 0.0
    never = expected_rounds(Q, 1, 1)
    assert never.value == math.inf
    assert not never.possible
    assert expected_rounds(np.ones((4, 4)), 2, 2).value == 1.0


@pytest.mark.parametrize(("n", "r", "s", "fixed"), [(4, 2, 2, 0.3), (5, 2, 2, 0.3), (5, 1, 2, 0.0)])
def test_link_sensitivity_equals_finite_differences(n, r, s, fixed) -> None:
    P = _random_p(n, 60 + n, fixed)
    grad = link_sensitivity(P, r, s)
    assert grad.shape == (n, n)
    assert np.all(np.diag(grad) == 0.0)
    h = 1e-4
    for u in range(n):
        for v in range(n):
            if u == v:
                continue
            lo, hi = P.copy(), P.copy()
            # central differences inside (0, 1); one-sided at fixed edges (P_r is linear in
            # each p_uv, so both are exact up to rounding)
            lo[u, v] = max(P[u, v] - h, 0.0)
            hi[u, v] = min(P[u, v] + h, 1.0)
            fd = (
                probability_rs_robust(hi, r, s, method="exact").value
                - probability_rs_robust(lo, r, s, method="exact").value
            ) / (hi[u, v] - lo[u, v])
            assert grad[u, v] == pytest.approx(fd, abs=1e-7), (u, v)
    assert np.all(grad >= -1e-12)  # robustness is monotone in every link


@pytest.mark.parametrize(
    ("P", "kwargs", "match"),
    [
        (np.ones((3, 4)), {}, "square"),
        (np.ones((1, 1)), {}, "n >= 2"),
        (np.full((3, 3), np.nan), {}, "finite"),
        (np.full((3, 3), 1.5), {}, r"\[0, 1\]"),
        (np.full((3, 3), -0.1), {}, r"\[0, 1\]"),
        (np.array([[0, 0.5, 1.5], [0.5, 0, 0.5], [0.5, 0.5, 0]]), {}, r"found 1\.5$"),
        (np.full((3, 3), 0.5), {"method": "magic"}, "method"),
        (np.full((3, 3), 0.5), {"method": "monte_carlo", "samples": 0}, "samples"),
        (np.full((3, 3), 0.5), {"backend": "nope"}, "backend"),
        (np.full((3, 3), 0.5), {"r": 0}, "r must be >= 1"),
        (np.full((3, 3), 0.5), {"s": 4}, "s must be <= n = 3"),
    ],
)
def test_bad_input(P, kwargs, match) -> None:
    args = {"r": 1, "s": 1, "method": "exact"} | kwargs
    with pytest.raises(ValueError, match=match):
        probability_rs_robust(P, **args)


def test_bad_rounds_input() -> None:
    with pytest.raises(ValueError, match="max_rounds"):
        expected_rounds(np.full((3, 3), 0.5), 1, 1, max_rounds=0)
    with pytest.raises(ValueError, match="square"):
        link_sensitivity(np.ones(3), 1, 1)
    with pytest.raises(ValueError, match="pattern"):
        RobustnessDiagram(3, 1, 1, np.full((3, 3), 2))


def test_diagram_keeps_its_fixed_edge_pattern_read_only() -> None:
    pattern = np.array([[1, -1, 0], [-1, 1, 1], [0, -1, -1]])
    diagram = RobustnessDiagram(3, 1, 1, pattern)
    expected = pattern.copy()
    np.fill_diagonal(expected, 0)
    np.testing.assert_array_equal(diagram.pattern, expected)
    assert not diagram.pattern.flags.writeable


def test_cudd_export_leaves_no_temporary_file(tmp_path, monkeypatch) -> None:
    """The CUDD node table goes through a DDDMP dump file, which is removed afterwards."""
    import tempfile

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    diagram = RobustnessDiagram(4, 1, 2, -np.ones((4, 4), dtype=int), backend="cudd")
    assert diagram.backend == "cudd"
    assert diagram.node_count > 0
    assert list(tmp_path.iterdir()) == []
