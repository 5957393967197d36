"""The reference greedy mutual-information selection, by direct solves (a test oracle).

:func:`naive_greedy_mi` computes both conditional variances of Krause et al. 2008, eq. (6), by
solving the linear systems of paper eq. 2 for every candidate at every pick, O(k N^4): the
independent reference that :func:`rmipp.planning.information.greedy_mi` and
:func:`~rmipp.planning.information.lazy_greedy_mi` are tested and benchmarked against.

References
----------
A. Krause, A. Singh, C. Guestrin, "Near-optimal sensor placements in Gaussian processes: theory,
efficient algorithms and empirical studies", JMLR 9:235-284, 2008.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rmipp.planning.information import Selection, _check_k, _GreedyState, _inputs, _pick

__all__ = ["naive_greedy_mi"]


def _naive_gain(sigma: NDArray[np.float64], y: int, sensed: NDArray[np.bool_]) -> float:
    """0.5 log(sigma^2(y|A) / sigma^2(y|V - A - y)) by direct solves (paper eq. 2)."""

    def cond_var(given: NDArray[np.intp]) -> float:
        if given.size == 0:
            return float(sigma[y, y])
        s_gy = sigma[given, y]
        return float(sigma[y, y] - s_gy @ np.linalg.solve(sigma[np.ix_(given, given)], s_gy))

    a = np.flatnonzero(sensed)
    rest = np.flatnonzero(~sensed)
    rest = rest[rest != y]
    return 0.5 * (math.log(max(cond_var(a), 1e-300)) - math.log(max(cond_var(rest), 1e-300)))


def naive_greedy_mi(
    covariance: ArrayLike,
    k: int,
    *,
    candidates: ArrayLike | None = None,
    sensed: ArrayLike | None = None,
) -> Selection:
    """Reference greedy selection: both conditional variances solved directly per candidate.

    Same contract and tie rule as :func:`greedy_mi`; O(k N^4). Kept as the test oracle.
    """
    k = _check_k(k)
    sigma, cand, sens = _inputs(covariance, candidates, sensed)
    # The same (possibly jittered) matrix as the fast methods use.
    sigma = _GreedyState(sigma, cand, sens, full=False).sigma
    n = sigma.shape[0]
    sens = sens.copy()
    picks: list[int] = []
    gains: list[float] = []
    for _ in range(k):
        g = np.full(n, -np.inf)
        for y in np.flatnonzero(cand & ~sens):
            g[y] = _naive_gain(sigma, int(y), sens)
        if not np.any(np.isfinite(g)):
            break
        y = _pick(g)
        picks.append(y)
        gains.append(float(g[y]))
        sens[y] = True
    return Selection(np.array(picks, dtype=np.intp), np.array(gains, dtype=float))
