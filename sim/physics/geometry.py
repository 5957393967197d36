"""Geometry in the world's plane (metres, radians): point-array validation, angle wrapping."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["as_points", "wrap_angle"]


def as_points(
    points: ArrayLike, name: str = "points", *, allow_single: bool = True
) -> NDArray[np.float64]:
    """``points`` as a finite float array of shape (k, 2).

    A single point ``(x, y)`` becomes shape (1, 2) when ``allow_single``. Anything else raises
    ValueError naming ``name`` and the shape it got.
    """
    arr = np.asarray(points, dtype=float)
    if allow_single and arr.shape == (2,):
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise ValueError(f"{name} must have shape (k, 2), got {np.shape(points)}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite")
    return arr


def wrap_angle(angle: ArrayLike) -> NDArray[np.float64] | float:
    """Wrap angles to [-pi, pi)."""
    if isinstance(angle, (float, int)):  # fast scalar path (also numpy float64)
        return (float(angle) + math.pi) % (2.0 * math.pi) - math.pi
    wrapped = (np.asarray(angle, dtype=float) + math.pi) % (2.0 * math.pi) - math.pi
    return float(wrapped) if np.ndim(wrapped) == 0 else wrapped
