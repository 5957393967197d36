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
from scipy.sparse import csr_array
from scipy.sparse.csgraph import dijkstra

from rmipp.planning.grid import MOTION_MATRIX, Grid
from rmipp.planning.information import _validate, information_gains

__all__ = [
    "EdgeCosts",
    "Path",
    "PlanFlag",
    "RobotPlan",
    "TeamPlan",
    "UnreachableError",
    "path_cost",
    "path_lengths",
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
    """Exact gains on a covariance :func:`plan_team` has already checked (once per matrix)."""
    return information_gains(covariance, candidates=candidates, sensed=sensed, check=False)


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
    """Least-cost path from ``s`` to ``t`` (Dijkstra).

    Parameters
    ----------
    graph : networkx.DiGraph
        Motion graph, typically :attr:`planning.grid.Grid.graph`.
    s, t : int
        Source and target cells.
    weight : str, EdgeCosts or callable
        Edge attribute name, an :class:`EdgeCosts` (its sparse matrix is searched by
        :func:`scipy.sparse.csgraph.dijkstra`), or a networkx weight function
        ``(u, v, data) -> cost`` (searched by :func:`networkx.single_source_dijkstra`).
        ``"weight"`` on a :class:`~planning.grid.Grid`'s graph uses its
        :attr:`~planning.grid.Grid.motion_matrix`.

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
    O(E + V log V). The sparse search returns the path networkx's returns, ties included, on
    graphs whose adjacency is in sorted order (a :class:`~planning.grid.Grid`'s): scipy's
    Dijkstra gives the costs and the path is walked back from ``t`` with networkx's choice
    among equal-cost predecessors (the first its binary heap settles; see
    :func:`_sparse_path`).
    """
    for cell, role in ((s, "source"), (t, "target")):
        if cell not in graph:
            raise UnreachableError(s, t, f"{role} cell {cell} is blocked or not in the graph")
    matrix = weight.matrix if isinstance(weight, EdgeCosts) else (
        graph.graph.get(MOTION_MATRIX) if weight == "weight" else None)
    if matrix is not None:
        in_edges = weight.in_edges if isinstance(weight, EdgeCosts) else None
        return _sparse_path(matrix, int(s), int(t), in_edges)
    try:
        cost, cells = nx.single_source_dijkstra(graph, s, t, weight=weight)
    except nx.NetworkXNoPath:
        raise UnreachableError(s, t, "the cells lie in different connected regions") from None
    return Path(np.asarray(cells, dtype=np.intp), float(cost))


class _InEdges:
    """The in-edges of every node of a sparse cost matrix (CSR, columns sorted in each row):
    for node u, ``rows[indptr[u]:indptr[u + 1]]`` are its predecessors v and ``positions`` the
    CSR positions of the edges v -> u (their costs in ``matrix.data``; ``positions - row start``
    is u's place in v's sorted adjacency)."""

    def __init__(self, matrix: csr_array) -> None:
        nnz = matrix.indices.size
        order = csr_array((np.arange(1, nnz + 1, dtype=np.float64), matrix.indices,
                           matrix.indptr), shape=matrix.shape).tocsc()
        order.sort_indices()
        self.indptr = order.indptr
        self.rows = order.indices
        self.positions = order.data.astype(np.intp) - 1
        self.row_start = np.asarray(matrix.indptr)


def _sparse_path(matrix: csr_array, s: int, t: int, in_edges: _InEdges | None = None) -> Path:
    """Least-cost path on a sparse cost matrix, the one networkx's Dijkstra returns.

    The costs come from :func:`scipy.sparse.csgraph.dijkstra` (the same floating-point sums as
    networkx's). Among the predecessors v of a cell u with ``dist[v] + cost(v, u) == dist[u]``,
    networkx keeps the first its heap settles: heap order is (cost, insertion counter), and a
    cell is inserted for good while its own predecessor is settled, in that predecessor's
    adjacency order. So the settle order of two cells at the same cost is that of their
    predecessors, then their places in those adjacencies, and only ties need it: the path is
    walked back from ``t``, comparing those keys where two predecessors tie.
    """
    dist = dijkstra(matrix, directed=True, indices=s)
    if not math.isfinite(dist[t]):
        raise UnreachableError(s, t, "the cells lie in different connected regions")
    edges = in_edges if in_edges is not None else _InEdges(matrix)
    data = matrix.data
    parents: dict[int, tuple[int, int]] = {}
    keys: dict[int, tuple] = {s: (0.0, (), -1)}

    def parent(u: int) -> tuple[int, int]:
        """``(v, place of u in v's adjacency)`` of networkx's predecessor of u."""
        if u not in parents:
            a, b = edges.indptr[u], edges.indptr[u + 1]
            rows, pos = edges.rows[a:b], edges.positions[a:b]
            via = dist[rows] + data[pos]
            tight = np.flatnonzero(via == dist[u])
            first = dist[rows[tight]]
            tight = tight[first == first.min()]
            if tight.size > 1:  # predecessors at the same cost: the one settled first
                tight = tight[[min(range(tight.size), key=lambda i: key(int(rows[tight[i]])))]]
            v = int(rows[tight[0]])
            parents[u] = (v, int(pos[tight[0]] - edges.row_start[v]))
        return parents[u]

    def key(v: int) -> tuple:
        """networkx's settle order of v: (cost, its predecessor's key, its place there)."""
        if v not in keys:
            p, place = parent(v)
            keys[v] = (float(dist[v]), key(p), place)
        return keys[v]

    cells = [t]
    while cells[-1] != s:
        cells.append(parent(cells[-1])[0])
    return Path(np.array(cells[::-1], dtype=np.intp), float(dist[t]))


def path_lengths(matrix: csr_array, source: int, *, reverse: bool = False) -> NDArray[np.float64]:
    """Least cost from ``source`` to every cell (to ``source`` from every cell if ``reverse``),
    inf where unreachable, on a sparse cost matrix such as
    :attr:`~planning.grid.Grid.motion_matrix`."""
    graph = matrix.T.tocsr() if reverse else matrix
    return dijkstra(graph, directed=True, indices=int(source))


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
    every edge of a path by ``alpha`` (paper Sec. III-D). The costs are kept as a sparse matrix
    (:attr:`matrix`, searched by :func:`shortest_path` with scipy's Dijkstra); an instance is
    also a networkx weight function, and :attr:`costs` gives them as a dict.

    Parameters
    ----------
    graph : networkx.DiGraph
        Motion graph with Euclidean ``"weight"`` and integer cell nodes; it is never modified.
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
        base = graph.graph.get(MOTION_MATRIX)
        self.matrix: csr_array = (base if base is not None else _matrix_of(graph)).copy()
        self.matrix.data = np.array(self.matrix.data, dtype=float)  # writable
        n = self.matrix.shape[0]
        rows = np.repeat(np.arange(n, dtype=np.int64), np.diff(self.matrix.indptr))
        self._keys = rows * n + self.matrix.indices  # sorted: rows, then sorted columns
        self._costs: dict[tuple[int, int], float] | None = None
        self.in_edges = _InEdges(self.matrix)  # the structure never changes, only the costs

    @property
    def costs(self) -> dict[tuple[int, int], float]:
        """The current costs as ``{(u, v): cost}`` (built on first use after a change)."""
        if self._costs is None:
            n = self.matrix.shape[0]
            keys = self._keys.tolist()
            self._costs = {(k // n, k % n): w
                           for k, w in zip(keys, self.matrix.data.tolist(), strict=True)}
        return self._costs

    def __call__(self, u: int, v: int, data: dict) -> float:
        return self.costs[u, v]

    def _positions(self, cells: ArrayLike) -> NDArray[np.intp]:
        """Positions in :attr:`matrix` of the distinct edges of ``cells`` (ValueError if one
        is not an edge)."""
        seq = np.asarray(cells, dtype=np.int64).reshape(-1)
        u, v = seq[:-1], seq[1:]
        moved = u != v
        n = self.matrix.shape[0]
        if np.any((seq < 0) | (seq >= n)):
            raise ValueError(f"cells {seq.tolist()[:5]}...: expected cell indices below {n}")
        keys = np.unique(u[moved] * n + v[moved])
        pos = np.searchsorted(self._keys, keys)
        bad = (pos >= self._keys.size) | (self._keys[np.minimum(pos, self._keys.size - 1)] != keys)
        if np.any(bad):
            k = int(keys[np.flatnonzero(bad)[0]])
            raise ValueError(f"cells ({k // n}, {k % n}) are not joined by an edge of the graph")
        return pos

    def inflate(self, cells: ArrayLike) -> None:
        """Multiply by alpha the cost of every distinct edge traversed by ``cells``."""
        pos = self._positions(cells)
        if self.symmetric and pos.size:
            n = self.matrix.shape[0]
            keys = self._keys[pos]
            rev = (keys % n) * n + keys // n
            rpos = np.searchsorted(self._keys, rev)
            found = rpos < self._keys.size
            found[found] &= self._keys[rpos[found]] == rev[found]
            pos = np.union1d(pos, rpos[found])
        self.matrix.data[pos] *= self.alpha
        self._costs = None

    def cost(self, cells: ArrayLike) -> float:
        """Cost of a path under the current (inflated) costs (each traversal of an edge counts)."""
        seq = np.asarray(cells, dtype=np.int64).reshape(-1)
        moved = seq[:-1] != seq[1:]
        if not np.any(moved):
            return 0.0
        n = self.matrix.shape[0]
        keys = seq[:-1][moved] * n + seq[1:][moved]
        pos = np.searchsorted(self._keys, keys)
        ok = (pos < self._keys.size) & (self._keys[np.minimum(pos, self._keys.size - 1)] == keys)
        if not np.all(ok):
            k = int(keys[np.flatnonzero(~ok)[0]])
            raise ValueError(f"cells ({k // n}, {k % n}) are not joined by an edge of the graph")
        return float(sum(self.matrix.data[pos].tolist()))


def _matrix_of(graph: nx.DiGraph) -> csr_array:
    """The ``"weight"`` costs of a graph over integer cell nodes as a sparse matrix."""
    edges = list(graph.edges(data="weight"))
    nodes = list(graph.nodes)
    if not all(isinstance(c, int | np.integer) and c >= 0 for c in nodes):
        raise ValueError("EdgeCosts needs a graph over non-negative integer cells")
    n = max(nodes, default=-1) + 1
    if not edges:
        return csr_array((n, n))
    u, v, w = (np.array(col) for col in zip(*edges, strict=True))
    order = np.lexsort((v, u))
    return csr_array((w[order].astype(float), (u[order], v[order])), shape=(n, n))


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
        checked: dict[int, NDArray[np.float64]] = {}
        for k, c in enumerate(covs):
            if id(c) not in checked:
                checked[id(c)] = _validate(c, check_covariances)
            covs[k] = checked[id(c)]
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
    dist_s: list[NDArray[np.float64]] = []
    dist_t: list[NDArray[np.float64]] = []
    min_st = np.zeros(n)
    if budget is not None:
        gamma = float(budget)
        if not math.isfinite(gamma) or gamma < 0:
            raise ValueError(f"budget must be a finite number >= 0 metres, got {budget!r}")
        for k in range(n):
            dist_s.append(path_lengths(grid.motion_matrix, int(s_all[k])))
            dist_t.append(path_lengths(grid.motion_matrix, int(t_all[k]), reverse=True))
            if not math.isfinite(dist_s[k][int(t_all[k])]):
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
            if not (math.isfinite(dist_s[k][c]) and math.isfinite(dist_t[k][c])):
                raise UnreachableError(s, c if not math.isfinite(dist_s[k][c]) else t,
                                       f"robot {k}'s q = {c}")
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
