"""Boustrophedon (lawnmower) coverage within the area's budget: the coverage baseline.

Each robot sweeps its own horizontal band of the area in back-and-forth strips along x, the
direction the team advances (boustrophedon coverage, Choset, "Coverage of known spaces: the
boustrophedon cellular decomposition", Autonomous Robots 9:247-253, 2000, on an obstacle-free
band; obstacles are driven around on the motion graph). The area's rows are cut into n bands
(``numpy.array_split``), assigned to the robots in the order of their start rows, so robots
never cross each other's bands to reach their own. A robot drives start -> its strips, in
turn left-to-right and right-to-left, nearest band edge first -> its goal (the meeting cell),
every leg a shortest path on the motion graph. It takes the most strips, spread evenly over
its band (one cell wide each, at most every row), whose whole path fits its allowance of the
team budget and its time limit; with none it drives straight to the goal.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from rmipp.planning.paths import PlanFlag, RobotPlan
from rmipp.planning.planners.request import AreaPlan, AreaRequest, path_length

__all__ = ["plan_lawnmower", "strip_rows"]


def strip_rows(band: NDArray[np.intp], count: int) -> NDArray[np.intp]:
    """``count`` rows spread evenly over the sorted rows ``band``: the centre of each of
    ``count`` equal shares (``count <= len(band)``)."""
    if not 1 <= count <= len(band):
        raise ValueError(f"count must be in [1, {len(band)}], got {count}")
    picks = np.floor((np.arange(count) + 0.5) * len(band) / count).astype(np.intp)
    return band[picks]


def _row_ends(request: AreaRequest, row: int, cols: NDArray[np.intp]) -> tuple[int, int] | None:
    """The leftmost and rightmost free cells of the area in ``row`` (None if all blocked)."""
    grid = request.grid
    cells = row * grid.nx + cols
    free = cells[grid.free[cells]]
    if free.size == 0:
        return None
    return int(free.min()), int(free.max())


def _sweep(request: AreaRequest, k: int, rows: NDArray[np.intp], cols: NDArray[np.intp],
           spent: float) -> tuple[NDArray[np.intp], list[int]] | None:
    """Robot k's path over strips ``rows`` (nearest first) and its strip ends, the shorter
    of the two first directions that fits; None if neither does."""
    s, t = int(request.starts[k]), int(request.goals[k])
    start_row = s // request.grid.nx
    ordered = rows if abs(rows[0] - start_row) <= abs(rows[-1] - start_row) else rows[::-1]
    ends = [e for e in (_row_ends(request, int(r), cols) for r in ordered) if e is not None]
    if not ends:
        return None
    best = None
    for first_left in (True, False):
        stops = [s]
        for j, (left, right) in enumerate(ends):
            forward = (j % 2 == 0) == first_left
            stops += [left, right] if forward else [right, left]
        stops.append(t)
        cells = request.graph.route(stops)
        if request.fits(k, cells, spent) and (
            best is None or path_length(request.grid, cells) < path_length(request.grid, best[0])
        ):
            best = (cells, stops[1:-1])
    return best


def plan_lawnmower(request: AreaRequest) -> AreaPlan:
    """Lawnmower paths for the team over one area (module doc).

    Returns
    -------
    AreaPlan
        ``q`` is the first strip's first cell, ``gain`` nan (the lawnmower does not measure
        information); ``waypoints`` the strip ends in driving order.

    Raises
    ------
    ValueError
        If the budgets cannot be met (:meth:`AreaRequest.check_budgets`).

    Notes
    -----
    The number of strips is found by bisection over 1..band rows (the path grows with it),
    one shortest-path route per trial.
    """
    request.check_budgets()
    grid = request.grid
    area = np.asarray(request.area_cells)
    rows_all = np.unique(area // grid.nx)
    cols = np.unique(area % grid.nx)
    order = np.argsort(np.asarray(request.starts) // grid.nx, kind="stable")
    bands = np.array_split(rows_all, request.n)
    plans: list[RobotPlan | None] = [None] * request.n
    waypoints: list[NDArray[np.intp]] = [np.empty(0, np.intp)] * request.n
    spent = 0.0
    for k in range(request.n):
        band = bands[int(np.flatnonzero(order == k)[0])]
        s, t = int(request.starts[k]), int(request.goals[k])
        lo, hi, best = 1, len(band), None  # most strips that fit: the path grows with them
        while lo <= hi:
            mid = (lo + hi) // 2
            trial = _sweep(request, k, strip_rows(band, mid), cols, spent)
            if trial is None:
                hi = mid - 1
            else:
                best, lo = trial, mid + 1
        flags: tuple[PlanFlag, ...] = ()
        if best is None:
            cells, stops, flags = request.graph.leg(s, t), [], (PlanFlag.DIRECT,)
        else:
            cells, stops = best
        cost = path_length(grid, cells)
        spent += cost
        q = stops[0] if stops else None
        plans[k] = RobotPlan(k, s, t, q, math.nan, cells, cost, cost, flags)
        waypoints[k] = np.array(stops, dtype=np.intp)
    return AreaPlan(tuple(p for p in plans if p is not None), "lawnmower", tuple(waypoints))
