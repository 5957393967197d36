"""``[field] source = "raster"``: where the raster file is and whether it can serve as a field.

The file is looked for as given when absolute, else beside the scenario file, else among the
shipped scenarios (so ``file = "data/fractal_terrain.npz"`` in a shipped scenario works from any
folder). The checks read it once (:func:`rmipp.sim.physics.raster.load_raster` keeps the last
few in memory) and refuse a missing or unreadable file, a crop outside it, a window too small
for the interpolation, and raster keys without ``source = "raster"``.
"""

from pathlib import Path
from typing import Any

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


def check_raster(sc: Any, out: Any) -> None:
    """Report every problem of a raster ``[field]`` (``out``: the validator's
    :class:`~.consistency.Findings`); without ``source = "raster"``, any raster key set."""
    fc = sc.field
    if not fc.is_raster:
        for key in RASTER_KEYS:
            if getattr(fc, key) is not None:
                out.add(f"field.{key}", "set only with field.source = 'raster'", "field.source")
        return
    if fc.file is None:
        out.add("field.file", "missing: a raster field needs a file (.npy, .npz, .csv, .tif)",
                "field.source")
        return
    if fc.crop is not None and fc.crop_shape is not None:
        out.add("field.crop_shape", "give field.crop (one window) or field.crop_shape (a "
                "window drawn per seed), not both", "field.crop")
        return
    if not out.can("field"):
        return
    from rmipp.sim.physics.raster import crop_window, load_raster

    try:
        values = load_raster(raster_path(fc.file, sc.source), fc.array)
    except ValueError as exc:
        out.add("field.file", str(exc), "field.array")
        return
    least = 4 if fc.interpolation == "cubic" else 2
    shape = values.shape
    if fc.crop is not None:
        try:
            rows, cols = crop_window(shape, fc.crop)
        except ValueError as exc:
            out.add("field.crop", str(exc), "field.file")
            return
        window = (rows.stop - rows.start, cols.stop - cols.start)
    else:
        window = tuple(fc.crop_shape or shape)
        if window[0] > shape[0] or window[1] > shape[1]:
            out.add("field.crop_shape", f"a {window[0]} x {window[1]} window does not fit the "
                    f"{shape[0]} x {shape[1]} raster", "field.file")
            return
    if min(window) < least:
        out.add("field.interpolation", f"'cubic' needs a window of at least 4 x 4 cells, got "
                f"{window[0]} x {window[1]}", "field.crop", "field.crop_shape")
