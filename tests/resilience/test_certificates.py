"""Tests of resilience.certificates: every witness against the definition, verdicts against
enumeration and brute force."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rmipp.resilience import robustness
from rmipp.resilience.certificates import (
    anchor_witnesses,
    is_violating_pair,
    r_core,
    small_set_certificates,
)
from rmipp.resilience.robustness import is_rs_robust, validate_adjacency
from tests.resilience import brute_force as bf


def _check_witness(g: np.ndarray, s1: np.ndarray, s2: np.ndarray, r: int, s: int) -> None:
    """The pair (as boolean masks) breaks all three conditions of Def. 5 (brute force)."""
    bf.assert_violating_pair(g, frozenset(np.flatnonzero(s1).tolist()),
                             frozenset(np.flatnonzero(s2).tolist()), r, s)


@st.composite
def cases(draw, max_n: int = 12):
    n = draw(st.integers(3, max_n))
    density = draw(st.floats(0.2, 1.0))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    g = validate_adjacency(rng.random((n, n)) < density)
    r = draw(st.integers(1, (n + 1) // 2 + 1))
    s = draw(st.integers(1, n))
    return g, r, s


@settings(max_examples=150, deadline=None)
@given(case=cases())
def test_witnesses_are_real_and_verdicts_match_enumeration(case) -> None:
    g, r, s = case
    found, s1, s2 = anchor_witnesses(g[None], r, s)
    exact = bool(is_rs_robust(g, r, s))
    if found[0]:
        _check_witness(g, s1[0], s2[0], r, s)
        assert not exact
    else:
        assert not s1[0].any()
        assert not s2[0].any()


@settings(max_examples=60, deadline=None)
@given(case=cases(max_n=7))
def test_verdicts_with_certificates_match_brute_force(case) -> None:
    g, r, s = case
    saved = robustness.CERTIFICATE_MIN_NODES, robustness.ROBUST_CERTIFICATE_MIN_NODES
    # both certificate routes at every size
    robustness.CERTIFICATE_MIN_NODES = robustness.ROBUST_CERTIFICATE_MIN_NODES = 2
    try:
        verdict = bool(is_rs_robust(g, r, s))
    finally:
        robustness.CERTIFICATE_MIN_NODES, robustness.ROBUST_CERTIFICATE_MIN_NODES = saved
    assert verdict == bf.rs_robust(g, r, s)


@settings(max_examples=150, deadline=None)
@given(case=cases())
def test_small_set_proofs_are_robust_graphs(case) -> None:
    g, r, s = case
    verdict = int(small_set_certificates(g[None], r, s)[0])
    proven = verdict == 1
    exact = bool(is_rs_robust(g, r, s))
    if verdict >= 0:
        assert exact == proven
    # the claim behind it, by enumeration: every set S of at most n/2 nodes with v[S] < s has
    # a complement without a nonempty subset T whose nodes all have fewer than
    # r + s - 1 - v[S] in-neighbours outside T (brute force over all subsets)
    n = len(g)
    values = robustness.subset_values(g[None], r)[:, 0]
    member = robustness.subset_membership(n)
    sizes = member.sum(axis=1)
    outside = (~member).astype(int) @ g.astype(int)  # (2^n, n): in-neighbours outside T
    harmless = True
    for mask in np.flatnonzero((values < s) & (sizes <= n // 2) & (sizes > 0)):
        threshold = r + s - 1 - int(values[mask])
        closed = np.flatnonzero(
            (sizes > 0) & np.all(~member | (outside < threshold), axis=1)
        )
        if np.any((closed & int(mask)) == 0):
            harmless = False
            break
    assert proven == harmless


def test_small_set_search_proves_dense_meeting_graphs() -> None:
    # 20 nodes, dense links: the union graphs of a meeting after a few rounds. Every proof is
    # a robust graph (enumeration), and most robust graphs are proven.
    n, r, s = 20, 5, 5
    rng = np.random.default_rng(4)
    P = rng.uniform(0.45, 1.0, size=(n, n))
    graphs = validate_adjacency(rng.random((6, n, n)) < P)
    verdict = small_set_certificates(graphs, r, s)
    values = robustness.subset_values(graphs, r)
    exact = robustness._robust_from_values(values, s)
    assert not ((verdict == 1) & ~exact).any()
    assert not ((verdict == 0) & exact).any()
    assert (verdict == 1).sum() >= 1


@pytest.mark.parametrize("n", [12, 14, 16])
def test_stacks_of_big_graphs_match_the_enumeration(n: int) -> None:
    # Meeting-like graphs: most fail, a few are robust; the certificate route (n >= 12) and
    # the enumeration alone give the same verdicts, and the witnesses are verified.
    rng = np.random.default_rng(n)
    P = rng.uniform(0.2, 1.0, size=(n, n))
    graphs = validate_adjacency(rng.random((60, n, n)) < P)
    r = s = 3 if n < 16 else 4
    found, s1, s2 = anchor_witnesses(graphs, r, s)
    assert found.any()
    for k in np.flatnonzero(found)[:10]:
        _check_witness(graphs[k], s1[k], s2[k], r, s)
    assert is_violating_pair(graphs[found], s1[found], s2[found], r, s).all()
    with_cert = is_rs_robust(graphs, r, s)
    values = robustness.subset_values(graphs, r)
    alone = robustness._robust_from_values(values, s)
    np.testing.assert_array_equal(with_cert, alone)
    assert not with_cert[found].any()


def test_r_core_is_the_largest_closed_set() -> None:
    # Brute force over all subsets of the allowed set: the largest set K whose nodes all have
    # fewer than r in-neighbours outside K, against peeling.
    rng = np.random.default_rng(1)
    for _ in range(40):
        n = 7
        g = validate_adjacency(rng.random((n, n)) < 0.5)
        within = rng.random(n) < 0.7
        r = int(rng.integers(1, 4))
        best: frozenset[int] = frozenset()
        allowed = np.flatnonzero(within)
        for mask in range(1 << allowed.size):
            k = frozenset(int(allowed[i]) for i in range(allowed.size) if mask >> i & 1)
            if not bf.x_set(g, k, r) and len(k) > len(best):
                best = k
        core = r_core(g[None], within[None], r)[0]
        assert frozenset(np.flatnonzero(core).tolist()) == best
        # union-closed: the largest is unique, so it contains every closed set (checked on best)
        assert not bf.x_set(g, best, r)


def test_low_in_degree_anchor_is_found() -> None:
    # Complete digraph on 8 nodes minus all but 3 in-edges of node 0: with r = 3, s = 3 node 0
    # (d = 3 <= r + s - 2) anchors a witness.
    n = 8
    g = np.ones((n, n), dtype=bool)
    g[3:, 0] = False
    g = validate_adjacency(g)
    found, s1, s2 = anchor_witnesses(g[None], 3, 3)
    assert found[0]
    assert s1[0, 0]
    _check_witness(g, s1[0], s2[0], 3, 3)


def test_complete_digraph_has_no_witness() -> None:
    g = validate_adjacency(np.ones((9, 9), dtype=bool))
    found, _, _ = anchor_witnesses(g[None], 3, 3)
    assert not found[0]


def test_empty_stack() -> None:
    found, s1, s2 = anchor_witnesses(np.zeros((0, 5, 5), dtype=bool), 2, 2)
    assert found.shape == (0,)
    assert s1.shape == s2.shape == (0, 5)


def test_graphs_of_the_twenty_robot_plan_are_decided_by_the_small_set_search() -> None:
    """24 sampled meeting graphs of the 20-robot, F = 4 plan (r = s = 5) that the search of
    single closed partners left to the enumeration (about 85 ms a graph): the wider cores now
    prove or refute most of them, and every verdict is the enumeration's."""
    data = np.load(Path(__file__).parent / "data" / "meeting_graphs_n20.npz")
    n = int(data["n"])
    graphs = np.unpackbits(data["packed"], axis=1)[:, : n * n].reshape(-1, n, n).astype(bool)
    graphs = validate_adjacency(graphs)
    verdict = small_set_certificates(graphs, 5, 5)
    exact = robustness._robust_from_values(robustness.subset_values(graphs, 5), 5)
    decided = verdict >= 0
    assert ((verdict == 1) == exact)[decided].all()
    assert (verdict == 1).sum() >= 12  # proofs
    assert (verdict == 0).sum() >= 3  # witnesses
