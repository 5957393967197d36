"""Do no harm: the fused map stays, cell by cell, inside the trimmed hull of honest maps.

Robot i has its own map o (its own and the pilot readings) and, for every peer j it holds
readings of, the *single-peer map* m_j: the GP of its own data and j's readings alone. At a cell
x, ``o(x)`` and the ``m_j(x)`` of the honest peers are maps of honest data only; the ``m_j(x)``
of the attackers are arbitrary. With at most ``b`` attackers among the peers (``b``, the
*budget*, is F less the peers convicted), sort the n values ``V(x) = {o(x)} + {m_j(x)}`` (a peer
without readings counts as ``o(x)``) and let

    U(x) = the (b + 1)-th largest of V(x),    L(x) = the (b + 1)-th smallest of V(x).

The fused map is the proposal (the GP of the pooled peers, :mod:`.screening`) clipped into
``[min(L, U), max(L, U)]``; with ``b = 0`` it is the proposal itself.

Theorem (proved in docs/fusion.md). If at most b of the n - 1 peers are attackers and
n >= 2b + 1, then at every cell, whatever the attackers sent,

    min_{m in M_H} m(x) <= fused(x) <= max_{m in M_H} m(x),   M_H = {o} + {m_j : j honest},

and so ``|fused(x) - f(x)| <= max_{m in M_H} |m(x) - f(x)|`` for any field f: the fused map is
nowhere worse than the worst map robot i could have built from its own data and *one* honest
peer's. Proof: at most b values of V(x) are an attacker's, so at most b values exceed
``max M_H(x)`` and the (b + 1)-th largest U(x) does not; at least n - b >= b + 1 values are
honest, so at least b + 1 values are >= ``min M_H(x)`` and so is U(x). The same holds for L(x)
by symmetry, and a clip into an interval between two points of ``[min M_H, max M_H]`` stays in
it. With b = 0 every peer not convicted is honest and the proposal is a GP of honest data.

What it costs: a shift of the map that only one source supports (a region only one peer sensed)
is trimmed away whenever b >= 1, whoever that source is; an informative value survives where
b + 1 sources agree on it, which is what redundancy-aware planning (:mod:`rmipp.planning.
redundancy`) provides. The rule is W-MSR's trimming (LeBlanc et al., IEEE JSAC 2013) applied to
a clip rather than to an average, over maps that each already contain the robot's own data.
Cost: n - 1 GP solves and a sort of n values per cell, polynomial in F and n.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["clip_to_hull", "trimmed_hull"]


def trimmed_hull(
    own: ArrayLike, peers: ArrayLike, budget: int
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``(lo, hi)`` at every cell: ``min(L, U)`` and ``max(L, U)`` of the module docstring.

    Parameters
    ----------
    own : (N,) the robot's own map.
    peers : (p, N) the single-peer maps (own data + one peer's readings), one row per peer.
    budget : b, the attackers that may be among the peers (>= 0, with p + 1 >= 2 b + 1).
    """
    o = np.asarray(own, dtype=float).ravel()
    m = np.asarray(peers, dtype=float).reshape(-1, o.size)
    if int(budget) != budget or budget < 0:
        raise ValueError(f"budget={budget!r}: expected a non-negative integer")
    values = np.sort(np.vstack([o, m]), axis=0)
    n = values.shape[0]
    if n < 2 * budget + 1:
        raise ValueError(f"{n} maps cannot outvote budget = {budget} attackers "
                         f"(expected at least 2 budget + 1 = {2 * budget + 1})")
    low, high = values[budget], values[n - 1 - budget]
    return np.minimum(low, high), np.maximum(low, high)


def clip_to_hull(
    proposal: ArrayLike,
    variance: ArrayLike,
    own: ArrayLike,
    peers: ArrayLike,
    budget: int,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]]:
    """The fused map: ``proposal`` clipped into the trimmed hull (module docstring).

    Returns
    -------
    mean : (N,) the clipped map (the proposal itself when ``budget == 0``).
    variance : (N,) the proposal's variance plus the square of the clip's move (the clip moves
        the mean away from where the proposal's data put it, so its variance is widened by the
        distance moved).
    clipped : (N,) bool, where the clip moved the mean.
    """
    mu = np.asarray(proposal, dtype=float).ravel()
    var = np.asarray(variance, dtype=float).ravel()
    if budget == 0:
        return mu.copy(), var.copy(), np.zeros(mu.size, dtype=bool)
    lo, hi = trimmed_hull(own, peers, budget)
    out = np.clip(mu, lo, hi)
    moved = out - mu
    return out, var + moved**2, moved != 0
