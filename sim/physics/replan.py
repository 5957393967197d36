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


def _edge_cost(u: int, v: int, data: dict) -> float:
    return float(data["weight"])


class GridReplanner:
    """``replan(robot, estimate, waypoint)`` for :func:`rmipp.sim.physics.control.drive`.

    Returns the centres (m, 2) of the cells of the shortest path from the free cell nearest
    ``estimate`` to the waypoint's cell (the nearest free one if it is blocked), the last cell
    left out (the waypoint is the path's next vertex); the first cell's centre is kept when
    the path leaves it, so that the robot regains the graph's lines before it follows them.
    Empty (straight to the waypoint) when both lie in one cell or no path joins them. The
    path goes around the cells that ``teammates`` (robots standing still, as the robot
    perceives them) hold, when it can.
    """

    #: A teammate closer than this (m) to a cell's centre holds the cell (the sum of two
    #: robots' ORCA radii, :func:`rmipp.sim.physics.pursuit.orca_radius`, rounded up).
    clearance = 0.6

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
        self,
        robot: int,
        estimate: NDArray[np.float64],
        waypoint: NDArray[np.float64],
        teammates: NDArray[np.float64] | None = None,
    ) -> NDArray[np.float64]:
        grid = self.grid
        start, goal = self.nearest_free(estimate), self.nearest_free(waypoint)
        if start == goal:
            return np.zeros((0, 2))
        cells = self._path(start, goal, teammates)
        if cells is None:
            logger.info("robot %d: no detour over the grid from %d to %d; straight on", robot,
                        start, goal)
            return np.zeros((0, 2))
        return grid.centres[cells[:-1]].copy()

    def _path(self, start: int, goal: int,
              teammates: NDArray[np.float64] | None) -> NDArray[np.intp] | None:
        """Cells of the shortest path, around the cells of teammates that stand still (within
        :attr:`clearance` of a cell's centre; the start and goal cells excepted) when such a
        path exists, else over the free cells."""
        grid = self.grid
        mates = np.zeros((0, 2)) if teammates is None else np.asarray(teammates, float)
        mates = mates.reshape(-1, 2)
        if len(mates):
            d2 = ((grid.centres[:, None, :] - mates[None, :, :]) ** 2).sum(axis=2)
            held = (d2 < self.clearance**2).any(axis=1)
            held[[start, goal]] = False
            if held.any():
                # (a view of the graph: its cost function, not the full graph's sparse matrix)
                graph = grid.graph.subgraph([c for c in grid.graph if not held[c]])
                try:
                    return shortest_path(graph, start, goal, weight=_edge_cost).cells
                except UnreachableError:
                    pass
        try:
            return shortest_path(grid.graph, start, goal).cells
        except UnreachableError:
            return None
