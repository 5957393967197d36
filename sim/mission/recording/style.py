"""Colours, shapes and array checks shared by the recorder, its scene and its layout."""

from __future__ import annotations

import functools

import numpy as np

__all__ = [
    "AREA",
    "BLOCKED",
    "COMM_ROUND_STRIDE",
    "FLAT",
    "FLOOR",
    "FREE",
    "LABEL",
    "LEVELS",
    "LEVEL_ALIASES",
    "MAP_BLOCKED",
    "MEETING",
    "OBSTACLE",
    "PALETTE",
    "RED",
    "SUBAREA",
    "TEAM",
    "Z_GRID",
    "Z_MEAS",
    "Z_PLAN",
    "Z_TRAIL",
    "check_array",
    "colour_bar",
    "colour_map",
    "rect",
    "yaw_quaternions",
]

LEVELS = {"TRACE", "DEBUG", "INFO", "WARN", "ERROR", "CRITICAL"}
LEVEL_ALIASES = {"WARNING": "WARN", "FATAL": "CRITICAL"}
RED = np.array([215, 30, 30], dtype=np.uint8)  # attacked robots and their readings only
#: One colour per robot *index*, the same in every recording (robot i is always PALETTE[i]),
#: whether or not it is attacked (attacked robots are marked by a red ring instead). Saturated
#: mid tones that stay readable as label text on the light and the dark theme; no red (attack),
#: no amber (meetings), no grey (areas).
PALETTE = np.array(
    [
        [31, 119, 180],  # blue
        [230, 110, 0],  # orange
        [30, 140, 30],  # green
        [130, 80, 180],  # purple
        [0, 140, 140],  # teal
        [200, 50, 150],  # magenta
        [140, 86, 75],  # brown
        [110, 120, 0],  # olive
        [40, 60, 150],  # navy
    ],
    dtype=np.uint8,
)
TEAM = np.array([110, 110, 110], dtype=np.uint8)  # team series: mid grey on either theme
MEETING = np.array([235, 170, 0], dtype=np.uint8)  # meeting outlines: amber
LABEL = np.array([35, 35, 35], dtype=np.uint8)  # label anchors: dark text on the light floor
AREA, SUBAREA = np.array([120, 120, 120], np.uint8), np.array([175, 175, 175], np.uint8)
FREE, BLOCKED = np.array([150, 150, 150], np.uint8), np.array([70, 70, 90], np.uint8)
OBSTACLE = np.array([105, 105, 120], dtype=np.uint8)
MAP_BLOCKED = np.array([90, 90, 90], dtype=np.uint8)
#: Background of the world view: a light floor, the same in the light and the dark theme.
FLOOR = np.array([246, 246, 242], dtype=np.uint8)
#: Height at which obstacles are drawn: flat footprints, so that the top-down perspective view
#: shows them exactly where they stand (their true height is in their label).
FLAT = 0.04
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


def colour_bar(lo: float, hi: float, height: int, width: int = 2, ticks: int = 5,
               cmap: str = "viridis") -> tuple[np.ndarray, np.ndarray, list[str]]:
    """A vertical colour scale: a (height, width, 3) image, high values at the top, and the
    (ticks, 2) pixel positions and labels of its tick marks (to the right of the bar)."""
    height = max(int(height), 2)
    rows = np.linspace(hi, lo, height)
    img = np.repeat(colour_map(rows, lo, hi, cmap)[:, None, :], width, axis=1)
    values = np.linspace(hi, lo, ticks)
    y = 0.5 + (height - 1) * (hi - values) / (hi - lo if hi > lo else 1.0)
    positions = np.column_stack([np.full(ticks, width + 0.5 + 0.12 * height), y])
    return img, positions, [f"{v:.3g}" for v in values]
