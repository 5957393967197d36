"""Shortest legs on the motion graph G_d and the time a robot needs to drive a path.

The planners of :mod:`rmipp.planning.planners` join waypoints by shortest paths on the grid's
8-connected motion graph (:attr:`rmipp.planning.grid.Grid.graph`, Euclidean edge costs, paper
Sec. II-A). They ask for many distances from one cell to all others (every candidate's leg
from the robot's current end, every candidate's way to the meeting cell), so the graph is
turned once per grid into a sparse matrix and searched with
:func:`scipy.sparse.csgraph.dijkstra`, one source at a time, the result kept per source. The
legs are read off the predecessor tree; ties between equal-length paths follow scipy's order,
not networkx's (the paper planner in :mod:`rmipp.planning.paths` keeps its own searches).

:class:`TravelTime` is the planners' model of how long a path takes: its length at the cruise
speed plus, at every vertex where the path turns, the turn at the yaw-rate limit and a fixed
stop-and-go allowance for sharp corners. It is an estimate for budgeting, not the controller;
the mission leaves a margin (tests/planning/test_planners_drive.py drives the planners' paths
with the kinematic robots and checks they arrive within the budgeted time).
"""

from __future__ import annotations

import itertools
import math
import weakref
from collections import OrderedDict
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.sparse import csr_array
from scipy.sparse.csgraph import dijkstra

from rmipp.planning.grid import Grid

__all__ = ["MotionGraph", "TravelTime", "motion_graph"]

#: Sources whose distance and predecessor rows are kept per grid.
_KEEP_SOURCES = 4096


class MotionGraph:
    """Single-source shortest paths on a grid's motion graph, cached per source.

    Parameters
    ----------
    grid : Grid
        The world; its :attr:`~rmipp.planning.grid.Grid.graph` is read once, never modified.

    Notes
    -----
    One search is O(E + V log V) (scipy's Dijkstra with a binary heap); a row costs 16 N
    bytes (distances and predecessors), at most :data:`_KEEP_SOURCES` rows are kept.
    """

    def __init__(self, grid: Grid) -> None:
        self.grid = grid
        n = grid.n_cells
        edges = np.array(list(grid.graph.edges(data="weight")), dtype=float).reshape(-1, 3)
        self.matrix = csr_array(
            (edges[:, 2], (edges[:, 0].astype(np.intp), edges[:, 1].astype(np.intp))),
            shape=(n, n),
        )
        self._rows: OrderedDict[int, tuple[NDArray[np.float64], NDArray[np.int32]]] = (
            OrderedDict()
        )

    def _row(self, source: int) -> tuple[NDArray[np.float64], NDArray[np.int32]]:
        s = int(source)
        row = self._rows.get(s)
        if row is None:
            if not 0 <= s < self.grid.n_cells or not self.grid.free[s]:
                raise ValueError(f"cell {source} is not a free cell of the grid")
            dist, pred = dijkstra(self.matrix, directed=True, indices=s,
                                  return_predecessors=True)
            dist.setflags(write=False)
            pred.setflags(write=False)
            row = (dist, pred)
            self._rows[s] = row
            if len(self._rows) > _KEEP_SOURCES:
                self._rows.popitem(last=False)
        else:
            self._rows.move_to_end(s)
        return row

    def distances(self, source: int) -> NDArray[np.float64]:
        """Shortest-path lengths (N,) in metres from ``source`` (inf where unreachable)."""
        return self._row(source)[0]

    def predecessors(self, source: int) -> NDArray[np.int32]:
        """Predecessor of every cell on its shortest path from ``source`` (-9999: none)."""
        return self._row(source)[1]

    def distance(self, source: int, target: int) -> float:
        """Shortest-path length from ``source`` to ``target`` in metres."""
        return float(self._row(source)[0][int(target)])

    def leg(self, source: int, target: int) -> NDArray[np.intp]:
        """Cells of a shortest path ``source -> target``, both included.

        Raises
        ------
        ValueError
            If ``target`` cannot be reached from ``source``.
        """
        dist, pred = self._row(source)
        t = int(target)
        if not math.isfinite(dist[t]):
            raise ValueError(f"no path from cell {source} to cell {target} in the motion graph")
        cells = [t]
        while cells[-1] != int(source):
            cells.append(int(pred[cells[-1]]))
        return np.array(cells[::-1], dtype=np.intp)

    def route(self, stops: ArrayLike) -> NDArray[np.intp]:
        """Cells of the path through ``stops`` in order, each joined to the next by :meth:`leg`."""
        seq = [int(c) for c in np.asarray(stops, dtype=np.intp).reshape(-1)]
        if not seq:
            return np.empty(0, np.intp)
        parts = [np.array(seq[:1], dtype=np.intp)]
        for u, v in itertools.pairwise(seq):
            if u != v:
                parts.append(self.leg(u, v)[1:])
        return np.concatenate(parts)


_GRAPHS: weakref.WeakKeyDictionary[Grid, MotionGraph] = weakref.WeakKeyDictionary()


def motion_graph(grid: Grid) -> MotionGraph:
    """The :class:`MotionGraph` of ``grid``, built once per grid object (grids are immutable)."""
    graph = _GRAPHS.get(grid)
    if graph is None:
        graph = MotionGraph(grid)
        _GRAPHS[grid] = graph
    return graph


@dataclass(frozen=True)
class TravelTime:
    """How long a robot needs to drive along a polyline of cell centres (a budgeting model).

    ``time = stretch * length / speed + sum over vertices of |turn| / turn_rate
    + corner_time * (number of sharp vertices) + start_time``, a vertex being sharp when the
    path turns there by more than ``sharp_angle``: the pure-pursuit follower stops and turns in
    place at such corners and slows before them and at the end (Coulter 1992;
    :mod:`rmipp.sim.physics.pursuit`); ``start_time`` covers the first turn towards the path
    and the final approach.

    The defaults bound the kinematic robots of the mission from above: on 24 boustrophedon
    paths (2-12 strips, 2-11 m long, 1-3 m apart, 10-150 m) the driven time was 57-96 % of this
    model's at 0.5 m/s with the default controller (measured 2026-12-21), and
    tests/planning/test_planners_drive.py drives every planner's paths and checks them.

    Parameters
    ----------
    speed : float
        Cruise speed, m/s (> 0).
    turn_rate : float
        Yaw-rate limit, rad/s (> 0).
    corner_time : float
        Extra seconds per sharp corner (>= 0).
    start_time : float
        Extra seconds per path (>= 0).
    stretch : float
        Factor on the straight-line driving time (>= 1): the follower's cross-track wander and
        its speed ramps.
    sharp_angle : float
        Turn angle (rad) above which a corner is sharp.
    """

    speed: float
    turn_rate: float = 1.5
    corner_time: float = 3.5
    start_time: float = 5.0
    stretch: float = 1.1
    sharp_angle: float = math.radians(60.0)

    def __post_init__(self) -> None:
        checks = (("speed", 0.0, True), ("turn_rate", 0.0, True), ("corner_time", 0.0, False),
                  ("start_time", 0.0, False), ("stretch", 1.0, False),
                  ("sharp_angle", 0.0, False))
        for name, low, open_low in checks:
            value = float(getattr(self, name))
            if not math.isfinite(value) or value < low or (open_low and value == low):
                bound = f"{'>' if open_low else '>='} {low:g}"
                raise ValueError(f"TravelTime.{name} must be a finite number {bound}, "
                                 f"got {getattr(self, name)!r}")

    def seconds_per_metre(self) -> float:
        """Seconds per metre of straight driving: the lower bound used to screen candidates."""
        return self.stretch / self.speed

    def seconds(self, points: ArrayLike) -> float:
        """Estimated driving time (s) along ``points`` (k, 2), consecutive repeats dropped;
        0 for a path that does not move."""
        pts = np.asarray(points, dtype=float).reshape(-1, 2)
        if len(pts) > 1:
            keep = np.concatenate(([True], np.any(pts[1:] != pts[:-1], axis=1)))
            pts = pts[keep]
        if len(pts) < 2:
            return 0.0
        steps = np.diff(pts, axis=0)
        length = float(np.hypot(steps[:, 0], steps[:, 1]).sum())
        heading = np.arctan2(steps[:, 1], steps[:, 0])
        turns = np.abs((np.diff(heading) + np.pi) % (2.0 * np.pi) - np.pi)
        sharp = int(np.count_nonzero(turns > self.sharp_angle + 1e-9))
        return (self.stretch * length / self.speed + float(turns.sum()) / self.turn_rate
                + self.corner_time * sharp + self.start_time)
