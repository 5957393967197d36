"""Which blocks a robot may use at all: readings bound to where and when their sender was.

In the sequential planner (paper Sec. III-D, Alg. 1 l. 15-16) every robot announces its path for
the coming area to the robots after it, and the team meets at the end of every area; so every
robot knows, for every peer and area, the cells that peer said it would sense. An honest robot
measures only along its own announced path (at the path's waypoints, tagged with its estimated
position), and the block it signs at meeting k holds only the readings of area k. A block is
therefore *admissible* only if every one of its readings lies within ``tolerance`` metres of
its originator's announced plan for the block's area; a block that is not is signed proof that
its originator is faulty (an honest robot never signs one, as long as its localisation error
stays below the tolerance), and so are two versions of one block
(:func:`rmipp.planning.fusion.exchange.equivocators`). Readings fabricated at another robot's
positions (the ``"frame"`` attack) are rejected here unless they lie near the attacker's own
path, and a block cannot carry readings of another area (its time window).

Robots that failed or got stuck sense a prefix of their plan; that stays admissible.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["inadmissible", "plan_distance"]


def plan_distance(positions: ArrayLike, plan: ArrayLike) -> NDArray[np.float64]:
    """Distance from every reading position (k, 2) to the nearest point of a plan (p, 2).

    An empty plan is infinitely far from everything.
    """
    x = np.asarray(positions, dtype=float).reshape(-1, 2)
    p = np.asarray(plan, dtype=float).reshape(-1, 2)
    if p.shape[0] == 0:
        return np.full(x.shape[0], np.inf)
    d2 = ((x[:, None, :] - p[None, :, :]) ** 2).sum(-1)
    return np.sqrt(d2.min(axis=1))


def inadmissible(
    blocks: Mapping[tuple[int, int], ArrayLike],
    plans: Mapping[tuple[int, int], ArrayLike],
    tolerance: float,
) -> set[int]:
    """Originators of blocks with a reading farther than ``tolerance`` from their plan.

    Parameters
    ----------
    blocks : the positions (k, 2) of every block, by (originator, meeting = area).
    plans : the announced plan (p, 2) of every (robot, area); a block whose area has no
        announced plan of its originator is inadmissible.
    tolerance : metres (> 0).

    Returns
    -------
    set of int
        The originators convicted by their own blocks.
    """
    if not tolerance > 0:
        raise ValueError(f"tolerance={tolerance!r}: expected a distance > 0 in metres")
    bad = set()
    for (origin, area), x in blocks.items():
        plan = plans.get((origin, area))
        if plan is None or np.any(plan_distance(x, plan) > tolerance):
            bad.add(int(origin))
    return bad
