"""Expected number of communication rounds until the union of realised graphs is robust.

The paper's ``#_t`` (Section IV, Table II): at a meeting the robots retry independent
communication rounds until the union of the graphs realised so far is (r, s)-robust, the union
criterion of Saldana, Prorok, Sundaram, Campos, Kumar, "Resilient consensus for time-varying
networks of dynamic agents", ACC 2017. Computed exactly by re-evaluating one
:class:`rmipp.resilience.diagram.RobustnessDiagram` for every number of rounds, or by Monte Carlo
(:func:`rmipp.resilience.montecarlo.simulate_rounds`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from rmipp.resilience.diagram import Method, check_method, select_diagram, validate_probabilities
from rmipp.resilience.montecarlo import Progress, check_samples, simulate_rounds
from rmipp.resilience.robustness import is_rs_robust, validate_rs

__all__ = ["ExpectedRounds", "expected_rounds"]


@dataclass(frozen=True)
class ExpectedRounds:
    """Expected number of rounds until the union of realised graphs is (r, s)-robust.

    Attributes
    ----------
    value : float
        ``E[min(T, max_rounds)]``; ``inf`` when robustness is impossible (``possible`` False).
        Equal to ``E[T]`` up to the stopping tolerance when ``truncated`` is False; a lower bound
        on ``E[T]`` when it is True.
    stderr : float
        Standard error of ``value`` (0 when exact).
    method : str
        ``"exact"`` or ``"monte_carlo"``.
    max_rounds : int
        The cap on the number of rounds.
    truncated : bool
        True when the union after ``max_rounds`` rounds still fails with probability above the
        tolerance (``tail``): the rounds past the cap are not counted.
    tail : float
        Probability that the union of ``max_rounds`` rounds is not robust (exact), or the
        fraction of simulated runs not robust by then.
    possible : bool
        False when even the union of infinitely many rounds (every edge with ``p > 0`` present)
        is not robust.
    """

    value: float
    stderr: float
    method: str
    max_rounds: int
    truncated: bool
    tail: float
    possible: bool = True


def _check_rounds(max_rounds: int) -> int:
    if isinstance(max_rounds, bool) or not isinstance(max_rounds, int | np.integer):
        raise ValueError(f"max_rounds must be a positive integer, got {max_rounds!r}")
    if max_rounds < 1:
        raise ValueError(f"max_rounds must be >= 1, got {max_rounds}")
    return int(max_rounds)


def expected_rounds(
    P: ArrayLike,
    r: int,
    s: int,
    *,
    method: Method = "auto",
    max_rounds: int = 1000,
    samples: int = 10_000,
    seed: int | np.random.Generator | None = None,
    tol: float = 1e-12,
    node_budget: int | None = None,
    backend: str = "auto",
    progress: Progress | None = None,
) -> ExpectedRounds:
    """Expected number of i.i.d. rounds ``T`` until the union of realised graphs is robust.

    The paper's ``#_t`` (Section IV): robots retry communication rounds until the union of the
    graphs realised so far is (r, s)-robust (the union criterion of Saldana et al. 2017). Rounds
    are independent draws of the random digraph ``P``, so the union of k rounds is the random
    digraph with edge probabilities ``1 - (1 - P)**k`` and

        E[T] = sum_{k >= 0} Pr[union of k rounds not robust]    (the k = 0 term is 1).

    Parameters
    ----------
    P, r, s
        As in :func:`rmipp.resilience.probability.probability_rs_robust`.
    method : {"auto", "exact", "monte_carlo"}
        ``exact`` re-evaluates one :class:`RobustnessDiagram` (the fixed-edge pattern does not
        change with k) for k = 1, 2, ... until a term drops below ``tol``; ``monte_carlo``
        simulates ``samples`` independent runs of rounds; ``auto`` as in
        :func:`rmipp.resilience.probability.probability_rs_robust`.
    max_rounds : int
        Explicit cap. Rounds past it are not counted: ``value`` is ``E[min(T, max_rounds)]``, the
        result says ``truncated`` and gives the ``tail`` probability of not being robust after
        ``max_rounds`` rounds. When the sum stops at ``tol`` before the cap, ``value`` is ``E[T]``
        up to the neglected terms (each below ``tol`` and non-increasing).
    samples, seed
        Number of simulated runs and their randomness (Monte Carlo).
    tol : float
        Stopping tolerance of the exact sum.
    progress : callable, optional
        ``progress(finished runs, samples)`` after every simulated round (Monte Carlo).

    Returns
    -------
    ExpectedRounds
        ``value = inf`` (``possible=False``) when the graph of all edges with ``p > 0``, the
        limit of the union, is not robust: no number of rounds suffices.
    """
    arr = validate_probabilities(P)
    n = arr.shape[0]
    r, s = validate_rs(r, s, n)
    check_method(method)
    max_rounds = _check_rounds(max_rounds)
    if not is_rs_robust(arr > 0, r, s):
        return ExpectedRounds(math.inf, 0.0, "exact", max_rounds, False, 1.0, possible=False)
    diagram = select_diagram(arr, r, s, method, node_budget, backend)
    if diagram is not None:
        total, k, term, batch = 1.0, 1, 1.0, 16
        while k < max_rounds and term >= tol:
            ks = np.arange(k, min(k + batch, max_rounds))
            stack = 1.0 - (1.0 - arr[None]) ** ks[:, None, None]
            terms = np.clip(1.0 - diagram.probability(stack), 0.0, 1.0)
            for t in terms:
                term = float(t)
                if term < tol:
                    break
                total += term
                k += 1
            batch = min(2 * batch, 256)
        if term >= tol:  # stopped at the cap: the tail is the next term
            last = 1.0 - (1.0 - arr) ** max_rounds
            term = float(np.clip(1.0 - diagram.probability(last), 0.0, 1.0))
        truncated = k >= max_rounds and term >= tol
        return ExpectedRounds(
            total, 0.0, "exact", max_rounds, truncated, term if truncated else max(term, 0.0)
        )
    samples = check_samples(samples)
    rounds, unfinished = simulate_rounds(
        arr, r, s, samples, max_rounds, np.random.default_rng(seed), progress
    )
    tail = unfinished / samples
    stderr = float(rounds.std(ddof=1) / math.sqrt(samples)) if samples > 1 else math.nan
    return ExpectedRounds(
        float(rounds.mean()), stderr, "monte_carlo", max_rounds, unfinished > 0, tail
    )
