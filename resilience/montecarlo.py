"""Monte Carlo estimates on random digraphs with independent edges.

Graphs are sampled edge by edge, ``A[u, v] = U[u, v] < P[u, v]`` with uniform ``U`` (the paper's
Assumption 1), and checked all at once with the vectorised exact checker
:func:`rmipp.resilience.robustness.is_rs_robust`. :func:`estimate_probability` estimates ``P_r``
(the paper's eq. 6) with its standard error; :func:`simulate_rounds` draws independent
communication rounds until the union of the realised graphs is robust (the paper's ``#_t``,
Section IV; union criterion of Saldana et al., ACC 2017).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator

import numpy as np
from numpy.typing import NDArray

from rmipp.resilience.robustness import is_rs_robust

__all__ = ["check_samples", "estimate_probability", "sample_chunks", "simulate_rounds"]

#: Graphs per Monte Carlo chunk (bounds the memory of one sampled stack).
CHUNK = 1 << 15

Progress = Callable[[int, int], None]
"""``progress(done, total)``: called as sampling advances (for a progress bar)."""


def check_samples(samples: int) -> int:
    """Return ``samples`` as an int, or raise ValueError unless it is a positive integer."""
    if isinstance(samples, bool) or not isinstance(samples, int | np.integer) or samples < 1:
        raise ValueError(f"samples must be a positive integer, got {samples!r}")
    return int(samples)


def sample_chunks(
    P: NDArray[np.float64], samples: int, rng: np.random.Generator
) -> Iterator[NDArray[np.bool_]]:
    """``samples`` graphs drawn from ``P``, in stacks of at most :data:`CHUNK` graphs."""
    n = P.shape[0]
    for start in range(0, samples, CHUNK):
        m = min(CHUNK, samples - start)
        yield rng.random((m, n, n)) < P


def estimate_probability(
    P: NDArray[np.float64],
    r: int,
    s: int,
    samples: int,
    rng: np.random.Generator,
    progress: Progress | None = None,
) -> tuple[float, float]:
    """``(p, stderr)``: the fraction of ``samples`` graphs that are (r, s)-robust.

    ``stderr = sqrt(p (1 - p) / samples)``. ``P`` must be validated
    (:func:`rmipp.resilience.diagram.validate_probabilities`).
    """
    hits = done = 0
    for g in sample_chunks(P, samples, rng):
        hits += int(np.count_nonzero(is_rs_robust(g, r, s)))
        done += g.shape[0]
        if progress is not None:
            progress(done, samples)
    p = hits / samples
    return p, math.sqrt(p * (1.0 - p) / samples)


def simulate_rounds(
    P: NDArray[np.float64],
    r: int,
    s: int,
    samples: int,
    max_rounds: int,
    rng: np.random.Generator,
    progress: Progress | None = None,
) -> tuple[NDArray[np.int64], int]:
    """Rounds until the union is robust in ``samples`` independent runs, capped at ``max_rounds``.

    Returns the rounds of every run (``max_rounds`` for a run not robust by then) and the number
    of such unfinished runs. ``progress(finished runs, samples)`` after every round.
    """
    n = P.shape[0]
    rounds = np.full(samples, max_rounds, dtype=np.int64)
    union = np.zeros((samples, n, n), dtype=bool)
    active = np.arange(samples)
    for k in range(1, max_rounds + 1):
        union[active] |= rng.random((active.size, n, n)) < P
        done = is_rs_robust(union[active], r, s)
        rounds[active[done]] = k
        active = active[~done]
        if progress is not None:
            progress(samples - int(active.size), samples)
        if active.size == 0:
            break
    return rounds, int(active.size)
