"""Random waypoints within the area's budget: the uninformed baseline.

Each robot, in turn, draws its next waypoint uniformly among the area's free cells that are
not yet on its path and from which its goal can still be reached within its allowance of the
team budget and its time limit (a lower bound screens, the whole path is then checked); it
drives the shortest leg there and repeats until no cell fits, then drives to its goal. The
draws come from the request's seed, one child stream per robot
(the children ``numpy.random.SeedSequence(seed).spawn(n)`` would give, made without
spawning from the caller's object), so the same request always gives the same plan.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from rmipp.planning.paths import PlanFlag, RobotPlan
from rmipp.planning.planners.request import AreaPlan, AreaRequest, path_length

__all__ = ["MAX_WAYPOINTS", "plan_random"]

#: Waypoints per robot and area at most (a bound on the work with an unlimited budget).
MAX_WAYPOINTS = 200


def _one_robot(request: AreaRequest, k: int, rng: np.random.Generator,
               spent: float) -> tuple[NDArray[np.intp], list[int]]:
    graph = request.graph
    s, t = int(request.starts[k]), int(request.goals[k])
    to_goal = graph.distances(t)  # the motion graph is symmetric
    limit = request.allowance(k, spent)
    route, length, stops = [s], 0.0, []
    open_cells = np.zeros(request.grid.n_cells, dtype=bool)
    open_cells[request.area_cells] = True
    open_cells[s] = False
    spm = request.travel.seconds_per_metre() if request.time_limit is not None else 0.0
    while len(stops) < MAX_WAYPOINTS:
        dist = graph.distances(route[-1])
        so_far = request.seconds(np.asarray(route)) if request.time_limit is not None else 0.0
        with np.errstate(invalid="ignore"):
            ok = open_cells & (length + dist + to_goal <= limit + 1e-9)
            if request.time_limit is not None:
                ok &= so_far + spm * (dist + to_goal) <= request.time_limit + 1e-9
        chosen = None
        pool = np.flatnonzero(ok)
        while pool.size:
            c = int(pool[rng.integers(pool.size)])
            leg = graph.leg(route[-1], c)
            full = np.concatenate([route, leg[1:], graph.leg(c, t)[1:]])
            if request.fits(k, full, spent):
                chosen = (c, leg)
                break
            pool = pool[pool != c]
        if chosen is None:
            break
        c, leg = chosen
        length += float(dist[c])
        route.extend(leg[1:].tolist())
        open_cells[leg] = False
        stops.append(c)
    cells = np.concatenate([route, graph.leg(route[-1], t)[1:]]).astype(np.intp)
    return cells, stops


def plan_random(request: AreaRequest) -> AreaPlan:
    """Random-waypoint paths for the team over one area (module doc).

    Returns
    -------
    AreaPlan
        ``q`` is the first waypoint, ``gain`` nan. Without a seed in the request the draws
        use seed 0.

    Raises
    ------
    ValueError
        If the budgets cannot be met (:meth:`AreaRequest.check_budgets`).
    """
    request.check_budgets()
    seed = request.seed if request.seed is not None else 0
    seq = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
    rngs = [
        np.random.default_rng(np.random.SeedSequence(
            seq.entropy, spawn_key=(*seq.spawn_key, k), pool_size=seq.pool_size))
        for k in range(request.n)
    ]
    plans, waypoints, spent = [], [], 0.0
    for k in range(request.n):
        cells, stops = _one_robot(request, k, rngs[k], spent)
        cost = path_length(request.grid, cells)
        spent += cost
        flags = () if stops else (PlanFlag.DIRECT,)
        plans.append(RobotPlan(k, int(request.starts[k]), int(request.goals[k]),
                               stops[0] if stops else None, math.nan, cells, cost, cost, flags))
        waypoints.append(np.array(stops, dtype=np.intp))
    return AreaPlan(tuple(plans), "random", tuple(waypoints))
