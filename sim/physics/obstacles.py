"""Static box obstacles and the analytic point-in-footprint test, without a physics client.

:class:`Box` describes an obstacle standing on the ground; :func:`obstacle_mask` tells which
points lie in (or near) a footprint. Both are pure geometry, used by the scenario's occupancy
grid and the planners as well as by :class:`rmipp.sim.physics.world.World` (which re-exports
them), so that nothing here loads PyBullet.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rmipp.sim.physics.geometry import as_points

__all__ = ["Box", "finite_pair", "obstacle_mask"]


def finite_pair(value: object, name: str) -> tuple[float, float]:
    """``value`` as two finite floats, or ValueError naming ``name``."""
    arr = np.asarray(value, dtype=float)
    if arr.shape != (2,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be two finite numbers, got {value!r}")
    return float(arr[0]), float(arr[1])


@dataclass(frozen=True)
class Box:
    """A static box obstacle standing on the ground.

    Parameters
    ----------
    centre : (x, y)
        Centre of the footprint (m).
    half_extents : (hx, hy)
        Half sizes of the footprint along the box's own axes (m), both > 0.
    height : float
        Height of the box (m), > 0. Its bottom is on the ground (z = 0).
    yaw : float
        Rotation of the box about the vertical axis (rad), counter-clockwise.
    """

    centre: tuple[float, float]
    half_extents: tuple[float, float]
    height: float = 1.0
    yaw: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "centre", finite_pair(self.centre, "Box centre"))
        half = finite_pair(self.half_extents, "Box half_extents")
        if min(half) <= 0.0:
            raise ValueError(f"Box half_extents must be > 0, got {self.half_extents!r}")
        object.__setattr__(self, "half_extents", half)
        height = float(self.height)
        if not math.isfinite(height) or height <= 0.0:
            raise ValueError(f"Box height must be a finite number > 0, got {self.height!r}")
        object.__setattr__(self, "height", height)
        yaw = float(self.yaw)
        if not math.isfinite(yaw):
            raise ValueError(f"Box yaw must be finite (radians), got {self.yaw!r}")
        object.__setattr__(self, "yaw", yaw)

    def corners(self) -> NDArray[np.float64]:
        """Footprint corners, counter-clockwise, shape (4, 2)."""
        hx, hy = self.half_extents
        local = np.array([[hx, hy], [-hx, hy], [-hx, -hy], [hx, -hy]])
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        rot = np.array([[c, -s], [s, c]])
        return local @ rot.T + np.asarray(self.centre)


def obstacle_mask(
    points: ArrayLike, obstacles: Sequence[Box], clearance: float = 0.0
) -> NDArray[np.bool_]:
    """Which points lie inside, or within ``clearance`` of, any box footprint.

    Pure geometry (no PyBullet): each point is rotated into the box frame, its distance to
    the axis-aligned rectangle is ``hypot(max(|u| - hx, 0), max(|v| - hy, 0))``, and the
    point is masked when that distance is ``<= clearance`` (the exact Minkowski sum of the
    footprint with a disc, rounded corners). Points on the boundary count as inside.

    Parameters
    ----------
    points : array (k, 2)
    obstacles : sequence of Box
    clearance : float, >= 0

    Returns
    -------
    ndarray of bool, shape (k,)
    """
    pts = as_points(points, "points", allow_single=False)
    clearance = float(clearance)
    if not math.isfinite(clearance) or clearance < 0.0:
        raise ValueError(f"clearance must be a finite number >= 0, got {clearance!r}")
    mask = np.zeros(len(pts), dtype=bool)
    for box in obstacles:
        if not isinstance(box, Box):
            raise ValueError(f"obstacles must be Box instances, got {box!r}")
        d = pts - np.asarray(box.centre)
        c, s = math.cos(box.yaw), math.sin(box.yaw)
        u = np.abs(c * d[:, 0] + s * d[:, 1]) - box.half_extents[0]
        v = np.abs(-s * d[:, 0] + c * d[:, 1]) - box.half_extents[1]
        dist2 = np.maximum(u, 0.0) ** 2 + np.maximum(v, 0.0) ** 2
        mask |= dist2 <= clearance * clearance
    return mask
