"""An exact, cheap upper bound of the probability of (r, s)-robustness from in-degrees.

A digraph that is (r, s)-robust (LeBlanc, Zhang, Koutsoukos, Sundaram, IEEE JSAC 31(4), 2013,
Def. 5) passes a degree test:

* for ``r >= 2`` every node has at least r in-neighbours: if node i has fewer, the pair
  ``S1 = {i}``, ``S2 = V \\ {i}`` breaks all three conditions (``X_S1`` is empty; a node of S2
  has at most one in-neighbour outside S2, so ``X_S2`` is empty too; ``0 < s``). This is the
  degree certificate of :func:`rmipp.resilience.milp.degree_certificate`;
* for ``r = 1`` at most one node has no in-neighbour: two such nodes i, j make the pair
  ``({i}, {j})`` violating.

With independent links (paper Assumption 1, eq. 6) the in-degrees of different nodes depend on
disjoint sets of edges (``u -> v`` counts only for v), so they are independent, each a sum of
independent Bernoulli variables (a Poisson binomial, computed exactly by the usual recursion
over the in-links). The probability of passing the test is therefore exact in ``O(n^3)`` and
an upper bound of ``P_r`` (:func:`rmipp.resilience.probability.probability_rs_robust`); it
costs microseconds at any n, where ``P_r`` itself may take seconds, so that scenario validation
can tell a meeting that cannot be robust (the bound near zero) without the exact check.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["degree_bound", "indegree_tail"]


def indegree_tail(P: ArrayLike, r: int) -> NDArray[np.float64]:
    """``q[v] = P(in-degree of v >= r)`` for every node (independent links ``P[u, v]``).

    Parameters
    ----------
    P : array_like, shape (n, n) or (M, n, n)
        Edge probabilities ``P[u, v]`` of ``u -> v``; the diagonal is ignored.
    r : int
        Threshold, >= 0.

    Returns
    -------
    ndarray, shape (n,) or (M, n)
    """
    arr = np.asarray(P, dtype=float)
    if arr.ndim not in (2, 3) or arr.shape[-1] != arr.shape[-2] or arr.shape[-1] < 2:
        raise ValueError(f"P must have shape (n, n) or (M, n, n) with n >= 2, got {arr.shape}")
    if isinstance(r, bool) or not isinstance(r, int | np.integer) or r < 0:
        raise ValueError(f"r must be an integer >= 0, got {r!r}")
    m, n = (arr.shape[0] if arr.ndim == 3 else 1), arr.shape[-1]
    incoming = arr.reshape(m, n, n).copy()
    incoming[:, np.arange(n), np.arange(n)] = 0.0
    if not np.all(np.isfinite(incoming)) or incoming.min() < 0.0 or incoming.max() > 1.0:
        raise ValueError("P must hold finite probabilities in [0, 1] off its diagonal")
    # dist[..., k] = P(in-degree = k), by adding the in-links one sender at a time
    dist = np.zeros((m, n, n + 1))
    dist[..., 0] = 1.0
    for u in range(n):
        p = incoming[:, u, :, None]  # (m, n receivers, 1)
        shifted = np.concatenate([np.zeros((m, n, 1)), dist[..., :-1]], axis=2)
        dist = dist * (1.0 - p) + shifted * p
    q = np.clip(dist[..., r:].sum(axis=2), 0.0, 1.0)
    return q if arr.ndim == 3 else q[0]


def degree_bound(P: ArrayLike, r: int) -> float | NDArray[np.float64]:
    """Probability of the degree test of (r, s)-robustness (module doc): ``>= P_r`` for any s.

    Parameters
    ----------
    P : array_like, shape (n, n) or (M, n, n)
        Edge probabilities (diagonal ignored).
    r : int
        Robustness parameter, >= 1.

    Returns
    -------
    float, or ndarray (M,) for a stack.
    """
    if isinstance(r, bool) or not isinstance(r, int | np.integer) or r < 1:
        raise ValueError(f"r must be an integer >= 1, got {r!r}")
    q = indegree_tail(P, 1 if r == 1 else int(r))
    if r >= 2:
        out = q.prod(axis=-1)
    else:  # at most one node without an in-neighbour
        all_in = q.prod(axis=-1)
        n = q.shape[-1]
        one_out = np.zeros(q.shape[:-1])
        for v in range(n):
            others = np.delete(q, v, axis=-1).prod(axis=-1)
            one_out = one_out + (1.0 - q[..., v]) * others
        out = all_in + one_out
    out = np.clip(out, 0.0, 1.0)
    return float(out) if np.ndim(out) == 0 else out
