"""``[field] source = "raster"``: where the raster file is and whether it can serve as a field.

The file is looked for as given when absolute, else beside the scenario file, else among the
shipped scenarios (so ``file = "data/fractal_terrain.npz"`` in a shipped scenario works from any
folder). The checks read it once (:func:`rmipp.sim.physics.raster.load_raster` keeps the last
few in memory) and refuse a missing or unreadable file, a crop outside it, a window too small
for the interpolation, and raster keys without ``source = "raster"``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from rmipp.sim.mission.scenario.checks import Report

__all__ = ["RASTER_KEYS", "check_raster", "raster_path"]

#: The ``[field]`` keys that only a raster field may set.
RASTER_KEYS = ("file", "array", "crop", "crop_shape", "mean", "std", "interpolation")

_OVERRIDES_SUFFIX = " (with overrides)"


def raster_path(file: str, source: str) -> Path:
    """The raster ``file`` of the scenario read from ``source`` (see the module notes); the
    first existing candidate, else the path as given (which then fails to load)."""
    from rmipp import scenarios as shipped

    given = Path(file).expanduser()
    if given.is_absolute():
        return given
    candidates = []
    origin = source.removesuffix(_OVERRIDES_SUFFIX)
    if not origin.startswith("<"):
        candidates.append(Path(origin).parent / given)
    candidates += [shipped.directory() / given, given]
    return next((c for c in candidates if c.is_file()), given)


def check_raster(tables: dict[str, dict[str, Any]], source: str, report: Report) -> None:
    """Report every problem of a raster ``[field]`` (a no-op check of the keys otherwise)."""
    from rmipp.sim.physics.raster import crop_window, load_raster

    field = tables["field"]
    if field.get("source") != "raster":
        for key in RASTER_KEYS:
            if field.get(key) is not None:
                report(f"field.{key}", "set only with field.source = 'raster'")
        return
    file = field.get("file")
    if file is None:
        report("field.file", "missing: a raster field needs a file (.npy, .npz, .csv, .tif)")
        return
    if field.get("crop") is not None and field.get("crop_shape") is not None:
        report("field.crop_shape", "give field.crop (one window) or field.crop_shape (a "
                                   "window drawn per seed), not both")
        return
    try:
        values = load_raster(raster_path(file, source), field.get("array"))
    except ValueError as exc:
        report("field.file", str(exc))
        return
    least = 4 if field.get("interpolation") == "cubic" else 2
    shape = values.shape
    if field.get("crop") is not None:
        try:
            rows, cols = crop_window(shape, field["crop"])
        except ValueError as exc:
            report("field.crop", str(exc))
            return
        window = (rows.stop - rows.start, cols.stop - cols.start)
    else:
        window = tuple(field.get("crop_shape") or shape)
        if window[0] > shape[0] or window[1] > shape[1]:
            report("field.crop_shape", f"a {window[0]} x {window[1]} window does not fit the "
                                       f"{shape[0]} x {shape[1]} raster")
            return
    if min(window) < least:
        report("field.interpolation", f"'cubic' needs a window of at least 4 x 4 cells, got "
                                      f"{window[0]} x {window[1]}")
