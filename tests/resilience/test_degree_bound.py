"""The degree bound of P_r (resilience.degree_bound) against enumeration of every graph."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rmipp.resilience.degree_bound import degree_bound, indegree_tail
from rmipp.resilience.probability import probability_rs_robust
from rmipp.resilience.robustness import is_rs_robust
from tests.resilience.brute_force import weighted_digraphs


def _graphs(p):
    """Every digraph on n nodes as a stack, with its probability under independent links."""
    return weighted_digraphs(p)


def _matrices(n):
    entries = st.sampled_from([0.0, 1.0, 0.05, 0.5, 0.9]) | st.floats(0.0, 1.0)
    return st.lists(entries, min_size=n * n, max_size=n * n).map(
        lambda v: np.array(v).reshape(n, n))


@settings(max_examples=40, deadline=None)
@given(st.integers(3, 4).flatmap(lambda n: st.tuples(_matrices(n), st.integers(0, n - 1))))
def test_indegree_tail_is_the_enumerated_probability(case):
    p, r = case
    adj, weight = _graphs(p)
    indeg = adj.sum(axis=1)  # (M, n): in-degree of every node
    expected = np.array([weight[indeg[:, v] >= r].sum() for v in range(p.shape[0])])
    np.testing.assert_allclose(indegree_tail(p, r), expected, atol=1e-12)


@settings(max_examples=40, deadline=None)
@given(st.integers(3, 4).flatmap(
    lambda n: st.tuples(_matrices(n), st.integers(1, 2), st.integers(1, 2))))
def test_the_bound_is_the_degree_test_and_at_least_p_r(case):
    p, r, s = case
    n = p.shape[0]
    adj, weight = _graphs(p)
    indeg = adj.sum(axis=1)
    passes = (indeg >= r).all(axis=1) if r >= 2 else (indeg == 0).sum(axis=1) <= 1
    bound = degree_bound(p, r)
    assert bound == pytest.approx(weight[passes].sum(), abs=1e-12)
    # a graph failing the test is never (r, s)-robust (module doc), so the bound holds
    robust = np.asarray(is_rs_robust(adj, r, s))
    assert not (robust & ~passes).any()
    p_r = weight[robust].sum()
    assert p_r <= bound + 1e-12
    exact = probability_rs_robust(p, r, s, method="exact").value
    assert exact == pytest.approx(p_r, abs=1e-9)
    assert n >= 3


def test_a_stack_gives_one_bound_per_matrix():
    rng = np.random.default_rng(0)
    stack = rng.uniform(size=(5, 6, 6))
    got = degree_bound(stack, 2)
    assert got.shape == (5,)
    np.testing.assert_allclose(got, [degree_bound(m, 2) for m in stack])


def test_bad_input_names_the_value():
    with pytest.raises(ValueError, match="r must be an integer >= 1, got 0"):
        degree_bound(np.full((3, 3), 0.5), 0)
    with pytest.raises(ValueError, match=r"shape \(n, n\) or \(M, n, n\)"):
        degree_bound(np.full((3, 2), 0.5), 1)
    with pytest.raises(ValueError, match=r"in \[0, 1\]"):
        degree_bound(np.full((3, 3), 1.5), 1)
