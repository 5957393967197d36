"""The ``[world]`` table and its ``[[world.obstacles]]``, with the occupancy grid they define."""

from collections.abc import Iterable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rmipp.sim.mission.scenario.values import entries, real, table, vector


@table
class Obstacle:
    """A box obstacle standing on the ground (one ``[[world.obstacles]]`` entry).

    Attributes
    ----------
    centre : (float, float)
        Centre of the footprint, metres. Required.
    half_extents : (float, float)
        Half the footprint's length and width along its own axes, metres (> 0). Required.
    height : float
        Height, metres (> 0). Default 1.0.
    yaw : float
        Rotation of the footprint about the vertical axis, radians. Default 0.0.
    """

    centre: vector(2, real(), "coordinates [x, y] in metres")
    half_extents: vector(2, real(0.0, lo_open=True), "half extents > 0 in metres")
    height: real(0.0, lo_open=True) = 1.0
    yaw: real() = 0.0

    def to_box(self) -> Any:
        """The :class:`sim.world.Box` with this footprint."""
        from rmipp.sim.physics.world import Box

        return Box(self.centre, self.half_extents, self.height, self.yaw)


@table
class WorldConfig:
    """The ``[world]`` table: the rectangle ``[0, width] x [0, height]`` and its obstacles.

    Attributes
    ----------
    size : (float, float)
        Width (x) and height (y), metres. Default (25, 25): with 1 m cells the paper's 625
        sensing locations. Each must be a whole number of cells.
    cell_size : float
        Side of a square grid cell, metres (> 0). Default 1.0.
    clearance : float
        Margin around obstacles for the occupancy mask, metres (>= 0). Default 0.5: the
        robot's half-diagonal (0.31 m) plus its typical localisation error (about 0.2 m), so
        that physics robots following grid paths do not scrape obstacle corners. A cell is
        blocked when its centre is within this distance of a box.
    obstacles : tuple of Obstacle
        Boxes (``[[world.obstacles]]``). Default none.
    """

    size: vector(2, real(0.0, lo_open=True), "lengths > 0 in metres") = (25.0, 25.0)
    cell_size: real(0.0, lo_open=True) = 1.0
    clearance: real(0.0) = 0.5
    obstacles: entries(Obstacle, "obstacle", "world.obstacles") = ()

    @property
    def grid_size(self) -> tuple[int, int]:
        """``(nx, ny)``: the number of cells along x and along y (the Grid's shape is
        ``(ny, nx)``)."""
        return (
            round(self.size[0] / self.cell_size),
            round(self.size[1] / self.cell_size),
        )

    def boxes(self) -> list[Any]:
        """The obstacles as :class:`sim.world.Box` objects."""
        return [o.to_box() for o in self.obstacles]


def cell_centres(world: WorldConfig) -> NDArray[np.float64]:
    """``(ny, nx, 2)`` cell centres; cell (row j, column i) spans
    ``[i c, (i+1) c] x [j c, (j+1) c]``."""
    nx, ny = world.grid_size
    c = world.cell_size
    xs = (np.arange(nx) + 0.5) * c
    ys = (np.arange(ny) + 0.5) * c
    gx, gy = np.meshgrid(xs, ys)  # (ny, nx)
    return np.stack([gx, gy], axis=-1)


def points_blocked(
    points: NDArray[np.float64], obstacles: Iterable[Obstacle], clearance: float
) -> NDArray[np.bool_]:
    """Points (..., 2) inside, or within ``clearance`` of, an obstacle footprint."""
    from rmipp.sim.physics.world import obstacle_mask

    flat = np.asarray(points, dtype=float).reshape(-1, 2)
    boxes = [o.to_box() for o in obstacles]
    return obstacle_mask(flat, boxes, clearance).reshape(np.shape(points)[:-1])


def blocked_cells(world: WorldConfig) -> NDArray[np.bool_]:
    """``(ny, nx)`` occupancy: True where a cell centre is within clearance of a box."""
    return points_blocked(cell_centres(world), world.obstacles, world.clearance)


def make_grid(world: WorldConfig, blocked: NDArray[np.bool_] | None = None) -> Any:
    """The :class:`planning.grid.Grid` of the world (``blocked``: its occupancy, if known)."""
    from rmipp.planning.grid import Grid

    nx, ny = world.grid_size
    mask = blocked_cells(world) if blocked is None else blocked
    return Grid(nx, ny, world.cell_size, (0.0, 0.0), mask)
