"""Redundancy-aware planning: every planned region of an area sensed by at least k robots.

The paper's sequential planner (Sec. III-D) spreads the team: each robot picks the cell of
highest mutual information given the paths of the robots before it, and the edges those robots
drove cost alpha times more. Every region is then sensed by one robot, and a region only one
robot sensed is one no fusion scheme can verify (``docs/fusion.md``, the lower bound): its
readings may be the truth or an attacker's lie, and a resilient fusion must either trust it or
ignore it. ``[planning] redundancy = k`` trades information for verifiability: the robots plan
in *squads* of at least k (consecutive in the planning order, ``n // k`` squads, the first
``n mod (n // k)`` one robot larger); the first robot of every squad, its *leader*, plans with
the paper's planner among the leaders only (:func:`~rmipp.planning.paths.plan_team`); every
other member drives the shortest path to the leader's start, the leader's whole path, and the
shortest path from the leader's goal to its own. So every cell of a leader's path is sensed by
every member of its squad (at least k robots); only the short legs between a member's own start
or goal and its leader's are sensed by fewer. With k = F + 1 a squad always holds an honest
robot (at most F attackers), so no attacker has a region of its own.

This is the resilient-maximisation idea of Tzoumas, Gatsis, Jadbabaie and Pappas ("Resilient
monotone submodular function maximization", IEEE CDC 2017) and of Schlotfeldt, Tzoumas, Thakur,
Atanasov and Pappas ("Resilient active information gathering with mobile robots", IEEE/RSJ IROS
2018), who plan so that losing the information of any F robots costs a bounded share: here the
loss is bounded by construction, since any F robots' readings are duplicated by a robot outside
them, at the price of n / k distinct paths per area instead of n (the mutual information of the
team's planned cells is what is given up; measured in ``docs/fusion.md``).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rmipp.planning.grid import Grid
from rmipp.planning.paths import (
    GainFunction,
    RobotPlan,
    TeamPlan,
    path_cost,
    plan_team,
    shortest_path,
)

__all__ = ["plan_redundant", "squads"]


def squads(n: int, k: int) -> list[list[int]]:
    """Robots 0..n-1 in ``n // k`` squads of consecutive robots, sizes k or more (the first
    ``n mod (n // k)`` squads one robot larger); the first member of each is its leader."""
    if int(n) != n or n < 1:
        raise ValueError(f"n={n!r}: expected a team of at least one robot")
    if int(k) != k or not 1 <= k <= n:
        raise ValueError(f"redundancy={k!r}: expected an integer in [1, n = {n}]")
    count = n // k
    sizes = [n // count + (s < n % count) for s in range(count)]
    bounds = np.concatenate([[0], np.cumsum(sizes)])
    return [list(range(int(bounds[s]), int(bounds[s + 1]))) for s in range(count)]


def _follow(grid: Grid, start: int, goal: int, leader: NDArray[np.intp]) -> NDArray[np.intp]:
    """start -> the leader's start, the leader's path, the leader's goal -> goal (shortest
    legs on the grid's Euclidean costs)."""
    head = shortest_path(grid.graph, start, int(leader[0])).cells
    tail = shortest_path(grid.graph, int(leader[-1]), goal).cells
    return np.concatenate([head, leader[1:], tail[1:]]).astype(np.intp)


def plan_redundant(
    grid: Grid,
    *,
    starts: ArrayLike,
    goals: ArrayLike,
    area_cells: ArrayLike,
    redundancy: int,
    covariances: Sequence[ArrayLike] | ArrayLike | None = None,
    sensed: Sequence[ArrayLike | None] | None = None,
    alpha: float,
    budget: float | None = None,
    symmetric: bool = True,
    gains: Sequence[GainFunction] | None = None,
    check_covariances: bool = True,
) -> TeamPlan:
    """The team's paths for one area with every leader path sensed by a squad of k robots.

    Parameters are those of :func:`~rmipp.planning.paths.plan_team` (which calls this when its
    ``redundancy`` is not 1), and ``redundancy``: k, the smallest squad (module docstring).

    Returns
    -------
    TeamPlan
        One :class:`~rmipp.planning.paths.RobotPlan` per robot, in robot order; a follower's
        ``q`` is its leader's and its ``gain`` nan (it did not choose); ``edge_costs`` are the
        leaders' planning costs.

    Raises
    ------
    ValueError
        ``redundancy`` not in [1, n], or a finite ``budget`` (the followers' paths are not
        budgeted).
    """
    s_all = np.atleast_1d(np.asarray(starts)).astype(np.intp)
    t_all = np.atleast_1d(np.asarray(goals)).astype(np.intp)
    n = len(s_all)
    teams = squads(n, redundancy)
    if budget is not None:
        raise ValueError(f"budget={budget!r}: redundancy = {redundancy} plans without a budget")
    leaders = [team[0] for team in teams]

    def pick(values):
        if values is None:
            return None
        return [values[i] for i in leaders]

    plan = plan_team(
        grid, starts=s_all[leaders], goals=t_all[leaders], area_cells=area_cells,
        covariances=pick(None if covariances is None else list(covariances)),
        sensed=pick(sensed), alpha=alpha, budget=None, symmetric=symmetric,
        gains=pick(gains), check_covariances=check_covariances,
    )
    robots: list[RobotPlan | None] = [None] * n
    for team, lead in zip(teams, plan.robots, strict=True):
        for member in team:
            if member == team[0]:
                robots[member] = RobotPlan(member, lead.start, lead.goal, lead.q, lead.gain,
                                           lead.cells, lead.cost, lead.inflated_cost, lead.flags)
                continue
            cells = _follow(grid, int(s_all[member]), int(t_all[member]), lead.cells)
            robots[member] = RobotPlan(member, int(s_all[member]), int(t_all[member]), lead.q,
                                       float("nan"), cells, path_cost(grid.graph, cells),
                                       plan.edge_costs.cost(cells), lead.flags)
    return TeamPlan(tuple(robots), plan.alpha, None, plan.edge_costs)
