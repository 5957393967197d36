"""Plain reference implementations used as test oracles (deliberately simple and slow).

They follow the definitions literally (LeBlanc et al. 2013, Def. 5; paper eq. 6) with itertools
and no shared code with the library.
"""

from __future__ import annotations

import itertools

import numpy as np

__all__ = ["all_digraphs", "disjoint_pairs", "graph_probability", "rs_robust", "x_set"]


def x_set(adjacency, subset: frozenset[int], r: int) -> frozenset[int]:
    """Nodes of ``subset`` with at least r in-neighbours outside it (edge u -> v: A[u][v])."""
    n = len(adjacency)
    return frozenset(
        v
        for v in subset
        if sum(1 for u in range(n) if u not in subset and u != v and adjacency[u][v]) >= r
    )


def disjoint_pairs(n: int) -> list[tuple[frozenset[int], frozenset[int]]]:
    """Unordered pairs of nonempty disjoint subsets of range(n), by labelling each node."""
    seen = set()
    pairs = []
    for labels in itertools.product((0, 1, 2), repeat=n):
        a = frozenset(i for i in range(n) if labels[i] == 1)
        b = frozenset(i for i in range(n) if labels[i] == 2)
        if a and b and frozenset((a, b)) not in seen:
            seen.add(frozenset((a, b)))
            pairs.append((a, b))
    return pairs


def rs_robust(adjacency, r: int, s: int) -> bool:
    """(r, s)-robustness straight from the definition."""
    for a, b in disjoint_pairs(len(adjacency)):
        xa, xb = x_set(adjacency, a, r), x_set(adjacency, b, r)
        if not (len(xa) == len(a) or len(xb) == len(b) or len(xa) + len(xb) >= s):
            return False
    return True


def all_digraphs(n: int) -> np.ndarray:
    """Every digraph on n labelled nodes without self-loops, shape (2**(n(n-1)), n, n)."""
    edges = [(u, v) for u in range(n) for v in range(n) if u != v]
    graphs = np.zeros((2 ** len(edges), n, n), dtype=bool)
    for k, bits in enumerate(itertools.product((False, True), repeat=len(edges))):
        for (u, v), bit in zip(edges, bits, strict=True):
            graphs[k, u, v] = bit
    return graphs


def weighted_digraphs(P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Every digraph on ``len(P)`` nodes (:func:`all_digraphs`) with its probability under
    independent edges ``P[u, v]`` (paper Assumption 1), vectorised over the graphs."""
    graphs = all_digraphs(len(P))
    off = ~np.eye(len(P), dtype=bool)
    weight = np.where(graphs, P, 1.0 - P)[:, off].prod(axis=1)
    return graphs, weight


def graph_probability(graph: np.ndarray, P: np.ndarray) -> float:
    """Probability of one realised graph under independent edges (paper Assumption 1)."""
    n = len(P)
    prob = 1.0
    for u in range(n):
        for v in range(n):
            if u != v:
                prob *= P[u, v] if graph[u, v] else 1.0 - P[u, v]
    return prob


def assert_violating_pair(adjacency, a: frozenset[int], b: frozenset[int], r: int, s: int) -> None:
    """(a, b) breaks all three conditions of LeBlanc et al. 2013, Def. 5: both nonempty and
    disjoint, neither fully r-reachable, and fewer than s reachable nodes between them."""
    assert a
    assert b
    assert not (a & b)
    xa, xb = x_set(adjacency, a, r), x_set(adjacency, b, r)
    assert len(xa) < len(a)
    assert len(xb) < len(b)
    assert len(xa) + len(xb) < s
