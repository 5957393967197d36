"""The sequential greedy team planner (paper Sec. III-D, Alg. 1 l. 15-19).

Each robot, one after another, picks the cell q of highest mutual information in the area it is
about to explore (Krause et al. 2008), given its own measurements and the paths already planned
by the robots before it, and drives the shortest path s -> q -> t to its meeting cell t. Every
cell on that path is a planned sensing location. After a robot has planned, the cost of every
edge it traverses is multiplied by alpha, ``C(e_ij) = alpha C(e_ij)`` (paper Sec. III-D), so that
the next robots avoid redundant exploration. The inflation lives in an :class:`EdgeCosts` working
copy shared by the team for one planning round; the grid's graph keeps its Euclidean costs.
The paths themselves (Dijkstra on G_d, the edge costs) are :mod:`rmipp.planning.shortest_paths`,
re-exported here.

The total base (Euclidean) travel cost of the team in one area may be bounded by a budget gamma,
the constraint of paper eqs. 8 and 10.
"""

from __future__ import annotations

import enum
import logging
import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from functools import partial

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rmipp.planning.grid import Grid
from rmipp.planning.information import _validate, information_gains
from rmipp.planning.shortest_paths import (
    EdgeCosts,
    Path,
    UnreachableError,
    path_cost,
    path_lengths,
    shortest_path,
)

__all__ = [
    "EdgeCosts",
    "GainFunction",
    "Path",
    "PlanFlag",
    "RobotPlan",
    "RobotPlans",
    "TeamPlan",
    "UnreachableError",
    "path_cost",
    "path_lengths",
    "plan_team",
    "shortest_path",
    "waypoints",
]

logger = logging.getLogger(__name__)

#: ``gain(candidates, sensed) -> (N,)`` information gains of one robot (-inf off the candidates).
GainFunction = Callable[[NDArray[np.intp], NDArray[np.intp]], NDArray[np.float64]]


def _exact_gains(covariance: NDArray[np.float64], candidates: NDArray[np.intp],
                 sensed: NDArray[np.intp]) -> NDArray[np.float64]:
    """Exact gains on a covariance :func:`plan_team` has already checked (once per matrix)."""
    return information_gains(covariance, candidates=candidates, sensed=sensed, check=False)


class PlanFlag(enum.StrEnum):
    """Why a robot's plan differs from the unconstrained greedy choice."""

    Q_FALLBACK = "q_fallback"
    """The budget ruled out the highest-gain cell; a lower-gain q was used."""
    BASE_ROUTE = "base_route"
    """The inflated route through q exceeded the budget; the shortest Euclidean one is used."""
    DIRECT = "direct"
    """No intermediate cell fits the budget (or none has finite gain): the robot goes s -> t."""
    NO_CANDIDATE = "no_candidate"
    """Every free cell of the area is already sensed (all gains are -inf)."""


@dataclass(frozen=True, eq=False)
class RobotPlan:
    """One robot's plan for an area: its path s -> q -> t and why it was chosen.

    Attributes
    ----------
    robot : int
        Position in the planning order.
    start, goal : int
        Cells s and t.
    q : int or None
        Intermediate cell of highest mutual information (None for a direct path).
    gain : float
        Information gain of q when it was chosen (nan for a direct path).
    cells : ndarray of int
        The path, s first and t last: the planned sensing locations.
    cost : float
        Euclidean length of the path (the budget's ``C(l_st^k)``).
    inflated_cost : float
        Cost of the path under the team's alpha-inflated costs when it was planned.
    flags : tuple of PlanFlag
    """

    robot: int
    start: int
    goal: int
    q: int | None
    gain: float
    cells: NDArray[np.intp]
    cost: float
    inflated_cost: float
    flags: tuple[PlanFlag, ...] = ()


class RobotPlans:
    """What a team's plan derives from its ``robots`` (a tuple of :class:`RobotPlan`): shared
    by :class:`TeamPlan` and the planners' :class:`rmipp.planning.planners.request.AreaPlan`."""

    robots: tuple[RobotPlan, ...]

    @property
    def paths(self) -> list[NDArray[np.intp]]:
        """Path cells of each robot."""
        return [r.cells for r in self.robots]

    @property
    def total_cost(self) -> float:
        """Sum over robots of the Euclidean path lengths (left side of eq. 10's constraint)."""
        return float(sum(r.cost for r in self.robots))

    @property
    def planned_cells(self) -> NDArray[np.intp]:
        """Union of every robot's path cells, sorted."""
        return np.unique(np.concatenate(self.paths)).astype(np.intp)


@dataclass(frozen=True, eq=False)
class TeamPlan(RobotPlans):
    """Result of :func:`plan_team`: per-robot plans in planning order."""

    robots: tuple[RobotPlan, ...]
    alpha: float
    budget: float | None
    edge_costs: EdgeCosts = field(repr=False)

    @property
    def total_inflated_cost(self) -> float:
        """Sum over robots of the inflated path costs."""
        return float(sum(r.inflated_cost for r in self.robots))



def _cell_list(grid: Grid, values: ArrayLike, name: str) -> NDArray[np.intp]:
    arr = np.asarray(values)
    if arr.ndim != 1:
        raise ValueError(f"{name} must be a 1-D sequence of cell indices, got shape {arr.shape}")
    idx = grid.check_cells(arr)
    blocked = idx[~grid.free[idx]]
    if blocked.size:
        raise ValueError(f"{name} contains blocked cells {blocked[:5].tolist()}")
    return idx


def plan_team(
    grid: Grid,
    *,
    starts: ArrayLike,
    goals: ArrayLike,
    area_cells: ArrayLike,
    covariances: Sequence[ArrayLike] | ArrayLike | None = None,
    sensed: Sequence[ArrayLike | None] | None = None,
    alpha: float,
    budget: float | None = None,
    symmetric: bool = True,
    gains: Sequence[GainFunction] | None = None,
    check_covariances: bool = True,
    redundancy: int = 1,
) -> TeamPlan:
    """Sequential greedy informative paths for the team over one area (paper Alg. 1 l. 15-19).

    Robot ``k`` (in index order) sets its sensed set to its own measured cells plus every cell on
    the paths of robots ``0..k-1``, picks ``q_k``, the free cell of the area with the highest
    information gain under its own prior covariance (:func:`planning.information.information_gains`,
    Krause et al. 2008, eq. 5), plans the Dijkstra paths ``s -> q_k`` and ``q_k -> t`` on the
    team's current costs, and then multiplies the cost of every traversed edge by ``alpha``.

    Parameters
    ----------
    grid : Grid
        Environment; paths use :attr:`Grid.graph`.
    starts, goals : array_like of int, shape (n,)
        Free cells s_k and t_k of each robot.
    area_cells : array_like of int
        Cells of the area being explored (blocked ones are ignored); the candidates for q.
    covariances : sequence of n arrays (N, N) or array (n, N, N), optional
        Prior covariance over all N cells of each robot's own GP (the exact gains). Exactly one
        of ``covariances`` and ``gains`` is given.
    sensed : sequence of n arrays of cells (or None), optional
        Cells each robot has already measured.
    alpha : float
        Edge-cost inflation, ``alpha >= 1``.
    budget : float, optional
        Travel budget gamma for the area: the sum of the robots' Euclidean path lengths stays
        ``<= gamma`` (paper eq. 10). Robot ``k`` may spend what is left after robots ``0..k-1``
        minus the shortest ``s -> t`` lengths of robots ``k+1..n-1`` (reserved so that every later
        robot can still reach its goal). It takes the highest-gain q whose shortest detour
        ``d(s, q) + d(q, t)`` fits (flag ``q_fallback`` if that is not the best q); if the inflated
        route through q is too long it drives the shortest Euclidean one (``base_route``); if no
        q fits it goes straight to t (``direct``).
    symmetric : bool
        Inflate both directions of a traversed edge (see :class:`EdgeCosts`).
    gains : sequence of n callables, optional
        ``gains[k](candidates, sensed) -> (N,)`` instead of a covariance: robot k's information
        gains (for example :class:`planning.local_information.LocalGains`, which needs no N x N
        matrix).
    check_covariances : bool
        Check each distinct covariance (robots may share one) once for finiteness and symmetry
        (default). ``False`` skips the check, for covariances the caller built itself, finite
        and exactly symmetric (an SE kernel of the cell centres).
    redundancy : int
        1 (default): the paper's planner. k > 1: squads of at least k robots share every path
        (:func:`planning.redundancy.plan_redundant`, beyond the paper).

    Returns
    -------
    TeamPlan

    Raises
    ------
    UnreachableError
        If the selected q or the goal cannot be reached from the start.
    ValueError
        On inconsistent sizes, blocked or out-of-range cells, an area without free cells, or a
        budget below the sum of the shortest ``s -> t`` lengths.

    Notes
    -----
    Deterministic: ties in gain go to the lowest cell index; among paths of equal cost the one
    scipy's Dijkstra settles first (:func:`shortest_path`). The budget's detour lengths come from
    one search from each start and one to each goal (:func:`path_lengths`).
    """
    if redundancy != 1:  # beyond the paper; imported here, the module builds on this one
        from rmipp.planning.redundancy import plan_redundant

        return plan_redundant(grid, starts=starts, goals=goals, area_cells=area_cells,
                              redundancy=redundancy, covariances=covariances, sensed=sensed,
                              alpha=alpha, budget=budget, symmetric=symmetric, gains=gains,
                              check_covariances=check_covariances)
    s_all, t_all = _ends(grid, starts, goals)
    cand = grid.free_cells(np.unique(np.asarray(area_cells).reshape(-1)))
    if cand.size == 0:
        raise ValueError("area_cells holds no free cell to explore")
    gain_of = _gain_functions(grid, len(s_all), covariances, gains, check_covariances)
    own = _own_cells(grid, len(s_all), sensed)
    costs = EdgeCosts(grid.graph, alpha, symmetric=symmetric)
    limit = _Budget.of(grid, s_all, t_all, budget)
    plans: list[RobotPlan] = []
    for k in range(len(s_all)):
        sensed_k = np.unique(np.concatenate([own[k], *(r.cells for r in plans)])).astype(np.intp)
        gain_k = np.asarray(gain_of[k](cand, sensed_k), float)
        plans.append(_robot_plan(grid, costs, limit, k, int(s_all[k]), int(t_all[k]), cand,
                                 gain_k, spent=sum(r.cost for r in plans)))
    return TeamPlan(tuple(plans), costs.alpha, limit.gamma, costs)


def _ends(grid: Grid, starts: ArrayLike, goals: ArrayLike) -> tuple[NDArray[np.intp], ...]:
    """The checked start and goal cells of the n >= 1 robots."""
    s_all = _cell_list(grid, np.atleast_1d(starts), "starts")
    t_all = _cell_list(grid, np.atleast_1d(goals), "goals")
    if len(t_all) != len(s_all) or len(s_all) == 0:
        raise ValueError(
            f"starts and goals must list the same n >= 1 robots, got {len(s_all)} and "
            f"{len(t_all)}"
        )
    return s_all, t_all


def _gain_functions(grid: Grid, n: int, covariances: Sequence[ArrayLike] | ArrayLike | None,
                    gains: Sequence[GainFunction] | None,
                    check: bool) -> Sequence[GainFunction]:
    """Every robot's gain function: the caller's, or the exact gains of its covariance (each
    distinct matrix checked once, unless ``check`` is False)."""
    if (covariances is None) == (gains is None):
        raise ValueError("plan_team needs exactly one of covariances and gains")
    if gains is None:
        covs = [np.asarray(c, dtype=float) for c in covariances]
        big_n = grid.n_cells
        for k, c in enumerate(covs):
            if c.shape != (big_n, big_n):
                raise ValueError(
                    f"covariances[{k}] must have shape ({big_n}, {big_n}), got {c.shape}"
                )
        checked: dict[int, NDArray[np.float64]] = {}
        for k, c in enumerate(covs):
            if id(c) not in checked:
                checked[id(c)] = _validate(c, check)
            covs[k] = checked[id(c)]
        gains = [partial(_exact_gains, c) for c in covs]
    if len(gains) != n:
        what = "one matrix" if covariances is not None else "one gain function"
        name = "covariances" if covariances is not None else "gains"
        raise ValueError(f"{name} must hold {what} per robot ({n}), got {len(gains)}")
    return gains


def _own_cells(grid: Grid, n: int,
               sensed: Sequence[ArrayLike | None] | None) -> list[NDArray[np.intp]]:
    """The cells every robot has measured itself (checked)."""
    if sensed is None:
        return [np.empty(0, np.intp)] * n
    if len(sensed) != n:
        raise ValueError(f"sensed must hold one cell list per robot ({n}), got {len(sensed)}")
    return [np.empty(0, np.intp) if x is None
            else grid.check_cells(np.asarray(x).reshape(-1)) for x in sensed]


@dataclass(frozen=True)
class _Budget:
    """The area's travel budget gamma (paper eq. 10) and the lengths that divide it: the least
    lengths from every start and to every goal, and the robots' shortest start-to-goal ones."""

    gamma: float | None
    dist_s: list[NDArray[np.float64]]
    dist_t: list[NDArray[np.float64]]
    min_st: NDArray[np.float64]

    @property
    def tol(self) -> float:
        return 1e-9 * max(1.0, self.gamma or 0.0)

    @classmethod
    def of(cls, grid: Grid, s_all: NDArray[np.intp], t_all: NDArray[np.intp],
           budget: float | None) -> _Budget:
        n = len(s_all)
        if budget is None:
            return cls(None, [], [], np.zeros(n))
        gamma = float(budget)
        if not math.isfinite(gamma) or gamma < 0:
            raise ValueError(f"budget must be a finite number >= 0 metres, got {budget!r}")
        dist_s = [path_lengths(grid.motion_matrix, int(s)) for s in s_all]
        dist_t = [path_lengths(grid.motion_matrix, int(t), reverse=True) for t in t_all]
        min_st = np.zeros(n)
        for k in range(n):
            if not math.isfinite(dist_s[k][int(t_all[k])]):
                raise UnreachableError(int(s_all[k]), int(t_all[k]), f"goal of robot {k}")
            min_st[k] = dist_s[k][int(t_all[k])]
        if min_st.sum() > gamma * (1 + 1e-12):
            raise ValueError(
                f"budget {gamma:g} m is below {min_st.sum():g} m, the sum of the robots' "
                "shortest start-to-goal lengths"
            )
        return cls(gamma, dist_s, dist_t, min_st)

    def allowance(self, k: int, spent: float) -> float:
        """What robot k may drive: the budget left after robots 0..k-1 minus the shortest
        start-to-goal lengths of the robots after it."""
        if self.gamma is None:
            return math.inf
        return self.gamma - spent - float(self.min_st[k + 1 :].sum())

    def first_fitting(self, k: int, s: int, t: int, order: NDArray[np.intp],
                      allowance: float) -> tuple[int | None, list[PlanFlag]]:
        """The first cell of ``order`` (by decreasing gain) whose shortest detour s -> q -> t
        fits ``allowance``, and the flag if it is not the first."""
        for rank, c in enumerate(order.tolist()):
            if self.gamma is None:
                return c, []
            d_s, d_t = self.dist_s[k][c], self.dist_t[k][c]
            if not (math.isfinite(d_s) and math.isfinite(d_t)):
                far = c if not math.isfinite(d_s) else t
                raise UnreachableError(s, far, f"robot {k}'s q = {c}")
            if d_s + d_t <= allowance + self.tol:
                return c, [PlanFlag.Q_FALLBACK] if rank > 0 else []
        return None, []


def _robot_plan(grid: Grid, costs: EdgeCosts, limit: _Budget, k: int, s: int, t: int,
                cand: NDArray[np.intp], gain_k: NDArray[np.float64], *,
                spent: float) -> RobotPlan:
    """Robot k's q, its route s -> q -> t on the team's costs (or the Euclidean one, or s -> t,
    within the budget), and the inflation of that route's edges."""
    graph = grid.graph
    order = cand[np.argsort(-gain_k[cand], kind="stable")]
    order = order[np.isfinite(gain_k[order])]
    allowance = limit.allowance(k, spent)
    flags = [PlanFlag.NO_CANDIDATE] if order.size == 0 else []
    q, fallback = limit.first_fitting(k, s, t, order, allowance)
    flags += fallback
    if q is None:
        flags.append(PlanFlag.DIRECT)
        route = shortest_path(graph, s, t, weight=costs).cells
        if path_cost(graph, route) > allowance + limit.tol:
            route = shortest_path(graph, s, t).cells
        gain = math.nan
    else:
        leg1 = shortest_path(graph, s, q, weight=costs)
        leg2 = shortest_path(graph, q, t, weight=costs)
        route = np.concatenate([leg1.cells, leg2.cells[1:]])
        if path_cost(graph, route) > allowance + limit.tol:
            flags.append(PlanFlag.BASE_ROUTE)
            route = np.concatenate(
                [shortest_path(graph, s, q).cells, shortest_path(graph, q, t).cells[1:]]
            )
        gain = float(gain_k[q])
    base = path_cost(graph, route)
    inflated = costs.cost(route)
    costs.inflate(route)
    logger.debug("robot %d: q=%s gain=%.4g cost=%.3f flags=%s", k, q, gain, base, flags)
    return RobotPlan(k, s, t, q, gain, route.astype(np.intp), base, inflated, tuple(flags))


def waypoints(grid: Grid, cells: Iterable[int] | ArrayLike) -> NDArray[np.float64]:
    """Cell centres (k, 2) in metres along a path, consecutive repeated cells dropped."""
    arr = cells if isinstance(cells, np.ndarray) else np.asarray(list(cells), dtype=np.intp)
    idx = grid.check_cells(arr).reshape(-1)
    if idx.size == 0:
        return np.empty((0, 2))
    keep = np.concatenate(([True], idx[1:] != idx[:-1]))
    return np.array(grid.centres[idx[keep]])
