"""Tests of resilience.robustness against the brute-force definition and known facts."""

from __future__ import annotations

import math

import networkx as nx
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rmipp.resilience.robustness import (
    MAX_NODES,
    disjoint_subset_pairs,
    is_rs_robust,
    max_robustness,
    pair_count,
    validate_adjacency,
    violating_pair,
)
from tests.resilience import brute_force as bf


def _bf_table(graphs: np.ndarray, r: int, s_values: list[int]) -> dict[int, list[bool]]:
    """Brute-force robustness for several s at once (X sets computed once per pair)."""
    n = graphs.shape[-1]
    pairs = bf.disjoint_pairs(n)
    out: dict[int, list[bool]] = {s: [] for s in s_values}
    for g in graphs:
        sizes = []
        for a, b in pairs:
            xa, xb = bf.x_set(g, a, r), bf.x_set(g, b, r)
            sizes.append((len(xa) == len(a) or len(xb) == len(b), len(xa) + len(xb)))
        for s in s_values:
            out[s].append(all(full or total >= s for full, total in sizes))
    return out


@pytest.mark.parametrize("n", range(2, 9))
def test_pair_enumeration_matches_formula_and_brute_force(n: int) -> None:
    first, second = disjoint_subset_pairs(n)
    assert len(first) == pair_count(n) == (3**n - 2 ** (n + 1) + 1) // 2
    assert np.all(first & second == 0)
    assert np.all(first > 0)
    assert np.all(first < second)
    assert len(set(zip(first.tolist(), second.tolist(), strict=True))) == len(first)
    if n <= 6:
        assert len(bf.disjoint_pairs(n)) == pair_count(n)
    assert type(pair_count(n)) is int  # an exact count, not a float


def test_team_size_limits_are_inclusive() -> None:
    """n = 2 and n = MAX_NODES are accepted, one node fewer or more is not."""
    for n in (2, MAX_NODES):
        assert validate_adjacency(np.zeros((n, n), dtype=bool)).shape == (n, n)
    for n in (1, MAX_NODES + 1):
        with pytest.raises(ValueError, match=f"n = {n}"):
            validate_adjacency(np.zeros((n, n), dtype=bool))


@pytest.mark.parametrize("n", [3, 4])
def test_every_small_digraph_matches_brute_force(n: int) -> None:
    graphs = bf.all_digraphs(n)
    assert len(graphs) == 2 ** (n * (n - 1))
    s_values = list(range(1, min(4, n) + 1))
    for r in (1, 2):
        expected = _bf_table(graphs, r, s_values)
        for s in s_values:
            got = is_rs_robust(graphs, r, s)
            assert got.dtype == np.bool_
            assert got.tolist() == expected[s], (n, r, s)


@pytest.mark.parametrize("n", [5, 6, 7, 8])
def test_random_graphs_match_brute_force(n: int) -> None:
    rng = np.random.default_rng(100 + n)
    count = 12 if n < 8 else 4
    density = rng.uniform(0.4, 1.0, size=(count, 1, 1))
    graphs = rng.random((count, n, n)) < density
    for r in (1, 2, 3):
        s_values = [1, 2, 3, n]
        expected = _bf_table(graphs, r, s_values)
        for s in s_values:
            assert is_rs_robust(graphs, r, s).tolist() == expected[s], (n, r, s)


def test_single_matrix_returns_bool_and_agrees_with_stack() -> None:
    rng = np.random.default_rng(3)
    graphs = rng.random((20, 5, 5)) < 0.7
    stacked = is_rs_robust(graphs, 2, 2)
    for g, expected in zip(graphs, stacked, strict=True):
        single = is_rs_robust(g.astype(int), 2, 2)
        assert type(single) is bool
        assert single == bool(expected)
    assert is_rs_robust(np.zeros((0, 4, 4), bool), 1, 1).shape == (0,)


def _bf_max_robustness(g: np.ndarray) -> tuple[int, int]:
    """max_robustness straight from the brute-force definition (same convention)."""
    n = len(g)
    best_r = 0
    for r in range(1, n):
        if not bf.rs_robust(g, r, 1):
            break
        best_r = r
    if best_r == 0:
        return 0, n
    best_s = 1
    for s in range(2, n + 1):
        if not bf.rs_robust(g, best_r, s):
            break
        best_s = s
    return best_r, best_s


@pytest.mark.parametrize("n", [3, 4, 5])
def test_graphs_with_self_loops_match_brute_force(n: int) -> None:
    """Self-loops against the definition: X_S^r counts in-neighbours *outside* S only.

    The brute force reads the self-loops as given (a loop i -> i never counts, since i is in
    every S that contains it); the checkers must agree on graphs with arbitrary diagonals.
    """
    rng = np.random.default_rng(40 + n)
    if n == 3:  # every digraph on 3 nodes with every one of the 8 diagonals
        base = bf.all_digraphs(3)
        graphs = np.repeat(base, 8, axis=0)
        diagonals = np.array([[(k >> i) & 1 for i in range(3)] for k in range(8)], dtype=bool)
        graphs[:, np.arange(3), np.arange(3)] = np.tile(diagonals, (len(base), 1))
    else:
        graphs = rng.random((40, n, n)) < rng.uniform(0.4, 1.0, size=(40, 1, 1))
    loops = graphs[:, np.arange(n), np.arange(n)]
    assert loops.any()
    assert not loops.all()
    for r, s in [(1, 1), (2, 1), (2, 2), (1, n), (2, n)]:
        expected = [bf.rs_robust(g, r, s) for g in graphs]
        assert is_rs_robust(graphs, r, s).tolist() == expected, (n, r, s)
        for g, ok in list(zip(graphs, expected, strict=True))[::7]:
            pair = violating_pair(g, r, s)
            assert (pair is None) == ok
            if pair is not None:
                xa, xb = bf.x_set(g, pair[0], r), bf.x_set(g, pair[1], r)
                assert len(xa) < len(pair[0])
                assert len(xb) < len(pair[1])
                assert len(xa) + len(xb) < s
    for g in graphs[::5]:
        assert max_robustness(g) == _bf_max_robustness(g)


def test_validate_adjacency_returns_an_empty_diagonal_and_leaves_the_input() -> None:
    """The documented contract of validate_adjacency (its diagonal is cleared on a copy).

    The checkers above do not depend on it (the count looks outside S only, so the clearing is
    an equivalent mutant for them); this guards the exported function's own promise.
    """
    g = np.ones((2, 4, 4), dtype=bool)
    out = validate_adjacency(g)
    assert out.dtype == np.bool_
    assert not out[:, np.arange(4), np.arange(4)].any()
    assert out[:, ~np.eye(4, dtype=bool)].all()
    assert g.all()  # the caller's array is untouched
    ints = validate_adjacency(np.ones((3, 3), dtype=int))
    assert ints.dtype == np.bool_
    assert not np.diag(ints).any()


def test_large_stack_crosses_chunk_boundaries() -> None:
    rng = np.random.default_rng(8)
    graphs = rng.random((3000, 6, 6)) < 0.75
    whole = is_rs_robust(graphs, 2, 2)
    parts = np.concatenate([is_rs_robust(graphs[i : i + 7], 2, 2) for i in range(0, 3000, 7)])
    np.testing.assert_array_equal(whole, parts)
    sample = rng.choice(3000, size=15, replace=False)
    assert [bf.rs_robust(graphs[i], 2, 2) for i in sample] == whole[sample].tolist()


@pytest.mark.parametrize("n", [3, 4])
def test_violating_pair_is_a_certificate(n: int) -> None:
    graphs = bf.all_digraphs(n)[:: 3 if n == 4 else 1]
    for r, s in [(1, 1), (2, 2), (1, n)]:
        robust = is_rs_robust(graphs, r, s)
        for g, ok in zip(graphs, robust, strict=True):
            pair = violating_pair(g, r, s)
            assert (pair is None) == bool(ok)
            if pair is not None:
                bf.assert_violating_pair(g, *pair, r, s)


@pytest.mark.parametrize("n", range(2, 9))
def test_complete_digraph(n: int) -> None:
    # LeBlanc et al. 2013: K_n is (ceil(n/2), s)-robust for every s <= n, and no digraph on n
    # nodes is r-robust for r > ceil(n/2).
    k = np.ones((n, n), dtype=bool)
    half = math.ceil(n / 2)
    assert max_robustness(k) == (half, n)
    assert is_rs_robust(k, half, n)
    if half + 1 <= n:
        assert not is_rs_robust(k, half + 1, 1)


def test_empty_and_cycle() -> None:
    n = 5
    assert max_robustness(np.zeros((n, n), dtype=bool)) == (0, n)
    cycle = np.zeros((n, n), dtype=bool)
    cycle[np.arange(n), (np.arange(n) + 1) % n] = True
    assert is_rs_robust(cycle, 1, 1)
    assert not is_rs_robust(cycle, 2, 1)  # in-degree 1 < 2
    assert max_robustness(cycle)[0] == 1


@pytest.mark.parametrize("n", [3, 4])
def test_one_robust_iff_rooted_spanning_tree(n: int) -> None:
    # LeBlanc et al. 2013: 1-robust <=> the digraph has a rooted out-branching (networkx oracle).
    graphs = bf.all_digraphs(n)
    robust = is_rs_robust(graphs, 1, 1)
    for g, ok in zip(graphs, robust, strict=True):
        dg = nx.from_numpy_array(g.astype(int), create_using=nx.DiGraph)
        rooted = any(len(nx.descendants(dg, v)) == n - 1 for v in range(n))
        assert rooted == bool(ok)


def test_r_robust_implies_min_in_degree_r() -> None:
    # For r >= 2 the pair ({i}, V - {i}) forces node i to have r in-neighbours (a 1-robust
    # graph may have a root without in-neighbours).
    graphs = bf.all_digraphs(4)
    indegree = graphs.sum(axis=1).min(axis=1)
    robust = is_rs_robust(graphs, 2, 1)
    assert robust.any()
    assert np.all(indegree[robust] >= 2)


def test_max_robustness_matches_scan() -> None:
    rng = np.random.default_rng(11)
    for _ in range(25):
        n = int(rng.integers(3, 7))
        g = rng.random((n, n)) < rng.uniform(0.5, 1.0)
        r, s = max_robustness(g)
        best_r = max((q for q in range(1, n) if bf.rs_robust(g, q, 1)), default=0)
        assert r == best_r
        if r == 0:
            assert s == n
        else:
            assert s == max(t for t in range(1, n + 1) if bf.rs_robust(g, r, t))


@st.composite
def digraphs(draw, max_n: int = 6):
    n = draw(st.integers(2, max_n))
    bits = draw(st.lists(st.booleans(), min_size=n * n, max_size=n * n))
    return np.array(bits, dtype=bool).reshape(n, n)


@settings(max_examples=60, deadline=None)
@given(g=digraphs(), r=st.integers(1, 3), s=st.integers(1, 6))
def test_monotone_in_r_and_s(g: np.ndarray, r: int, s: int) -> None:
    n = len(g)
    s = min(s, n)
    if is_rs_robust(g, r, s):
        if s > 1:
            assert is_rs_robust(g, r, s - 1)
        if r > 1:
            assert is_rs_robust(g, r - 1, s)


@settings(max_examples=60, deadline=None)
@given(g=digraphs(), r=st.integers(1, 3), s=st.integers(1, 6), data=st.data())
def test_relabelling_invariant(g: np.ndarray, r: int, s: int, data) -> None:
    n = len(g)
    s = min(s, n)
    perm = np.array(data.draw(st.permutations(range(n))))
    relabelled = g[np.ix_(perm, perm)]
    assert is_rs_robust(g, r, s) == is_rs_robust(relabelled, r, s)
    assert max_robustness(g) == max_robustness(relabelled)


@pytest.mark.parametrize(
    ("adjacency", "r", "s", "match"),
    [
        (np.ones((3, 4)), 1, 1, "square"),
        (np.ones((2, 3, 3, 3)), 1, 1, "square"),
        (np.full((3, 3), 2), 1, 1, "0/1"),
        (np.full((3, 3), 0.5), 1, 1, "0/1"),
        (np.array([["a", "b"], ["c", "d"]]), 1, 1, "dtype"),
        (np.ones((1, 1)), 1, 1, "n >= 2"),
        (np.ones((3, 3)), 0, 1, "r must be >= 1"),
        (np.ones((3, 3)), 1, 0, "s must be >= 1"),
        (np.ones((3, 3)), 1, 4, "s must be <= n = 3"),
        (np.ones((3, 3)), 1.5, 1, "r must be an integer"),
        (np.ones((3, 3)), True, 1, "r must be an integer"),
    ],
)
def test_bad_input(adjacency, r, s, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        is_rs_robust(adjacency, r, s)


def test_certificate_functions_take_one_matrix() -> None:
    with pytest.raises(ValueError, match="one"):
        violating_pair(np.ones((2, 3, 3)), 1, 1)
    with pytest.raises(ValueError, match="one"):
        max_robustness(np.ones((2, 3, 3)))
