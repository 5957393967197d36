"""Per-location W-MSR on the robots' predicted maps: the resilient baseline that fails.

The obvious resilient fusion runs W-MSR (LeBlanc et al. 2013) on every cell's predicted mean:
each robot trims the F largest and F smallest of its neighbours' values at that cell (those
beyond its own) and averages the rest. It is resilient, and it destroys exactly what fusion is
for: in an exploration mission a cell is sensed by about one robot, so at most cells one robot
holds the informative value (the field) and the others hold their prior-like predictions near
zero. The informative value is an extreme of the n values and is trimmed whenever it lies on the
far side of at least F others; the consensus settles among the uninformed values. The paper
(Section IV, Remark 1) names this as the reason it does not share readings.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rmipp.resilience.consensus import wmsr_step

__all__ = ["pointwise_wmsr"]


def pointwise_wmsr(
    means: ArrayLike,
    variances: ArrayLike,
    adjacency: ArrayLike,
    F: int,
    *,
    attacked: ArrayLike | None = None,
    iterations: int = 50,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """W-MSR on every cell of every robot's map at once (the baseline).

    Parameters
    ----------
    means, variances : (n, N) each robot's predicted mean and variance at the N cells.
    adjacency : (n, n) the meeting's communication graph (``adjacency[j, i]``: i hears j).
    F : values trimmed on each side (F-total bound).
    attacked : (n,) bool; compromised robots keep broadcasting their own maps (they do not
        update). Default: nobody.
    iterations : W-MSR rounds.

    Returns
    -------
    means, variances : (n, N) after the rounds (the variances go through the same W-MSR).
    """
    mu = np.array(means, dtype=float)
    var = np.array(variances, dtype=float)
    if mu.ndim != 2 or mu.shape != var.shape:
        raise ValueError(f"means {mu.shape} and variances {var.shape}: expected one (n, N) shape")
    if int(iterations) != iterations or iterations < 0:
        raise ValueError(f"iterations={iterations!r}: expected a non-negative integer")
    bad = (np.zeros(mu.shape[0], bool) if attacked is None
           else np.asarray(attacked, dtype=bool).ravel())
    if bad.shape != (mu.shape[0],):
        raise ValueError(f"attacked has shape {bad.shape}: expected ({mu.shape[0]},)")
    state = np.concatenate([mu, var], axis=1)
    fixed = state[bad].copy()
    for _ in range(int(iterations)):
        state = wmsr_step(state, adjacency, F)
        state[bad] = fixed
    n_cells = mu.shape[1]
    return state[:, :n_cells], np.maximum(state[:, n_cells:], 0.0)
