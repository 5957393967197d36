"""The discretised environment graph G_d (paper Sec. II-A) with its areas and subareas.

A :class:`Grid` is a rectangle of ``ny`` rows by ``nx`` columns of square cells. Cells are
addressed by integer index (row-major, ``index = row * nx + col``; x grows with the column, y with
the row) and by the (x, y) centre of the cell in metres. An occupancy mask marks blocked cells;
the grid knows nothing about how the mask was obtained (the simulator rasterises its obstacles).

The motion graph is a :class:`networkx.DiGraph` over the free cells, 8-connected, with Euclidean
edge costs ``C(e_ij)`` (paper Sec. II-A). Areas are ``m`` vertical strips along x, the direction
of motion (paper Sec. III-D, Fig. 4a); subareas are ``f`` rectangular blocks tiling an area (paper
Fig. 4b), the candidate meeting places of Algorithm 1 lines 4-7.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from functools import cached_property

import networkx as nx
import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.sparse import csr_array
from scipy.sparse.csgraph import breadth_first_order

__all__ = ["MOTION_MATRIX", "Grid", "block_shape"]

#: Key of :attr:`Grid.graph`'s graph attributes that holds :attr:`Grid.motion_matrix`.
MOTION_MATRIX = "motion_matrix"

# (d_row, d_col) of the 8-connected neighbourhood.
_ORTHOGONAL = ((0, 1), (1, 0), (0, -1), (-1, 0))
_DIAGONAL = ((1, 1), (1, -1), (-1, 1), (-1, -1))


def block_shape(f: int) -> tuple[int, int]:
    """Near-square factorisation ``f = rows * cols`` with ``rows >= cols``.

    ``cols`` is the largest divisor of ``f`` not above ``sqrt(f)``, so 10 -> (5, 2), 9 -> (3, 3),
    12 -> (4, 3) and a prime 7 -> (7, 1). Rows run along y, the long side of a vertical strip.

    Parameters
    ----------
    f : int
        Number of blocks, at least 1.

    Returns
    -------
    tuple of int
        ``(rows, cols)``.
    """
    f = _positive_int(f, "f")
    cols = max(d for d in range(1, math.isqrt(f) + 1) if f % d == 0)
    return f // cols, cols


def _positive_int(value: object, name: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 1:
        raise ValueError(f"{name} must be a positive integer, got {value!r}")
    return int(value)


class Grid:
    """Occupancy grid of square cells and its 8-connected motion graph G_d (paper Sec. II-A).

    Parameters
    ----------
    nx, ny : int
        Number of columns (along x) and rows (along y), each at least 1.
    cell_size : float
        Side of a cell in metres, positive and finite.
    origin : (float, float)
        ``(x0, y0)``: the lower-left corner of cell 0 (the centre of cell 0 is
        ``origin + cell_size / 2``).
    blocked : array_like of bool, shape (ny, nx), optional
        True where a cell is occupied by an obstacle. Row ``r`` is ``y = y0 + (r + 1/2) h``.
        Default: no obstacle.

    Notes
    -----
    The grid is immutable: its mask is copied and made read-only, and the cached
    :attr:`graph` must not be modified by callers (planners keep their own working copy of
    edge costs, see :mod:`planning.paths`).
    """

    def __init__(
        self,
        nx: int,
        ny: int,
        cell_size: float,
        origin: Sequence[float] = (0.0, 0.0),
        blocked: ArrayLike | None = None,
    ) -> None:
        self._nx = _positive_int(nx, "nx")
        self._ny = _positive_int(ny, "ny")
        size = float(cell_size)
        if not math.isfinite(size) or size <= 0.0:
            raise ValueError(
                f"cell_size must be a positive finite number of metres, got {cell_size!r}"
            )
        self._cell_size = size
        org = np.asarray(origin, dtype=float)
        if org.shape != (2,) or not np.all(np.isfinite(org)):
            raise ValueError(f"origin must be a finite pair (x0, y0), got {origin!r}")
        self._origin = (float(org[0]), float(org[1]))
        if blocked is None:
            mask = np.zeros((self._ny, self._nx), dtype=bool)
        else:
            raw = np.asarray(blocked)
            if raw.shape != (self._ny, self._nx):
                raise ValueError(
                    f"blocked mask must have shape (ny, nx) = ({self._ny}, {self._nx}), "
                    f"got {raw.shape}"
                )
            if raw.dtype != bool and not np.all(np.isin(raw, (0, 1))):
                raise ValueError("blocked mask must be boolean (or 0/1), got other values")
            mask = raw.astype(bool, copy=True)
        mask.setflags(write=False)
        self._blocked = mask

    # ------------------------------------------------------------------ basic geometry
    @property
    def nx(self) -> int:
        """Number of columns (along x)."""
        return self._nx

    @property
    def ny(self) -> int:
        """Number of rows (along y)."""
        return self._ny

    @property
    def shape(self) -> tuple[int, int]:
        """``(ny, nx)``, the shape of :attr:`blocked`."""
        return self._ny, self._nx

    @property
    def n_cells(self) -> int:
        """Total number of cells N = nx * ny (free and blocked)."""
        return self._nx * self._ny

    @property
    def cell_size(self) -> float:
        """Side of a cell in metres."""
        return self._cell_size

    @property
    def origin(self) -> tuple[float, float]:
        """Lower-left corner ``(x0, y0)`` of the grid in metres."""
        return self._origin

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """``(x_min, x_max, y_min, y_max)`` of the covered rectangle in metres."""
        x0, y0 = self._origin
        return x0, x0 + self._nx * self._cell_size, y0, y0 + self._ny * self._cell_size

    @property
    def blocked(self) -> NDArray[np.bool_]:
        """Read-only occupancy mask, shape (ny, nx)."""
        return self._blocked

    @cached_property
    def free(self) -> NDArray[np.bool_]:
        """Read-only mask over cell indices, shape (N,): True for free cells."""
        out = ~self._blocked.reshape(-1)
        out.setflags(write=False)
        return out

    @cached_property
    def free_indices(self) -> NDArray[np.intp]:
        """Indices of the free cells in increasing order."""
        out = np.flatnonzero(self.free)
        out.setflags(write=False)
        return out

    @cached_property
    def centres(self) -> NDArray[np.float64]:
        """Cell centres in metres, shape (N, 2), row ``i`` for cell index ``i``."""
        rows, cols = np.divmod(np.arange(self.n_cells), self._nx)
        x0, y0 = self._origin
        out = np.column_stack(
            (x0 + (cols + 0.5) * self._cell_size, y0 + (rows + 0.5) * self._cell_size)
        )
        out.setflags(write=False)
        return out

    def row_col(self, cells: ArrayLike) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
        """Rows and columns of cell indices (validated)."""
        idx = self.check_cells(cells)
        return np.divmod(idx, self._nx)

    def index(self, rows: ArrayLike, cols: ArrayLike) -> NDArray[np.intp]:
        """Cell indices ``row * nx + col`` (validated)."""
        r = np.asarray(rows)
        c = np.asarray(cols)
        if not (np.issubdtype(r.dtype, np.integer) and np.issubdtype(c.dtype, np.integer)):
            raise ValueError("rows and cols must be integers")
        if np.any((r < 0) | (r >= self._ny)) or np.any((c < 0) | (c >= self._nx)):
            raise ValueError(
                f"rows must lie in [0, {self._ny}) and cols in [0, {self._nx}), "
                f"got rows {r.tolist()} cols {c.tolist()}"
            )
        return (r * self._nx + c).astype(np.intp)

    def index_of(self, points: ArrayLike) -> NDArray[np.intp]:
        """Index of the cell containing each point (the nearest cell centre).

        Parameters
        ----------
        points : array_like, shape (2,) or (k, 2)
            ``(x, y)`` in metres. Points on the outer boundary belong to the edge cells.

        Returns
        -------
        ndarray of int
            Shape () for a single point, (k,) otherwise.

        Raises
        ------
        ValueError
            If a point lies outside :attr:`bounds` or is not finite.
        """
        pts = np.asarray(points, dtype=float)
        single = pts.shape == (2,)
        pts2 = pts.reshape(1, 2) if single else pts
        if pts2.ndim != 2 or pts2.shape[1] != 2:
            raise ValueError(f"points must have shape (2,) or (k, 2), got {pts.shape}")
        x_min, x_max, y_min, y_max = self.bounds
        outside = ~(
            np.isfinite(pts2).all(axis=1)
            & (pts2[:, 0] >= x_min)
            & (pts2[:, 0] <= x_max)
            & (pts2[:, 1] >= y_min)
            & (pts2[:, 1] <= y_max)
        )
        if np.any(outside):
            bad = pts2[outside][:3].tolist()
            raise ValueError(
                f"points {bad} lie outside the grid x in [{x_min}, {x_max}], "
                f"y in [{y_min}, {y_max}]"
            )
        cols = np.clip(np.floor((pts2[:, 0] - x_min) / self._cell_size), 0, self._nx - 1)
        rows = np.clip(np.floor((pts2[:, 1] - y_min) / self._cell_size), 0, self._ny - 1)
        idx = (rows.astype(np.intp) * self._nx + cols.astype(np.intp)).astype(np.intp)
        return idx[0] if single else idx

    def check_cells(self, cells: ArrayLike) -> NDArray[np.intp]:
        """``cells`` as an int array, after checking they are integer indices in ``[0, N)``."""
        idx = np.asarray(cells)
        if idx.size and not np.issubdtype(idx.dtype, np.integer):
            raise ValueError(f"cell indices must be integers, got dtype {idx.dtype}")
        idx = idx.astype(np.intp)
        bad = idx[(idx < 0) | (idx >= self.n_cells)]
        if bad.size:
            raise ValueError(
                f"cell indices {bad[:5].tolist()} are outside [0, {self.n_cells}) "
                f"for a {self._nx} x {self._ny} grid"
            )
        return idx

    def free_cells(self, cells: ArrayLike) -> NDArray[np.intp]:
        """The free cells among ``cells``, order kept."""
        idx = self.check_cells(cells).reshape(-1)
        return idx[self.free[idx]]

    # ------------------------------------------------------------------ motion graph
    @cached_property
    def _edges(self) -> tuple[NDArray[np.intp], NDArray[np.intp], NDArray[np.float64]]:
        """Directed edges of the motion graph as ``(sources, targets, costs)``, sorted by
        (source, target): the order of :attr:`graph`'s adjacency and of :attr:`motion_matrix`."""
        ok = ~self._blocked
        ny, nx_ = self._ny, self._nx
        src_all: list[NDArray[np.intp]] = [np.zeros(0, np.intp)]
        dst_all: list[NDArray[np.intp]] = [np.zeros(0, np.intp)]
        cost_all: list[NDArray[np.float64]] = [np.zeros(0)]
        for dr, dc in _ORTHOGONAL + _DIAGONAL:
            diagonal = dr != 0 and dc != 0
            cost = self._cell_size * (math.sqrt(2.0) if diagonal else 1.0)
            r0, r1 = max(0, -dr), min(ny, ny - dr)
            c0, c1 = max(0, -dc), min(nx_, nx_ - dc)
            if r0 >= r1 or c0 >= c1:
                continue
            both = ok[r0:r1, c0:c1] & ok[r0 + dr : r1 + dr, c0 + dc : c1 + dc]
            if diagonal:
                both &= ok[r0 + dr : r1 + dr, c0:c1] & ok[r0:r1, c0 + dc : c1 + dc]
            rr, cc = np.nonzero(both)
            rr = rr + r0
            cc = cc + c0
            src_all.append(rr * nx_ + cc)
            dst_all.append((rr + dr) * nx_ + (cc + dc))
            cost_all.append(np.full(rr.size, cost))
        src = np.concatenate(src_all).astype(np.intp)
        dst = np.concatenate(dst_all).astype(np.intp)
        costs = np.concatenate(cost_all)
        order = np.lexsort((dst, src))
        return src[order], dst[order], costs[order]

    @cached_property
    def graph(self) -> nx.DiGraph:
        """8-connected motion graph over the free cells, Euclidean costs in ``"weight"``.

        Nodes are free cell indices (attribute ``"pos"``: the centre). Orthogonal moves cost
        ``cell_size``, diagonal ones ``sqrt(2) * cell_size``. Blocked cells have no node. A
        diagonal move is kept only when both orthogonal cells it passes between are free, so
        that paths never cut the corner of an obstacle. Edges come in both directions. Built
        once and cached; do not modify it. :attr:`motion_matrix` holds the same edges as a
        sparse matrix for :mod:`scipy.sparse.csgraph` (also in ``graph.graph[MOTION_MATRIX]``,
        where :func:`planning.paths.shortest_path` finds it).
        """
        g = nx.DiGraph(**{MOTION_MATRIX: self.motion_matrix})
        free = self.free_indices
        centres = self.centres
        g.add_nodes_from((int(i), {"pos": (float(centres[i, 0]), float(centres[i, 1]))})
                         for i in free)
        src, dst, costs = self._edges
        g.add_weighted_edges_from(
            zip(src.tolist(), dst.tolist(), costs.tolist(), strict=True), weight="weight")
        return g

    @cached_property
    def motion_matrix(self) -> csr_array:
        """The motion graph as an (N, N) sparse matrix over all cells: entry (u, v) is the
        Euclidean cost of the move u -> v (:attr:`graph`'s edges; blocked cells have none).

        Columns are sorted within each row. Read-only: planners copy it to inflate costs.
        """
        src, dst, costs = self._edges
        n = self.n_cells
        indptr = np.zeros(n + 1, dtype=np.intp)
        np.cumsum(np.bincount(src, minlength=n), out=indptr[1:])
        matrix = csr_array((costs, dst, indptr), shape=(n, n))
        for arr in (matrix.data, matrix.indices, matrix.indptr):
            arr.setflags(write=False)
        return matrix

    def reachable(self, cells: ArrayLike) -> NDArray[np.bool_]:
        """Mask (N,) of the cells reachable in :attr:`graph` from any of ``cells``.

        Useful to block enclosed pockets of free cells before planning.
        """
        idx = self.check_cells(cells).reshape(-1)
        blocked = idx[~self.free[idx]]
        if blocked.size:
            raise ValueError(f"cells {blocked[:5].tolist()} are blocked, expected free cells")
        out = np.zeros(self.n_cells, dtype=bool)
        if idx.size:
            order = breadth_first_order_many(self.motion_matrix, np.unique(idx))
            out[order] = True
        return out

    def with_blocked(self, extra: ArrayLike) -> Grid:
        """A new grid with the cells of the (N,) or (ny, nx) mask ``extra`` also blocked."""
        mask = np.asarray(extra, dtype=bool)
        if mask.shape == (self.n_cells,):
            mask = mask.reshape(self.shape)
        if mask.shape != self.shape:
            raise ValueError(
                f"extra mask must have shape {self.shape} or ({self.n_cells},), got {mask.shape}"
            )
        return Grid(self._nx, self._ny, self._cell_size, self._origin, self._blocked | mask)

    # ------------------------------------------------------------------ areas and subareas
    def area_columns(self, m: int) -> list[NDArray[np.intp]]:
        """Column indices of the ``m`` vertical strips (contiguous, widths differ by <= 1)."""
        m = _positive_int(m, "m")
        if m > self._nx:
            raise ValueError(f"m = {m} areas do not fit in nx = {self._nx} columns (need m <= nx)")
        return [c.astype(np.intp) for c in np.array_split(np.arange(self._nx), m)]

    def areas(self, m: int, *, free_only: bool = False) -> list[NDArray[np.intp]]:
        """Split the grid into ``m`` vertical strips along x (paper Sec. III-D, Fig. 4a).

        Parameters
        ----------
        m : int
            Number of areas, ``1 <= m <= nx``. Strip widths differ by at most one column, the
            wider strips first (``numpy.array_split``): 25 columns, m = 3 -> 9, 8, 8.
        free_only : bool
            If False (default) every strip holds all its cells, blocked ones too, so the strips
            partition ``range(N)``; if True only its free cells.

        Returns
        -------
        list of ndarray of int
            Cell indices of each strip in increasing order, left to right.
        """
        out = []
        for cols in self.area_columns(m):
            rows = np.arange(self._ny)
            cells = (rows[:, None] * self._nx + cols[None, :]).reshape(-1).astype(np.intp)
            out.append(self.free_cells(cells) if free_only else cells)
        return out

    def subareas(
        self,
        area: int | ArrayLike,
        f: int,
        *,
        m: int | None = None,
        free_only: bool = False,
    ) -> list[NDArray[np.intp]]:
        """Tile an area with ``f`` rectangular blocks (paper Fig. 4b).

        The bounding rectangle of the area's cells is cut into ``rows x cols`` blocks with
        ``(rows, cols) = block_shape(f)`` (rows along y), each side split as evenly as possible.
        Blocks are numbered row-major from the lower-left: block ``b = i * cols + j`` is the
        ``i``-th band in y and ``j``-th in x.

        Parameters
        ----------
        area : int or array_like of int
            An area index (then ``m`` is required) or the cell indices of an area.
        f : int
            Number of subareas.
        m : int, optional
            Number of areas, when ``area`` is an index.
        free_only : bool
            Return only the free cells of each block (default: all the area's cells in it).

        Returns
        -------
        list of ndarray of int
            ``f`` arrays of cell indices in increasing order; together they partition the area.

        Raises
        ------
        ValueError
            If the block grid does not fit the area (more bands than rows or columns) or a block
            holds none of the given cells.
        """
        f = _positive_int(f, "f")
        if isinstance(area, int | np.integer) and not isinstance(area, bool):
            if m is None:
                raise ValueError("subareas(area_index, f) needs m, the number of areas")
            strips = self.areas(m)
            if not 0 <= area < len(strips):
                raise ValueError(f"area index {area} is outside [0, {len(strips)})")
            cells = strips[int(area)]
        else:
            cells = np.unique(self.check_cells(area).reshape(-1))
            if cells.size == 0:
                raise ValueError("area holds no cells")
        rows_of, cols_of = np.divmod(cells, self._nx)
        r_lo, r_hi = int(rows_of.min()), int(rows_of.max()) + 1
        c_lo, c_hi = int(cols_of.min()), int(cols_of.max()) + 1
        n_rows, n_cols = block_shape(f)
        if n_rows > r_hi - r_lo or n_cols > c_hi - c_lo:
            raise ValueError(
                f"f = {f} subareas ({n_rows} x {n_cols} blocks) do not fit an area of "
                f"{r_hi - r_lo} rows x {c_hi - c_lo} columns"
            )
        # Band edges: first row/column of each band, as numpy.array_split would cut.
        row_band = np.searchsorted(_split_starts(r_hi - r_lo, n_rows), rows_of - r_lo, "right") - 1
        col_band = np.searchsorted(_split_starts(c_hi - c_lo, n_cols), cols_of - c_lo, "right") - 1
        block = row_band * n_cols + col_band
        out = []
        for b in range(f):
            members = cells[block == b]
            if members.size == 0:
                raise ValueError(f"subarea {b} of f = {f} holds none of the area's cells")
            out.append(self.free_cells(members) if free_only else members)
        return out

    def __repr__(self) -> str:
        return (
            f"Grid(nx={self._nx}, ny={self._ny}, cell_size={self._cell_size}, "
            f"origin={self._origin}, blocked={int(self._blocked.sum())} cells)"
        )


def _split_starts(length: int, parts: int) -> NDArray[np.intp]:
    """First offset of each of ``parts`` near-equal pieces of ``range(length)``."""
    sizes = np.full(parts, length // parts)
    sizes[: length % parts] += 1
    return np.concatenate(([0], np.cumsum(sizes)[:-1])).astype(np.intp)


def breadth_first_order_many(matrix: csr_array, sources: NDArray[np.intp]) -> NDArray[np.intp]:
    """Every node reachable from any of ``sources`` in the directed sparse graph ``matrix``
    (one :func:`scipy.sparse.csgraph.breadth_first_order` per source not yet reached)."""
    seen = np.zeros(matrix.shape[0], dtype=bool)
    for source in sources.tolist():
        if not seen[source]:
            seen[breadth_first_order(matrix, source, directed=True,
                                     return_predecessors=False)] = True
    return np.flatnonzero(seen)
