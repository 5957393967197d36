"""Maps in a recording: cell values as north-up colour-mapped images with a numeric scale.

The true field and every robot's learned GP mean and variance (paper eqs. 1-2) at the cell
centres become ``rr.Image`` rows (viridis, blocked cells grey, image row 0 = north); each map
entity gets a static colour bar with tick labels at ``<map>/scale`` beside it, and
``maps/legend`` states the colour ranges.
"""

from __future__ import annotations

import numpy as np
import rerun as rr

from rmipp.sim.mission.recording.style import LABEL, MAP_BLOCKED, colour_bar, colour_map

__all__ = ["MapPainter", "log_legend"]


class MapPainter:
    """Turns (N,) cell values into images of the ``grid_shape`` grid.

    Raises
    ------
    ValueError
        When the cell centres do not fit in ``grid_shape`` cells of ``cell_size``.
    """

    def __init__(self, centres: np.ndarray, blocked: np.ndarray, grid_shape: tuple[int, int],
                 cell_size: float) -> None:
        ny, nx = (int(v) for v in grid_shape)
        h = float(cell_size)
        ncell = len(centres)
        cols = np.rint((centres[:, 0] - centres[:, 0].min()) / h).astype(np.intp)
        rows = np.rint((centres[:, 1] - centres[:, 1].min()) / h).astype(np.intp)
        if ncell and (cols.max() >= nx or rows.max() >= ny):
            raise ValueError(f"cell centres span {rows.max() + 1} x {cols.max() + 1} cells of "
                             f"{h} m; expected grid_shape {(ny, nx)} to hold them")
        self.shape, self.cols, self.rows = (ny, nx), cols, ny - 1 - rows  # image row 0 = north
        self.blocked = np.asarray(blocked, dtype=bool).copy()

    @property
    def cells(self) -> int:
        return len(self.cols)

    def image(self, values: np.ndarray, lo: float, hi: float) -> rr.Image:
        """Values coloured over [lo, hi] (clipped), blocked cells grey."""
        img = np.zeros((*self.shape, 3), dtype=np.uint8)
        colours = colour_map(values, lo, hi)
        colours[self.blocked] = MAP_BLOCKED
        img[self.rows, self.cols] = colours
        return rr.Image(img)

    def log_scale(self, rec: rr.RecordingStream, entity: str, lo: float, hi: float) -> None:
        """A numeric colour scale beside the map ``entity`` (static, at ``<entity>/scale``)."""
        ny, nx = self.shape
        img, ticks, labels = colour_bar(lo, hi, ny, width=max(1, nx // 16))
        rec.log(f"{entity}/scale", rr.Transform3D(translation=[nx + 0.5, 0.0, 0.0]),
                rr.Image(img), static=True)
        rec.log(f"{entity}/scale/ticks", rr.Points2D(
            ticks, radii=0.05, colors=[LABEL], labels=labels, show_labels=True), static=True)


def log_legend(rec: rr.RecordingStream, mean_range: tuple[float, float],
               var_range: tuple[float, float] | None) -> None:
    """``maps/legend``: the colour map and the ranges of the mean and variance maps."""
    lo, hi = mean_range
    vtext = ("set by the first map" if var_range is None
             else f"{var_range[0]:.4g} .. {var_range[1]:.4g}")
    text = ("Maps use the viridis colour map (dark blue low, yellow high), north up; "
            "grey cells are blocked.\n\n"
            f"* mean and true field: {lo:.4g} .. {hi:.4g}\n* variance: {vtext}\n")
    rec.log("maps/legend", rr.TextDocument(text, media_type="text/markdown"), static=True)
