"""The occupancy grid of a ``[world]`` table: cell centres, the cells the obstacles block (with
the clearance), the :class:`planning.grid.Grid`."""

from collections.abc import Iterable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rmipp.sim.mission.scenario.world import Obstacle, WorldConfig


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
