"""Least-cost paths on the motion graph G_d and the alpha-inflated edge costs (paper Sec. III-D).

:func:`shortest_path` is Dijkstra's search, on the grid's sparse cost matrix with
:func:`scipy.sparse.csgraph.dijkstra` (the path networkx's search returns, ties included) or on a
networkx graph with a weight function; :func:`path_lengths` gives the least cost from (or to)
one cell to every cell; :class:`EdgeCosts` is the working copy of the costs of one planning
round, where the edges a robot traverses are multiplied by alpha so that the next robots avoid
redundant exploration, ``C(e_ij) = alpha C(e_ij)`` (paper Sec. III-D). The team planner that uses
them is :mod:`rmipp.planning.paths`, which re-exports these names.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Hashable
from dataclasses import dataclass
from typing import Any

import networkx as nx
import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.sparse import csr_array
from scipy.sparse.csgraph import dijkstra

from rmipp.planning.grid import MOTION_MATRIX

__all__ = [
    "EdgeCosts",
    "Path",
    "UnreachableError",
    "Weight",
    "path_cost",
    "path_lengths",
    "shortest_path",
]

Weight = str | Callable[[Any, Any, dict], float]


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
