"""Colours, shapes and array checks shared by the recorder, its scene and its layout."""

from __future__ import annotations

import functools

import numpy as np

__all__ = [
    "AREA",
    "BLOCKED",
    "COMM_ROUND_STRIDE",
    "FREE",
    "LEVELS",
    "LEVEL_ALIASES",
    "MAP_BLOCKED",
    "MEETING",
    "PALETTE",
    "RED",
    "SUBAREA",
    "TEAM",
    "Z_GRID",
    "Z_MEAS",
    "Z_PLAN",
    "Z_TRAIL",
    "check_array",
    "colour_map",
    "rect",
    "yaw_quaternions",
]

LEVELS = {"TRACE", "DEBUG", "INFO", "WARN", "ERROR", "CRITICAL"}
LEVEL_ALIASES = {"WARNING": "WARN", "FATAL": "CRITICAL"}
RED = np.array([230, 45, 45], dtype=np.uint8)
# Colours of honest robots, bright on the dark background: no red (attacked robots), no yellow
# (meetings), no grey (areas) and no brown.
PALETTE = np.array(
    [
        [80, 170, 255],
        [255, 150, 40],
        [70, 210, 100],
        [190, 130, 255],
        [255, 110, 200],
        [40, 220, 220],
        [170, 230, 60],
        [130, 140, 255],
        [255, 190, 150],
    ],
    dtype=np.uint8,
)
TEAM = np.array([225, 225, 225], dtype=np.uint8)  # team series: light grey, not black
MEETING = np.array([255, 225, 40], dtype=np.uint8)
AREA, SUBAREA = np.array([150, 150, 150], np.uint8), np.array([85, 85, 85], np.uint8)
FREE, BLOCKED = np.array([95, 95, 95], np.uint8), np.array([120, 30, 30], np.uint8)
MAP_BLOCKED = np.array([90, 90, 90], dtype=np.uint8)
Z_GRID, Z_TRAIL, Z_PLAN, Z_MEAS = 0.01, 0.02, 0.03, 0.05
#: Stride of the ``comm_round`` timeline between meetings: round k of meeting m is 1000 m + k.
COMM_ROUND_STRIDE = 1000


@functools.cache
def _lut(name: str) -> np.ndarray:
    from matplotlib import colormaps  # imported on first use: keeps `import sim` light

    return (colormaps[name](np.linspace(0.0, 1.0, 256))[:, :3] * 255).round().astype(np.uint8)


def colour_map(values: np.ndarray, lo: float, hi: float, cmap: str = "viridis") -> np.ndarray:
    """Map values to (k, 3) uint8 colours; values outside [lo, hi] are clipped."""
    span = hi - lo if hi > lo else 1.0
    x = np.clip((np.asarray(values, dtype=float) - lo) / span, 0.0, 1.0)
    return _lut(cmap)[np.nan_to_num(x * 255.0).astype(np.intp)]


def rect(points: np.ndarray, half: float, z: float) -> np.ndarray:
    """Closed (5, 3) outline of the bounding box of cell centres grown by half a cell."""
    lo, hi = points.min(axis=0) - half, points.max(axis=0) + half
    xs = [lo[0], hi[0], hi[0], lo[0], lo[0]]
    ys = [lo[1], lo[1], hi[1], hi[1], lo[1]]
    return np.column_stack([xs, ys, np.full(5, z)])


def yaw_quaternions(yaw: np.ndarray) -> np.ndarray:
    """(k, 4) xyzw quaternions of rotations by ``yaw`` about +z."""
    half = 0.5 * np.asarray(yaw, dtype=float)
    zero = np.zeros_like(half)
    return np.column_stack([zero, zero, np.sin(half), np.cos(half)])


def check_array(name: str, value: object, shape: tuple[int | None, ...]) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.ndim != len(shape) or any(
        s is not None and s != a for s, a in zip(shape, arr.shape, strict=True)
    ):
        want = "(" + ", ".join("k" if s is None else str(s) for s in shape) + ")"
        raise ValueError(f"{name} has shape {arr.shape}; expected {want}")
    return arr
