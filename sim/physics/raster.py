"""A ground-truth field from data: a raster stretched over the world and interpolated.

``[field] source = "raster"`` replaces the Gaussian-process sample of :mod:`.field` with a
2D array read from a file (an elevation model, a pollution map, any gridded measurement):

1. :func:`load_raster` reads it: ``.npy``, ``.npz`` (a named array), ``.csv`` (comma-separated
   numbers, one raster row per line) or, when the optional ``tifffile`` package is installed,
   a (Geo)TIFF's first band (georeferencing is not read: the raster is stretched anyway);
2. an optional crop ``(row, col, rows, cols)`` cuts a window out of it;
3. the window is standardised to a stated mean and standard deviation,
   ``z = mean + std (v - mean(v)) / sd(v)`` over its cells, so that fields from different data
   live on the scale the scenario's noise and priors are written for;
4. its cells are stretched over the world ``[0, W] x [0, H]``: the window of ``R x C`` cells
   puts cell ``(i, j)`` at ``x = (j + 1/2) W / C``, ``y = H - (i + 1/2) H / R`` (row 0 is the
   north edge, as rasters and images are stored), and the field between cell centres is the
   interpolating tensor-product spline of :class:`scipy.interpolate.RectBivariateSpline`
   (smoothing 0; ``"linear"``: degree 1, bilinear; ``"cubic"``: degree 3), clamped to the
   outermost centres within half a raster cell of the edge.

The robots measure it at their true positions (:class:`.field.Sensor` takes any object with
``value(points)``). A raster has no hyperparameters: the mission scores err(s_k) and err(l_k)
against the full-field maximum-likelihood fit (:mod:`rmipp.sim.mission.oracle`) and says so in
its record.
"""

from __future__ import annotations

import functools
import math
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.interpolate import RectBivariateSpline

from rmipp.sim.physics.geometry import as_points

__all__ = ["INTERPOLATIONS", "RASTER_SUFFIXES", "RasterField", "crop_window", "load_raster"]

#: File types :func:`load_raster` reads.
RASTER_SUFFIXES = (".npy", ".npz", ".csv", ".tif", ".tiff")
#: Interpolation methods between cell centres.
INTERPOLATIONS = ("linear", "cubic")
#: Most cells a raster may have (a 4096 x 4096 image); bigger files are refused unread.
MAX_RASTER_CELLS = 4096 * 4096


def load_raster(path: str | os.PathLike[str], array: str | None = None) -> NDArray[np.float64]:
    """A 2D array of finite numbers from ``path`` (see the module notes for the formats).

    Parameters
    ----------
    path : path of the file.
    array : the array's name inside an ``.npz`` (optional when it holds only one).

    Raises
    ------
    ValueError
        On a missing file, an unknown suffix, an ``.npz`` without ``array``, an array that is
        not 2D, has fewer than 2 x 2 cells or more than :data:`MAX_RASTER_CELLS`, holds
        non-finite values, or a TIFF without the ``tifffile`` package.
    """
    p = Path(path)
    stat = p.stat() if p.is_file() else None
    if stat is None:
        raise ValueError(f"raster file {str(p)!r} does not exist (expected a file)")
    return _load_cached(str(p.resolve()), stat.st_mtime_ns, stat.st_size, array).copy()


@functools.lru_cache(maxsize=8)
def _load_cached(path: str, mtime: int, size: int, array: str | None) -> NDArray[np.float64]:
    p = Path(path)
    suffix = p.suffix.lower()
    if suffix not in RASTER_SUFFIXES:
        raise ValueError(f"raster file {path!r}: unknown type {suffix!r}; expected one of "
                         f"{', '.join(RASTER_SUFFIXES)}")
    try:
        if suffix == ".npy":
            data = np.load(p, allow_pickle=False)
        elif suffix == ".npz":
            data = _npz_array(p, array)
        elif suffix == ".csv":
            data = np.loadtxt(p, delimiter=",", ndmin=2)
        else:
            data = _tiff(p)
    except (OSError, ValueError, EOFError) as exc:
        raise ValueError(f"raster file {path!r} cannot be read: {exc}") from None
    values = np.asarray(data)
    if values.ndim != 2 or min(values.shape) < 2:
        raise ValueError(f"raster file {path!r}: expected a 2D array of at least 2 x 2 cells, "
                         f"got shape {values.shape}")
    if values.size > MAX_RASTER_CELLS:
        raise ValueError(f"raster file {path!r}: {values.size} cells; at most "
                         f"{MAX_RASTER_CELLS} are allowed")
    kind = values.dtype
    if not np.issubdtype(kind, np.number) or np.issubdtype(kind, np.complexfloating):
        raise ValueError(f"raster file {path!r}: expected real numbers, got {values.dtype}")
    values = values.astype(float)
    if not np.isfinite(values).all():
        raise ValueError(f"raster file {path!r}: {int((~np.isfinite(values)).sum())} cells "
                         "are NaN or infinite; expected finite numbers (fill the gaps first)")
    values.setflags(write=False)
    return values


def _npz_array(path: Path, array: str | None) -> NDArray:
    with np.load(path, allow_pickle=False) as archive:
        names = list(archive.files)
        if array is None:
            if len(names) != 1:
                raise ValueError(f"it holds arrays {names}: name one (field.array)")
            return archive[names[0]]
        if array not in names:
            raise ValueError(f"no array {array!r} in it (it holds {names})")
        return archive[array]


def _tiff(path: Path) -> NDArray:
    try:
        import tifffile
    except ImportError:
        raise ValueError("reading TIFF needs the tifffile package (pip install tifffile); "
                         "or convert the raster to .npy") from None
    data = np.asarray(tifffile.imread(path))
    return data[..., 0] if data.ndim == 3 else data


def crop_window(shape: Sequence[int], crop: Sequence[int] | None) -> tuple[slice, slice]:
    """The ``(rows, cols)`` slices of ``crop = (row, col, rows, cols)`` in a raster of
    ``shape``; the whole raster when ``crop`` is None.

    Raises
    ------
    ValueError
        When the window leaves the raster or has fewer than 2 x 2 cells.
    """
    n_rows, n_cols = int(shape[0]), int(shape[1])
    if crop is None:
        return slice(0, n_rows), slice(0, n_cols)
    if len(crop) != 4:
        raise ValueError(f"crop must be (row, col, rows, cols), got {tuple(crop)!r}")
    r, c, h, w = (int(v) for v in crop)
    if r < 0 or c < 0 or h < 2 or w < 2 or r + h > n_rows or c + w > n_cols:
        raise ValueError(f"crop (row, col, rows, cols) = {(r, c, h, w)!r} must lie inside the "
                         f"{n_rows} x {n_cols} raster with at least 2 x 2 cells")
    return slice(r, r + h), slice(c, c + w)


class RasterField:
    """A raster window, standardised, stretched over the world and interpolated.

    Parameters
    ----------
    values : array_like, shape (R, C)
        The raster (row 0 north), at least 2 x 2 cells (4 x 4 for ``"cubic"``).
    size : (float, float)
        Width and height of the world the window is stretched over, metres.
    mean, std : float
        Mean and standard deviation of the field over the window's cells (``std`` > 0).
    crop : (row, col, rows, cols), optional
        Window of ``values`` to use (:func:`crop_window`); default all of it.
    interpolation : {"linear", "cubic"}
        Between cell centres: the interpolating spline of degree 1 or 3
        (:class:`scipy.interpolate.RectBivariateSpline` with ``s = 0``).

    Raises
    ------
    ValueError
        On a constant window (nothing to standardise), a bad size, std, crop or method.
    """

    def __init__(
        self,
        values: ArrayLike,
        size: Sequence[float],
        *,
        mean: float = 0.0,
        std: float = 1.0,
        crop: Sequence[int] | None = None,
        interpolation: str = "linear",
    ) -> None:
        raw = np.asarray(values, dtype=float)
        if raw.ndim != 2:
            raise ValueError(f"raster must be 2D, got shape {raw.shape}")
        if interpolation not in INTERPOLATIONS:
            raise ValueError(f"interpolation must be one of {INTERPOLATIONS}, "
                             f"got {interpolation!r}")
        width, height = (float(v) for v in size)
        if not (math.isfinite(width) and math.isfinite(height) and width > 0 and height > 0):
            raise ValueError(f"size must be two lengths > 0, got {tuple(size)!r}")
        std = float(std)
        if not math.isfinite(std) or std <= 0:
            raise ValueError(f"std must be a number > 0, got {std!r}")
        mean = float(mean)
        if not math.isfinite(mean):
            raise ValueError(f"mean must be a finite number, got {mean!r}")
        rows, cols = crop_window(raw.shape, crop)
        window = raw[rows, cols]
        #: The window used, ``(row, col, rows, cols)`` of the raster.
        self.crop = (rows.start, cols.start, rows.stop - rows.start, cols.stop - cols.start)
        least = 4 if interpolation == "cubic" else 2
        if min(window.shape) < least:
            raise ValueError(f"{interpolation!r} interpolation needs at least {least} x {least} "
                             f"cells, got {window.shape}")
        spread = float(window.std())
        if not spread > 1e-12 * max(1.0, float(np.abs(window).max())):
            raise ValueError("the raster window is constant: nothing to standardise "
                             "(expected varying values)")
        self.mean, self.std = mean, std
        self.size = (width, height)
        self.interpolation = interpolation
        self.cells = mean + std * (window - window.mean()) / spread
        self.cells.setflags(write=False)
        n_rows, n_cols = window.shape
        self._xs = (np.arange(n_cols) + 0.5) * width / n_cols
        self._ys = (np.arange(n_rows) + 0.5) * height / n_rows
        # ascending y for the interpolator: the south row (the array's last) first
        degree = 3 if interpolation == "cubic" else 1
        self._spline = RectBivariateSpline(
            self._ys, self._xs, self.cells[::-1], kx=degree, ky=degree, s=0
        )

    def __repr__(self) -> str:
        return (f"RasterField({self.cells.shape[0]} x {self.cells.shape[1]} cells over "
                f"{self.size[0]:g} x {self.size[1]:g} m, mean={self.mean!r}, std={self.std!r}, "
                f"{self.interpolation})")

    def cell_centres(self) -> NDArray[np.float64]:
        """``(R, C, 2)`` positions in metres of the window's cells, row 0 north."""
        gx, gy = np.meshgrid(self._xs, self._ys[::-1])
        return np.stack([gx, gy], axis=-1)

    def value(self, points: ArrayLike) -> NDArray[np.float64]:
        """Field value at continuous positions, shape (k,) for (k, 2) points."""
        pts = as_points(points)
        x = np.clip(pts[:, 0], self._xs[0], self._xs[-1])
        y = np.clip(pts[:, 1], self._ys[0], self._ys[-1])
        return self._spline.ev(y, x)

    def on_grid(self, centres: ArrayLike) -> NDArray[np.float64]:
        """Field value at grid-cell centres (an object with ``centres`` is accepted)."""
        if hasattr(centres, "centres"):
            centres = centres.centres
        return self.value(as_points(centres, "centres"))
