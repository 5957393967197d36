from __future__ import annotations

import math

import networkx as nx
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rmipp.planning.grid import Grid, block_shape


def random_grid(seed: int, nx_: int = 9, ny: int = 7, density: float = 0.25) -> Grid:
    rng = np.random.default_rng(seed)
    return Grid(nx_, ny, 0.5, (1.0, -2.0), rng.random((ny, nx_)) < density)


def closed_form_edges(nx_: int, ny: int) -> int:
    # horizontal + vertical + two diagonal families, each in both directions
    return 2 * (ny * (nx_ - 1) + nx_ * (ny - 1) + 2 * (nx_ - 1) * (ny - 1))


@given(st.integers(1, 12), st.integers(1, 12), st.floats(0.1, 3.0))
@settings(max_examples=40, deadline=None)
def test_empty_grid_edge_count_matches_closed_form(nx_, ny, h):
    g = Grid(nx_, ny, h).graph
    assert g.number_of_nodes() == nx_ * ny
    assert g.number_of_edges() == closed_form_edges(nx_, ny)


def test_edge_weights_are_euclidean_between_centres():
    grid = random_grid(3)
    c = grid.centres
    for u, v, w in grid.graph.edges(data="weight"):
        assert w == pytest.approx(float(np.hypot(*(c[u] - c[v]))), rel=1e-12)
        assert w <= grid.cell_size * math.sqrt(2) * (1 + 1e-12)


@pytest.mark.parametrize("seed", range(5))
def test_blocked_cells_never_in_graph_and_no_corner_cutting(seed):
    grid = random_grid(seed, density=0.35)
    g = grid.graph
    blocked = set(np.flatnonzero(grid.blocked.reshape(-1)).tolist())
    assert blocked.isdisjoint(g.nodes)
    assert set(g.nodes) == set(grid.free_indices.tolist())
    # brute-force oracle of the neighbourhood rule
    expected = set()
    for u in grid.free_indices.tolist():
        ru, cu = divmod(u, grid.nx)
        for dr in (-1, 0, 1):
            for dc in (-1, 0, 1):
                r, c = ru + dr, cu + dc
                if (dr, dc) == (0, 0) or not (0 <= r < grid.ny and 0 <= c < grid.nx):
                    continue
                if grid.blocked[r, c]:
                    continue
                if dr and dc and (grid.blocked[ru + dr, cu] or grid.blocked[ru, cu + dc]):
                    continue
                expected.add((u, r * grid.nx + c))
    assert set(g.edges) == expected


def test_index_centre_round_trip():
    grid = random_grid(1, nx_=13, ny=4)
    idx = np.arange(grid.n_cells)
    np.testing.assert_array_equal(grid.index_of(grid.centres), idx)
    rng = np.random.default_rng(0)
    jitter = (rng.random((grid.n_cells, 2)) - 0.5) * 0.99 * grid.cell_size
    np.testing.assert_array_equal(grid.index_of(grid.centres + jitter), idx)
    rows, cols = grid.row_col(idx)
    np.testing.assert_array_equal(grid.index(rows, cols), idx)
    # x grows with the column, y with the row
    assert grid.centres[1, 0] > grid.centres[0, 0]
    assert grid.centres[grid.nx, 1] > grid.centres[0, 1]
    assert grid.index_of((1.0 + 0.25, -2.0 + 0.25)) == 0


def test_index_of_rejects_points_outside():
    grid = Grid(4, 3, 1.0, (0.0, 0.0))
    assert grid.index_of((4.0, 3.0)) == 11  # boundary belongs to the edge cell
    with pytest.raises(ValueError, match="outside the grid"):
        grid.index_of([[0.5, 0.5], [4.5, 0.5]])
    with pytest.raises(ValueError, match="outside the grid"):
        grid.index_of((np.nan, 0.5))
    with pytest.raises(ValueError, match="shape"):
        grid.index_of([1.0, 2.0, 3.0])


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"nx": 0, "ny": 3, "cell_size": 1.0}, "nx must be a positive integer"),
        ({"nx": 3, "ny": 2.5, "cell_size": 1.0}, "ny must be a positive integer"),
        ({"nx": 3, "ny": 3, "cell_size": -1.0}, "cell_size"),
        ({"nx": 3, "ny": 3, "cell_size": 1.0, "origin": (0.0,)}, "origin"),
        ({"nx": 3, "ny": 2, "cell_size": 1.0, "blocked": np.zeros((3, 2), bool)}, r"\(2, 3\)"),
        ({"nx": 2, "ny": 2, "cell_size": 1.0, "blocked": [[0, 2], [0, 0]]}, "boolean"),
    ],
)
def test_bad_construction(kwargs, match):
    with pytest.raises(ValueError, match=match):
        Grid(**kwargs)


def test_free_mask_and_indices():
    grid = random_grid(7)
    assert grid.free.shape == (grid.n_cells,)
    np.testing.assert_array_equal(grid.free, ~grid.blocked.reshape(-1))
    np.testing.assert_array_equal(grid.free_indices, np.flatnonzero(grid.free))
    with pytest.raises(ValueError, match="read-only"):
        grid.free[0] = False  # read-only


@given(st.integers(1, 30), st.integers(1, 8), st.data())
@settings(max_examples=60, deadline=None)
def test_areas_partition_the_grid_into_vertical_strips(nx_, ny, data):
    m = data.draw(st.integers(1, nx_))
    grid = Grid(nx_, ny, 1.0)
    strips = grid.areas(m)
    assert len(strips) == m
    everything = np.sort(np.concatenate(strips))
    np.testing.assert_array_equal(everything, np.arange(nx_ * ny))
    widths = []
    last_max_x = -np.inf
    for cells in strips:
        x = grid.centres[cells, 0]
        assert x.min() > last_max_x  # ordered left to right, disjoint in x
        last_max_x = x.max()
        widths.append(len(np.unique(x)))
        assert len(cells) == widths[-1] * ny
    assert max(widths) - min(widths) <= 1


def test_paper_area_sizes_and_free_filter():
    blocked = np.zeros((25, 25), bool)
    blocked[10:12, 3:5] = True
    grid = Grid(25, 25, 1.0, blocked=blocked)
    strips = grid.areas(3)
    assert [len(s) // 25 for s in strips] == [9, 8, 8]
    free = grid.areas(3, free_only=True)
    assert len(free[0]) == 9 * 25 - 4
    assert np.all(grid.free[free[0]])
    with pytest.raises(ValueError, match="m = 26 areas do not fit"):
        grid.areas(26)


@pytest.mark.parametrize(("f", "shape"), [(1, (1, 1)), (10, (5, 2)), (9, (3, 3)),
                                          (12, (4, 3)), (7, (7, 1)), (6, (3, 2))])
def test_block_shape(f, shape):
    assert block_shape(f) == shape
    rows, cols = block_shape(f)
    assert rows * cols == f


@given(st.integers(2, 20), st.integers(2, 20), st.data())
@settings(max_examples=60, deadline=None)
def test_subareas_partition_each_area(nx_, ny, data):
    m = data.draw(st.integers(1, nx_))
    grid = Grid(nx_, ny, 1.0)
    for a, cells in enumerate(grid.areas(m)):
        width = len(cells) // ny
        f_ok = [f for f in range(1, 13) if block_shape(f)[0] <= ny and block_shape(f)[1] <= width]
        f = data.draw(st.sampled_from(f_ok))
        blocks = grid.subareas(a, f, m=m)
        assert len(blocks) == f
        assert all(len(b) > 0 for b in blocks)
        np.testing.assert_array_equal(np.sort(np.concatenate(blocks)), cells)
        # each block is a rectangle: its cell count equals its row span times column span
        for b in blocks:
            r, c = grid.row_col(b)
            assert len(b) == (r.max() - r.min() + 1) * (c.max() - c.min() + 1)
        # same answer when the area is given by its cells
        again = grid.subareas(cells, f)
        assert all(np.array_equal(x, y) for x, y in zip(blocks, again, strict=True))


def test_subarea_order_is_row_major_from_lower_left():
    grid = Grid(25, 25, 1.0)
    blocks = grid.subareas(0, 10, m=3)
    lower_left = [grid.centres[b].min(axis=0) for b in blocks]
    assert lower_left[0].tolist() == [0.5, 0.5]
    assert lower_left[1][1] == lower_left[0][1]
    assert lower_left[1][0] > lower_left[0][0]
    assert lower_left[2][1] > lower_left[0][1]


def test_subarea_errors_and_free_filter():
    blocked = np.zeros((10, 6), bool)
    blocked[0:5, 0:3] = True
    grid = Grid(6, 10, 1.0, blocked=blocked)
    blocks = grid.subareas(0, 2, m=1, free_only=True)
    assert len(blocks[0]) == 5 * 6 - 15
    assert len(blocks[1]) == 5 * 6
    assert all(np.all(grid.free[b]) for b in blocks)
    with pytest.raises(ValueError, match="needs m"):
        grid.subareas(0, 4)
    with pytest.raises(ValueError, match="do not fit"):
        grid.subareas(0, 11, m=1)  # 11 x 1 bands in 10 rows
    with pytest.raises(ValueError, match="area index 3"):
        grid.subareas(3, 2, m=2)
    with pytest.raises(ValueError, match="holds none"):
        grid.subareas([0, 59], 4)  # bounding box 10 x 6 but only two cells


def test_reachable_and_with_blocked():
    blocked = np.zeros((5, 5), bool)
    blocked[:, 2] = True
    grid = Grid(5, 5, 1.0, blocked=blocked)
    reach = grid.reachable([0])
    _rows, cols = np.divmod(np.arange(25), 5)
    np.testing.assert_array_equal(reach, cols < 2)
    assert nx.has_path(grid.graph, 0, 1)
    pruned = grid.with_blocked(~reach)
    assert set(pruned.graph.nodes) == set(np.flatnonzero(cols < 2).tolist())
    with pytest.raises(ValueError, match="blocked"):
        grid.reachable([2])


def test_motion_matrix_holds_the_graph_and_reachable_matches_networkx():
    rng = np.random.default_rng(4)
    grid = Grid(9, 7, 0.5, blocked=rng.random((7, 9)) < 0.35)
    m = grid.motion_matrix
    assert m.shape == (grid.n_cells, grid.n_cells)
    edges = {(int(u), int(v)): float(w) for u, v, w in grid.graph.edges(data="weight")}
    coo = m.tocoo()
    assert {(int(u), int(v)): float(w)
            for u, v, w in zip(coo.row, coo.col, coo.data, strict=True)} == edges
    for row in range(grid.n_cells):  # sorted columns: networkx's adjacency order
        cols = m.indices[m.indptr[row]:m.indptr[row + 1]].tolist()
        if grid.free[row]:
            assert cols == sorted(cols) == list(grid.graph.successors(row))
        else:
            assert cols == []
    for start in grid.free_indices[:6].tolist():
        want = nx.descendants(grid.graph, start) | {start}
        assert set(np.flatnonzero(grid.reachable([start])).tolist()) == want
    assert not grid.reachable(np.zeros(0, dtype=int)).any()
