"""Tests of resilience.milp: degree conditions and the MILP against enumeration and brute force."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rmipp.resilience.milp import (
    degree_certificate,
    degree_conditions,
    milp_violating_pair,
    rs_robust_milp,
)
from rmipp.resilience.robustness import (
    PAIR_LIST_MAX_NODES,
    _robust_from_values,
    is_rs_robust,
    subset_values,
    validate_adjacency,
    violating_pair,
)
from tests.resilience import brute_force as bf


def _graph(n: int, density: float, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return validate_adjacency(rng.random((n, n)) < density)


def _breaks(adjacency: np.ndarray, pair, r: int, s: int) -> bool:
    """The pair violates Def. 5 (checked with the brute-force X sets)."""
    a, b = pair
    if not a or not b or a & b:
        return False
    xa, xb = bf.x_set(adjacency, a, r), bf.x_set(adjacency, b, r)
    return not (len(xa) == len(a) or len(xb) == len(b) or len(xa) + len(xb) >= s)


@settings(max_examples=300, deadline=None)
@given(
    n=st.integers(2, 12),
    density=st.floats(0.2, 1.0),
    seed=st.integers(0, 2**32 - 1),
    r=st.integers(1, 7),
    s=st.integers(1, 12),
)
def test_degree_conditions_never_contradict_enumeration(n, density, seed, r, s):
    s = min(s, n)
    g = _graph(n, density, seed)
    verdict = int(degree_conditions(g[None], r, s)[0])
    if verdict >= 0:
        assert bool(verdict) == bool(_robust_from_values(subset_values(g[None], r), s)[0])
    cert = degree_certificate(g, r, s)
    if cert is not None:
        assert verdict == 0
        assert _breaks(g, cert, r, s)


def test_degree_conditions_settle_complete_and_empty_graphs():
    for n in (4, 7, 12):
        full = validate_adjacency(np.ones((n, n), bool))
        empty = validate_adjacency(np.zeros((n, n), bool))
        for r in range(2, (n + 1) // 2 + 1):
            assert degree_conditions(full[None], r, n)[0] == 1  # complete digraph
            assert degree_conditions(empty[None], r, 1)[0] == 0
        assert degree_conditions(full[None], (n + 1) // 2 + 1, 1)[0] == 0


@pytest.mark.parametrize("n", [2, 3, 4, 5])
def test_milp_equals_brute_force(n):
    rng = np.random.default_rng(n)
    for _ in range(6):
        g = validate_adjacency(rng.random((n, n)) < rng.uniform(0.3, 1.0))
        for r in range(1, (n + 1) // 2 + 2):
            for s in range(1, n + 1):
                pair = milp_violating_pair(g, r, s)
                assert (pair is None) == bf.rs_robust(g, r, s)
                if pair is not None:
                    assert _breaks(g, pair, r, s)


@pytest.mark.parametrize("n", [6, 8])
def test_milp_equals_enumeration(n):
    rng = np.random.default_rng(100 + n)
    graphs = validate_adjacency(rng.random((12, n, n)) < rng.uniform(0.4, 1.0, (12, 1, 1)))
    for r, s in ((1, 1), (2, 2), (2, 3), (3, 3)):
        assert rs_robust_milp(graphs, r, s).tolist() == is_rs_robust(graphs, r, s).tolist()


@pytest.mark.slow
@pytest.mark.parametrize("n", [10, 12])
def test_milp_equals_enumeration_large(n):
    rng = np.random.default_rng(200 + n)
    graphs = validate_adjacency(rng.random((4, n, n)) < rng.uniform(0.5, 0.9, (4, 1, 1)))
    for r, s in ((2, 2), (3, 3)):
        assert rs_robust_milp(graphs, r, s).tolist() == is_rs_robust(graphs, r, s).tolist()


def test_violating_pair_above_the_pair_list_is_a_certificate():
    n = PAIR_LIST_MAX_NODES + 2
    rng = np.random.default_rng(5)
    for density, (r, s) in ((0.25, (3, 3)), (0.9, (2, 2)), (0.6, (9, 1)), (0.85, (3, 4))):
        g = validate_adjacency(rng.random((n, n)) < density)
        pair = violating_pair(g, r, s)
        assert (pair is None) == is_rs_robust(g, r, s)
        if pair is not None:
            assert _breaks(g, pair, r, s)


def test_identical_graphs_share_one_solve(monkeypatch):
    import rmipp.resilience.milp as milp_module

    calls = []
    real = milp_module.milp_violating_pair
    monkeypatch.setattr(
        milp_module, "milp_violating_pair", lambda g, r, s: calls.append(1) or real(g, r, s)
    )
    g = _graph(6, 0.6, 3)
    out = rs_robust_milp(np.stack([g] * 5), 2, 2)
    assert len(set(out.tolist())) == 1
    assert len(calls) <= 1
