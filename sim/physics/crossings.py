"""Obstacles crossed by straight segments, in numpy (the multi-wall count without PyBullet).

The COST 231 multi-wall model charges a loss per wall a radio link crosses
(:class:`rmipp.sim.physics.radio.RadioModel`). The world counts walls by casting rays in
PyBullet (:meth:`rmipp.sim.physics.world.World.count_obstacles`); scenario validation needs the
same count without starting the engine. For a box footprint (a rectangle rotated by its yaw) the
segment ``a + t (b - a)``, ``t in [0, 1]``, is mapped into the box frame and clipped against
the two slabs ``|u| <= hx``, ``|v| <= hy`` (the slab method of Kay and Kajiya, "Ray tracing
complex scenes", SIGGRAPH 1986; Liang and Barsky, 1984): it crosses the box when the clipped
interval is not empty. As for the rays, only boxes taller than ``ray_height`` count, a segment
with an end inside a box counts it, and each box counts once. A segment that only touches a box
(along a face, through a corner: it runs at most :data:`GRAZE` through the interior) does not
count it. Bullet decides such tangent segments by its numerics (it skips some that run along a
face and counts some that touch a corner); the shipped layouts put walls on cell centres, so
that 0.3-1 % of the links between cell centres are tangent to a wall's end. Every other segment
gets Bullet's count (the tests: random segments, and tangent ones bracketed by the counts of
the boxes shrunk and grown by a micrometre).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rmipp.sim.physics.geometry import as_points
from rmipp.sim.physics.obstacles import Box

__all__ = ["GRAZE", "count_crossings"]

#: A segment counts a box when it runs more than this (m) through the box's interior: one
#: that only touches a face, an edge or a corner does not (as Bullet's rays, which see the
#: walls between cell centres that line up with a wall's end).
GRAZE = 1e-9


def count_crossings(
    a: ArrayLike, b: ArrayLike, boxes: Sequence[Box], *, ray_height: float = 0.5
) -> NDArray[np.int64]:
    """Number of boxes (taller than ``ray_height``) that each segment ``a[i] -> b[i]`` meets.

    Parameters
    ----------
    a, b : array (k, 2)
        Segment endpoints (m).
    boxes : sequence of Box
    ray_height : float
        Height of the segments (the world's ``ray_height``, default 0.5 m).

    Returns
    -------
    ndarray of int64, shape (k,)
    """
    pa = as_points(a, "a", allow_single=False)
    pb = as_points(b, "b", allow_single=False)
    if pa.shape != pb.shape:
        raise ValueError(f"a and b must hold as many points, got {len(pa)} and {len(pb)}")
    count = np.zeros(len(pa), dtype=np.int64)
    for box in boxes:
        if not isinstance(box, Box):
            raise ValueError(f"boxes must be Box instances, got {box!r}")
        if box.height <= ray_height:
            continue
        c, s = math.cos(box.yaw), math.sin(box.yaw)
        rot = np.array([[c, -s], [s, c]])  # world -> box frame: [u, v] = d @ rot
        start = (pa - np.asarray(box.centre)) @ rot
        step = (pb - pa) @ rot
        lo = np.zeros(len(pa))
        hi = np.ones(len(pa))
        inside = np.ones(len(pa), dtype=bool)
        for axis, half in enumerate(box.half_extents):
            p, d = start[:, axis], step[:, axis]
            flat = d == 0.0
            inside &= ~flat | (np.abs(p) < half - GRAZE)
            with np.errstate(divide="ignore", invalid="ignore"):
                t1, t2 = (-half - p) / d, (half - p) / d
            enter = np.where(flat, -np.inf, np.minimum(t1, t2))
            leave = np.where(flat, np.inf, np.maximum(t1, t2))
            lo, hi = np.maximum(lo, enter), np.minimum(hi, leave)
        length = np.hypot(step[:, 0], step[:, 1])
        count += inside & (((hi - lo) * length > GRAZE) | ((length == 0.0) & (lo <= hi)))
    return count
