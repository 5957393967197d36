"""An attacker designed against the screening of :mod:`.screening`.

The attacker is omniscient: it knows the true field, every honest reading, the hyperparameters
the honest robots screen with, the threshold tau and the test. It reports its true readings plus
an offset ``c v`` (``v`` a fixed shape over its reading locations) and picks the scale c as large
as it can while the statistics the screening decides on stay below ``(1 - margin) tau`` at every
honest robot: each attacker against the robot's anchor alone (so that it is neither convicted
nor rejected at the start of the growth) and against the anchor and all honest peers (so that
it is admitted at the end of it), and the colluding attackers together against the latter.
These are 2 n_a + 1 tests per honest robot (the growth's intermediate sets are not all
covered: the caller checks the outcome with the real screening and shrinks c if needed).

Two shapes are offered (the attacker takes the one that moves the honest maps most):

- ``"unverifiable"``: ``v_k = var_H(x_k) / s^2``, the honest team's posterior variance at its
  reading locations: it lies most where no honest robot can check ("small consistent offsets
  just under the threshold", placed where they are least visible);
- ``"constant"``: ``v = 1``, the plain bias.

Since the GP mean is linear in the data, every statistic is ``|D0(x) + c D1(x)| / sd(x)`` with
D0 from the true readings and D1 from the shape alone, so the largest admissible c is found
exactly, cell by cell (no search).
"""

from __future__ import annotations

from collections.abc import Hashable, Mapping, Sequence

import numpy as np
from numpy.typing import NDArray

from rmipp.planning.fusion.gain import GainCache, Source
from rmipp.planning.fusion.screening import EPS
from rmipp.planning.gp import condition

__all__ = ["SHAPES", "attack_shape", "subthreshold_scale"]

SHAPES = ("unverifiable", "constant")

#: A robot's view: (anchor sources, peers by key, offset shape by attacker key). The attackers'
#: sources hold the values they would report honestly.
View = tuple[Sequence[Source], Mapping[Hashable, Source], Mapping[Hashable, NDArray[np.float64]]]


def attack_shape(
    shape: str, honest: Sequence[Source], locations: NDArray[np.float64], cache: GainCache
) -> NDArray[np.float64]:
    """The offset shape v at the attacker's reading ``locations`` (module docstring)."""
    x = np.asarray(locations, dtype=float).reshape(-1, 2)
    if shape == "constant":
        return np.ones(x.shape[0])
    if shape != "unverifiable":
        raise ValueError(f"shape={shape!r}: expected one of {SHAPES}")
    xs = [s.x for s in honest if s.size]
    ys = [s.y for s in honest if s.size]
    h = cache.hyper
    if not xs:
        return np.ones(x.shape[0])
    post = condition(np.concatenate(xs), np.concatenate(ys), h)
    return post.variance(x) / h.signal**2


def _upper(d0: NDArray, d1: NDArray, bound: NDArray, sign: float) -> float:
    """Largest c >= 0 with |d0 + sign c d1| <= bound everywhere (0 if violated at c = 0)."""
    if np.any(np.abs(d0) > bound):
        return 0.0
    slope = sign * d1
    with np.errstate(divide="ignore", invalid="ignore"):
        up = np.where(slope > 0, (bound - d0) / slope, np.where(slope < 0, (-bound - d0) / slope,
                                                                 np.inf))
    return float(np.min(up)) if up.size else float("inf")


def subthreshold_scale(
    cache: GainCache,
    views: Sequence[View],
    attackers: Sequence[Hashable],
    tau: float,
    margin: float = 0.02,
) -> float:
    """The signed scale c of the largest offset ``c * direction`` the screening admits.

    Parameters
    ----------
    cache : gains at the cells under the screening hyperparameters.
    views : every honest robot's (anchor, peers, shape) as it screens; the attackers' sources
        hold their honest values, the shape gives v per attacker key (one value per reading).
    attackers : the keys of the attackers' sources.
    tau : the screening's growth threshold (the conviction threshold is larger).
    margin : relative safety margin below tau (keeps every statistic strictly inside).

    Returns
    -------
    float
        c with the larger magnitude of the positive and negative admissible scales (0 when
        even the truthful readings fail a test).
    """
    bound_tau = (1.0 - margin) * tau
    best = {1.0: np.inf, -1.0: np.inf}
    bad = set(attackers)
    for anchor, peers, direction in views:
        vals0 = {s.key: s.y for s in [*anchor, *peers.values()]}
        vals1 = {s.key: np.zeros(s.size) for s in [*anchor, *peers.values()]}
        vals1.update({k: direction[k] for k in bad if k in peers})
        honest = [peers[k] for k in sorted(peers, key=repr) if k not in bad]
        mine = [peers[k] for k in sorted(peers, key=repr) if k in bad]
        tests = [(list(anchor), [a]) for a in mine]
        tests += [([*anchor, *honest], [a]) for a in mine]
        if len(mine) > 1:
            tests.append(([*anchor, *honest], mine))
        for rest, extra in tests:
            step = cache.conditional(rest, extra)
            d0, d1 = step.change(vals0), step.change(vals1)
            sd = np.sqrt(step.reduction + EPS * cache.hyper.signal**2)
            for sign in (1.0, -1.0):
                best[sign] = min(best[sign], _upper(d0, d1, bound_tau * sd, sign))
    up, down = best[1.0], best[-1.0]
    if not np.isfinite(up) and not np.isfinite(down):
        return 0.0
    return float(up) if up >= down else -float(down)
