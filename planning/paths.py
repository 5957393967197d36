"""Dijkstra paths on G_d and the sequential greedy team planner (paper Sec. III-D, Alg. 1 l. 15-19).

Each robot, one after another, picks the cell q of highest mutual information in the area it is
about to explore (Krause et al. 2008), given its own measurements and the paths already planned
by the robots before it, and drives the shortest path s -> q -> t to its meeting cell t. Every
cell on that path is a planned sensing location. After a robot has planned, the cost of every
edge it traverses is multiplied by alpha, ``C(e_ij) = alpha C(e_ij)`` (paper Sec. III-D), so that
the next robots avoid redundant exploration. The inflation lives in an :class:`EdgeCosts` working
copy shared by the team for one planning round; the grid's graph keeps its Euclidean costs.

The total base (Euclidean) travel cost of the team in one area may be bounded by a budget gamma,
the constraint of paper eqs. 8 and 10.
"""

from __future__ import annotations

import enum
import itertools
import logging
import math
from collections.abc import Callable, Hashable, Iterable, Sequence
from dataclasses import dataclass, field
from functools import partial
from typing import Any

import networkx as nx
import numpy as np
from numpy.typing import ArrayLike, NDArray

from rmipp.planning.grid import Grid
from rmipp.planning.information import information_gains

__all__ = [
    "EdgeCosts",
    "Path",
    "PlanFlag",
    "RobotPlan",
    "TeamPlan",
    "UnreachableError",
    "path_cost",
    "plan_team",
    "shortest_path",
    "waypoints",
]

logger = logging.getLogger(__name__)

Weight = str | Callable[[Any, Any, dict], float]
#: ``gain(candidates, sensed) -> (N,)`` information gains of one robot (-inf off the candidates).
GainFunction = Callable[[NDArray[np.intp], NDArray[np.intp]], NDArray[np.float64]]


def _exact_gains(covariance: NDArray[np.float64], candidates: NDArray[np.intp],
                 sensed: NDArray[np.intp]) -> NDArray[np.float64]:
    return information_gains(covariance, candidates=candidates, sensed=sensed)


class UnreachableError(ValueError):
    """No path joins ``source`` to ``target`` in the motion graph (or one is not a free cell)."""

    def __init__(self, source: Hashable, target: Hashable, reason: str = "") -> None:
        self.source = source
        self.target = target
        detail = f": {reason}" if reason else ""
        super().__init__(f"no path from cell {source} to cell {target}{detail}")


@dataclass(frozen=True, eq=False)
class Path:
    """A path as its sequence of cells and its cost under the weights used to find it."""

    cells: NDArray[np.intp]
    cost: float

    def __len__(self) -> int:
        return len(self.cells)


def shortest_path(graph: nx.DiGraph, s: int, t: int, weight: Weight = "weight") -> Path:
    """Least-cost path from ``s`` to ``t`` (Dijkstra, via :func:`networkx.single_source_dijkstra`).

    Parameters
    ----------
    graph : networkx.DiGraph
        Motion graph, typically :attr:`planning.grid.Grid.graph`.
    s, t : int
        Source and target cells.
    weight : str or callable
        Edge attribute name or a networkx weight function ``(u, v, data) -> cost``.

    Returns
    -------
    Path
        ``cells`` from ``s`` to ``t`` inclusive (just ``[s]`` when ``s == t``) and its cost.

    Raises
    ------
    UnreachableError
        If ``s`` or ``t`` is not a node (a blocked or unknown cell) or ``t`` cannot be reached.

    Notes
    -----
    O(E + V log V) with a binary heap.
    """
    for cell, role in ((s, "source"), (t, "target")):
        if cell not in graph:
            raise UnreachableError(s, t, f"{role} cell {cell} is blocked or not in the graph")
    try:
        cost, cells = nx.single_source_dijkstra(graph, s, t, weight=weight)
    except nx.NetworkXNoPath:
        raise UnreachableError(s, t, "the cells lie in different connected regions") from None
    return Path(np.asarray(cells, dtype=np.intp), float(cost))


def _edges(cells: ArrayLike) -> list[tuple[int, int]]:
    seq = np.asarray(cells, dtype=np.intp).tolist()
    return [(u, v) for u, v in itertools.pairwise(seq) if u != v]


def path_cost(graph: nx.DiGraph, cells: ArrayLike, weight: str = "weight") -> float:
    """Sum of the ``weight`` attribute over the consecutive edges of ``cells``, ``C(l_ij)``."""
    total = 0.0
    for u, v in _edges(cells):
        try:
            total += graph.edges[u, v][weight]
        except KeyError:
            raise ValueError(f"cells {u} -> {v} are not joined by an edge of the graph") from None
    return total


class EdgeCosts:
    """Working copy of the edge costs for one planning round, with alpha inflation.

    Starts from the ``"weight"`` attribute of ``graph``; :meth:`inflate` multiplies the cost of
    every edge of a path by ``alpha`` (paper Sec. III-D). An instance is a networkx weight
    function, so it can be passed as ``weight=`` to :func:`shortest_path`.

    Parameters
    ----------
    graph : networkx.DiGraph
        Motion graph with Euclidean ``"weight"``; it is never modified.
    alpha : float
        Inflation factor, ``alpha >= 1`` (1 disables inflation).
    symmetric : bool
        Also inflate the reverse edge ``v -> u`` of each traversed edge ``u -> v`` (default), as
        driving back over the same cells senses nothing new either.
    """

    def __init__(self, graph: nx.DiGraph, alpha: float, *, symmetric: bool = True) -> None:
        a = float(alpha)
        if not math.isfinite(a) or a < 1.0:
            raise ValueError(f"alpha must be a finite number >= 1, got {alpha!r}")
        self.graph = graph
        self.alpha = a
        self.symmetric = bool(symmetric)
        self.costs: dict[tuple[int, int], float] = {
            (u, v): float(w) for u, v, w in graph.edges(data="weight")
        }

    def __call__(self, u: int, v: int, data: dict) -> float:
        return self.costs[u, v]

    def inflate(self, cells: ArrayLike) -> None:
        """Multiply by alpha the cost of every distinct edge traversed by ``cells``."""
        edges = set(_edges(cells))
        if self.symmetric:
            edges |= {(v, u) for u, v in edges if (v, u) in self.costs}
        for e in edges:
            self.costs[e] *= self.alpha

    def cost(self, cells: ArrayLike) -> float:
        """Cost of a path under the current (inflated) costs."""
        try:
            return float(sum(self.costs[e] for e in _edges(cells)))
        except KeyError as err:
            raise ValueError(
                f"cells {err.args[0]} are not joined by an edge of the graph"
            ) from None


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


@dataclass(frozen=True, eq=False)
class TeamPlan:
    """Result of :func:`plan_team`: per-robot plans in planning order."""

    robots: tuple[RobotPlan, ...]
    alpha: float
    budget: float | None
    edge_costs: EdgeCosts = field(repr=False)

    @property
    def paths(self) -> list[NDArray[np.intp]]:
        """Path cells of each robot."""
        return [r.cells for r in self.robots]

    @property
    def total_cost(self) -> float:
        """Sum over robots of the Euclidean path lengths (left side of eq. 10's constraint)."""
        return float(sum(r.cost for r in self.robots))

    @property
    def total_inflated_cost(self) -> float:
        """Sum over robots of the inflated path costs."""
        return float(sum(r.inflated_cost for r in self.robots))

    @property
    def planned_cells(self) -> NDArray[np.intp]:
        """Union of every robot's path cells, sorted."""
        return np.unique(np.concatenate(self.paths)).astype(np.intp)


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
    Deterministic: ties in gain go to the lowest cell index, Dijkstra ties follow networkx's
    order over the grid's sorted adjacency.
    """
    if redundancy != 1:  # beyond the paper; imported here, the module builds on this one
        from rmipp.planning.redundancy import plan_redundant

        return plan_redundant(grid, starts=starts, goals=goals, area_cells=area_cells,
                              redundancy=redundancy, covariances=covariances, sensed=sensed,
                              alpha=alpha, budget=budget, symmetric=symmetric, gains=gains)
    s_all = _cell_list(grid, np.atleast_1d(starts), "starts")
    t_all = _cell_list(grid, np.atleast_1d(goals), "goals")
    n = len(s_all)
    if len(t_all) != n or n == 0:
        raise ValueError(
            f"starts and goals must list the same n >= 1 robots, got {n} and {len(t_all)}"
        )
    cand = grid.free_cells(np.unique(np.asarray(area_cells).reshape(-1)))
    if cand.size == 0:
        raise ValueError("area_cells holds no free cell to explore")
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
        gains = [partial(_exact_gains, c) for c in covs]
    if len(gains) != n:
        what = "one matrix" if covariances is not None else "one gain function"
        name = "covariances" if covariances is not None else "gains"
        raise ValueError(f"{name} must hold {what} per robot ({n}), got {len(gains)}")
    if sensed is None:
        own = [np.empty(0, np.intp)] * n
    else:
        if len(sensed) != n:
            raise ValueError(f"sensed must hold one cell list per robot ({n}), got {len(sensed)}")
        own = [
            np.empty(0, np.intp) if x is None
            else grid.check_cells(np.asarray(x).reshape(-1)) for x in sensed
        ]
    graph = grid.graph
    costs = EdgeCosts(graph, alpha, symmetric=symmetric)

    gamma: float | None = None
    dist_s: list[dict[int, float]] = []
    dist_t: list[dict[int, float]] = []
    min_st = np.zeros(n)
    if budget is not None:
        gamma = float(budget)
        if not math.isfinite(gamma) or gamma < 0:
            raise ValueError(f"budget must be a finite number >= 0 metres, got {budget!r}")
        rev = graph.reverse(copy=False)
        for k in range(n):
            dist_s.append(nx.single_source_dijkstra_path_length(graph, int(s_all[k])))
            dist_t.append(nx.single_source_dijkstra_path_length(rev, int(t_all[k])))
            if int(t_all[k]) not in dist_s[k]:
                raise UnreachableError(int(s_all[k]), int(t_all[k]), f"goal of robot {k}")
            min_st[k] = dist_s[k][int(t_all[k])]
        if min_st.sum() > gamma * (1 + 1e-12):
            raise ValueError(
                f"budget {gamma:g} m is below {min_st.sum():g} m, the sum of the robots' "
                "shortest start-to-goal lengths"
            )
    tol = 1e-9 * max(1.0, gamma or 0.0)

    plans: list[RobotPlan] = []
    shared: list[NDArray[np.intp]] = []
    spent = 0.0
    for k in range(n):
        s, t = int(s_all[k]), int(t_all[k])
        sensed_k = np.unique(np.concatenate([own[k], *shared])).astype(np.intp)
        gain_k = np.asarray(gains[k](cand, sensed_k), float)
        g_c = gain_k[cand]
        order = cand[np.argsort(-g_c, kind="stable")]
        order = order[np.isfinite(gain_k[order])]
        allowance = math.inf if gamma is None else gamma - spent - float(min_st[k + 1 :].sum())
        flags: list[PlanFlag] = []
        if order.size == 0:
            flags.append(PlanFlag.NO_CANDIDATE)
        q: int | None = None
        for rank, c in enumerate(order.tolist()):
            if gamma is None:
                q = c
                break
            if c not in dist_s[k] or c not in dist_t[k]:
                raise UnreachableError(s, c if c not in dist_s[k] else t, f"robot {k}'s q = {c}")
            if dist_s[k][c] + dist_t[k][c] <= allowance + tol:
                q = c
                if rank > 0:
                    flags.append(PlanFlag.Q_FALLBACK)
                break
        if q is None:
            flags.append(PlanFlag.DIRECT)
            route = shortest_path(graph, s, t, weight=costs).cells
            if path_cost(graph, route) > allowance + tol:
                route = shortest_path(graph, s, t).cells
            gain = math.nan
        else:
            leg1 = shortest_path(graph, s, q, weight=costs)
            leg2 = shortest_path(graph, q, t, weight=costs)
            route = np.concatenate([leg1.cells, leg2.cells[1:]])
            if path_cost(graph, route) > allowance + tol:
                flags.append(PlanFlag.BASE_ROUTE)
                route = np.concatenate(
                    [shortest_path(graph, s, q).cells, shortest_path(graph, q, t).cells[1:]]
                )
            gain = float(gain_k[q])
        base = path_cost(graph, route)
        inflated = costs.cost(route)
        costs.inflate(route)
        spent += base
        shared.append(route)
        plans.append(RobotPlan(k, s, t, q, gain, route.astype(np.intp), base, inflated,
                               tuple(flags)))
        logger.debug("robot %d: q=%s gain=%.4g cost=%.3f flags=%s", k, q, gain, base, flags)
    return TeamPlan(tuple(plans), costs.alpha, gamma, costs)


def waypoints(grid: Grid, cells: Iterable[int] | ArrayLike) -> NDArray[np.float64]:
    """Cell centres (k, 2) in metres along a path, consecutive repeated cells dropped."""
    arr = cells if isinstance(cells, np.ndarray) else np.asarray(list(cells), dtype=np.intp)
    idx = grid.check_cells(arr).reshape(-1)
    if idx.size == 0:
        return np.empty((0, 2))
    keep = np.concatenate(([True], idx[1:] != idx[:-1]))
    return np.array(grid.centres[idx[keep]])
