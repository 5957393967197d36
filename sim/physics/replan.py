"""A recovery's replan over the grid's motion graph.

When a robot has made no progress, its recovery (:func:`rmipp.sim.physics.kernel.pursue`:
stop for a fix, back off) ends with a replan from where the robot believes it is. A straight
line from the estimate to the waypoint it did not reach may run through the obstacle that
held it; :class:`GridReplanner` gives the detour along the shortest path over the grid's
8-connected motion graph (:attr:`rmipp.planning.grid.Grid.graph`, whose diagonal moves never
cut an obstacle's corner), from the free cell nearest the estimate to the waypoint's cell.
"""

from __future__ import annotations

import logging

import numpy as np
from numpy.typing import NDArray

from rmipp.planning.grid import Grid
from rmipp.planning.paths import UnreachableError, shortest_path

__all__ = ["GridReplanner"]

logger = logging.getLogger(__name__)


class GridReplanner:
    """``replan(robot, estimate, waypoint)`` for :func:`rmipp.sim.physics.control.drive`.

    Returns the centres (m, 2) of the cells of the shortest path from the free cell nearest
    ``estimate`` to the waypoint's cell (the nearest free one if it is blocked), the last cell
    left out (the waypoint is the path's next vertex); the first cell's centre is kept when
    the path leaves it, so that the robot regains the graph's lines before it follows them.
    Empty (straight to the waypoint) when both lie in one cell or no path joins them.
    """

    def __init__(self, grid: Grid) -> None:
        if not isinstance(grid, Grid):
            raise ValueError(f"grid must be a planning Grid, got {grid!r}")
        self.grid = grid
        self._free = grid.free_indices
        self._free_centres = grid.centres[self._free]

    def nearest_free(self, point: NDArray[np.float64]) -> int:
        """The free cell whose centre is nearest ``point`` (ties: the lower index)."""
        d2 = ((self._free_centres - np.asarray(point, dtype=float)) ** 2).sum(axis=1)
        return int(self._free[int(np.argmin(d2))])

    def __call__(
        self, robot: int, estimate: NDArray[np.float64], waypoint: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        grid = self.grid
        start, goal = self.nearest_free(estimate), self.nearest_free(waypoint)
        if start == goal:
            return np.zeros((0, 2))
        try:
            cells = shortest_path(grid.graph, start, goal).cells
        except UnreachableError as err:
            logger.info("robot %d: no detour over the grid (%s); straight on", robot, err)
            return np.zeros((0, 2))
        return grid.centres[cells[:-1]].copy()
