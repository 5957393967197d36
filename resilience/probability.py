"""Probability that a random digraph is (r, s)-robust, expected rounds, link sensitivity.

The public front of the resilience probabilities. Every edge u -> v is present independently with
probability ``P[u, v]`` (the paper's Assumption 1). The probability of (r, s)-robustness (the
paper's eq. 6, ``P_r``) is computed

* exactly, from a binary decision diagram (BDD) of the robustness indicator as a function of the
  uncertain edges (:class:`RobustnessDiagram`, :mod:`rmipp.resilience.diagram`), or
* by Monte Carlo, sampling graphs and checking them with the vectorised exact checker
  :func:`rmipp.resilience.robustness.is_rs_robust` (:mod:`rmipp.resilience.montecarlo`).

:func:`expected_rounds` (:mod:`rmipp.resilience.rounds`) gives the expected number of independent
communication rounds until the union of the realised graphs is robust (the paper's ``#_t``,
Section IV; the union criterion is that of Saldana et al., "Resilient consensus for time-varying
networks of dynamic agents", ACC 2017), and :func:`link_sensitivity` the derivative of ``P_r``
with respect to every link. Everything is re-exported here, so ``from
rmipp.resilience.probability import ...`` reaches all of it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rmipp.resilience.diagram import (
    DEFAULT_MAX_UNCERTAIN,
    DEFAULT_NODE_BUDGET,
    DiagramTooLarge,
    Method,
    RobustnessDiagram,
    check_method,
    diagram_for,
    edge_pattern,
    select_diagram,
    validate_probabilities,
)
from rmipp.resilience.montecarlo import Progress, check_samples, estimate_probability
from rmipp.resilience.robustness import validate_rs
from rmipp.resilience.rounds import ExpectedRounds, expected_rounds

__all__ = [
    "DEFAULT_MAX_UNCERTAIN",
    "DEFAULT_NODE_BUDGET",
    "DiagramTooLarge",
    "ExpectedRounds",
    "RobustnessDiagram",
    "RobustnessProbability",
    "diagram_for",
    "expected_rounds",
    "link_sensitivity",
    "probability_rs_robust",
    "validate_probabilities",
]

#: Former private name of :func:`rmipp.resilience.diagram.edge_pattern`, kept for old imports.
_pattern = edge_pattern


@dataclass(frozen=True)
class RobustnessProbability:
    """Probability of (r, s)-robustness.

    Attributes
    ----------
    value : float
        ``P_r`` (paper eq. 6).
    stderr : float
        Standard error, ``sqrt(p (1 - p) / M)`` for ``M`` Monte Carlo samples, 0 when exact.
    method : str
        ``"exact"`` or ``"monte_carlo"``: the method actually used.
    samples : int
        Number of sampled graphs (0 when exact).
    node_count : int
        Number of diagram nodes (0 for Monte Carlo).
    """

    value: float
    stderr: float
    method: str
    samples: int = 0
    node_count: int = 0


def probability_rs_robust(
    P: ArrayLike,
    r: int,
    s: int,
    method: Method = "auto",
    samples: int = 100_000,
    seed: int | np.random.Generator | None = None,
    node_budget: int | None = None,
    backend: str = "auto",
    progress: Progress | None = None,
) -> RobustnessProbability:
    """Probability that the random digraph with edge probabilities ``P`` is (r, s)-robust.

    Parameters
    ----------
    P : array_like, shape (n, n)
        ``P[u, v]`` is the probability of the edge u -> v; edges independent (paper Assumption 1,
        eq. 6). Diagonal ignored.
    r, s : int
        Robustness parameters (LeBlanc et al. 2013, Def. 5).
    method : {"auto", "exact", "monte_carlo"}
        ``exact`` builds (or reuses) the :class:`RobustnessDiagram`; ``monte_carlo`` samples
        ``samples`` graphs; ``auto`` is exact when at most :data:`DEFAULT_MAX_UNCERTAIN` edges are
        uncertain and the diagram stays within ``node_budget`` nodes, Monte Carlo otherwise.
    samples : int
        Number of sampled graphs for Monte Carlo.
    seed : int, numpy.random.Generator or None
        Randomness of Monte Carlo.
    node_budget : int, optional
        Node budget of ``auto`` (default :data:`DEFAULT_NODE_BUDGET`).
    backend : {"auto", "cudd", "autoref"}
        BDD package of the exact method.
    progress : callable, optional
        ``progress(done, total)`` as Monte Carlo samples are checked.

    Returns
    -------
    RobustnessProbability
        ``value``, ``stderr`` (``sqrt(p (1 - p) / M)``, 0 when exact) and the ``method`` used.
    """
    arr = validate_probabilities(P)
    n = arr.shape[0]
    r, s = validate_rs(r, s, n)
    check_method(method)
    diagram = select_diagram(arr, r, s, method, node_budget, backend)
    if diagram is not None:
        value = float(diagram.probability(arr))
        return RobustnessProbability(value, 0.0, "exact", 0, diagram.node_count)
    samples = check_samples(samples)
    p, stderr = estimate_probability(arr, r, s, samples, np.random.default_rng(seed), progress)
    return RobustnessProbability(p, stderr, "monte_carlo", samples, 0)


def link_sensitivity(
    P: ArrayLike,
    r: int,
    s: int,
    *,
    backend: str = "auto",
) -> NDArray[np.float64]:
    """``dP_r / dp_uv`` for every edge, shape (n, n), zero on the diagonal.

    ``P_r`` is multilinear in the edge probabilities, so ``dP_r / dp_e = P_r(e present) -
    P_r(e absent)``, whatever the current ``p_e``. Uncertain edges get it from one reverse pass
    over the diagram (:meth:`RobustnessDiagram.gradient`). An edge fixed at 0 or 1 is not a
    variable of that diagram; its derivative is the difference between the diagram with the
    edge fixed the other way and the current value (one extra, cached, build per fixed edge).
    Exact only (no node budget): slow past n = 6 with most edges uncertain.
    """
    arr = validate_probabilities(P)
    n = arr.shape[0]
    r, s = validate_rs(r, s, n)
    diagram = diagram_for(arr, r, s, backend=backend)
    grad = diagram.gradient(arr)
    base = float(diagram.probability(arr))
    fixed = np.argwhere((edge_pattern(arr) != -1) & ~np.eye(n, dtype=bool))
    for u, v in fixed:
        flipped = arr.copy()
        flipped[u, v] = 1.0 - arr[u, v]
        other = float(diagram_for(flipped, r, s, backend=backend).probability(flipped))
        grad[u, v] = base - other if arr[u, v] == 1.0 else other - base
    return grad
