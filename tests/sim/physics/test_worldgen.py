"""Generated worlds (sim.physics.worldgen): reachable, deterministic, inside the world, density
monotone, bad knobs refused.

The oracle of reachability is the grid's own motion graph (networkx components of
:attr:`Grid.graph`), independent of the labelling the generator uses inside."""

from __future__ import annotations

import networkx as nx
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rmipp.planning.grid import Grid
from rmipp.sim.physics.world import obstacle_mask
from rmipp.sim.physics.worldgen import (
    GENERATORS,
    MAX_DENSITY,
    free_space_connected,
    generate_world,
)

KINDS = st.sampled_from(GENERATORS)
SEEDS = st.integers(0, 10_000)


def _world(kind, seed, **kw):
    kw.setdefault("size", (25.0, 25.0))
    kw.setdefault("cell_size", 1.0)
    kw.setdefault("clearance", 0.5)
    return generate_world(kind, seed=seed, **kw)


def _motion_graph_connected(blocked: np.ndarray, cell: float = 1.0) -> bool:
    ny, nx_ = blocked.shape
    g = Grid(nx_, ny, cell, (0.0, 0.0), blocked).graph
    return g.number_of_nodes() > 0 and nx.is_strongly_connected(g)


def _blocked_of(boxes, size, cell, clearance):
    nx_, ny = round(size[0] / cell), round(size[1] / cell)
    xs, ys = (np.arange(nx_) + 0.5) * cell, (np.arange(ny) + 0.5) * cell
    centres = np.stack(np.meshgrid(xs, ys), axis=-1).reshape(-1, 2)
    return obstacle_mask(centres, list(boxes), clearance).reshape(ny, nx_)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.lists(st.booleans(), min_size=6, max_size=6), min_size=5, max_size=5))
def test_labelling_agrees_with_the_motion_graph(rows):
    blocked = np.array(rows, dtype=bool)
    if blocked.all():
        assert not free_space_connected(blocked)
        return
    assert free_space_connected(blocked) == _motion_graph_connected(blocked)


@settings(max_examples=30, deadline=None)
@given(KINDS, SEEDS, st.floats(0.05, 0.45))
def test_every_free_cell_reachable_and_kept_cells_free(kind, seed, density):
    rng = np.random.default_rng(seed)
    keep = np.zeros((25, 25), bool)
    keep[rng.integers(0, 25, 4), 0] = True  # starts on the left edge
    keep[rng.integers(0, 25, 4), 24] = True  # goals on the right edge
    keep[rng.integers(0, 25), rng.integers(0, 25)] = True
    w = _world(kind, seed, density=density, keep_free=keep)
    assert _motion_graph_connected(np.asarray(w.blocked))
    assert not (w.blocked & keep).any()
    # the mask it reports is the rasterisation of its boxes
    assert np.array_equal(w.blocked, _blocked_of(w.boxes, (25.0, 25.0), 1.0, 0.5))
    assert w.density == pytest.approx(w.blocked.mean())


@pytest.mark.parametrize("kind", GENERATORS)
@pytest.mark.parametrize(("size", "cell", "clearance"), [((25.0, 25.0), 1.0, 0.5),
                                                 ((40.0, 20.0), 2.0, 0.3),
                                                 ((12.0, 30.0), 0.5, 0.25)])
def test_obstacles_lie_inside_the_world(kind, size, cell, clearance):
    w = generate_world(kind, size=size, cell_size=cell, clearance=clearance, seed=3)
    assert w.boxes
    for box in w.boxes:
        corners = box.corners()
        assert corners[:, 0].min() >= -1e-9
        assert corners[:, 0].max() <= size[0] + 1e-9
        assert corners[:, 1].min() >= -1e-9
        assert corners[:, 1].max() <= size[1] + 1e-9
    assert _motion_graph_connected(np.asarray(w.blocked), cell)


@pytest.mark.parametrize("kind", GENERATORS)
def test_deterministic_by_seed(kind):
    a, b = _world(kind, 7), _world(kind, 7)
    assert a.boxes == b.boxes
    assert np.array_equal(a.blocked, b.blocked)
    others = {_world(kind, s).boxes for s in range(8, 12)}
    assert a.boxes not in others
    assert len(others) == 4


@settings(max_examples=30, deadline=None)
@given(KINDS, SEEDS, st.floats(0.02, MAX_DENSITY), st.floats(0.02, MAX_DENSITY))
def test_density_is_monotone(kind, seed, d1, d2):
    lo, hi = sorted((d1, d2))
    a, b = _world(kind, seed, density=lo), _world(kind, seed, density=hi)
    assert a.density <= b.density
    assert not (a.blocked & ~b.blocked).any()  # what is blocked at lo stays blocked at hi
    assert b.boxes[: len(a.boxes)] == a.boxes


@pytest.mark.parametrize("kind", GENERATORS)
def test_density_is_reached_unless_the_candidates_run_out(kind):
    most = _world(kind, 1, density=MAX_DENSITY).density  # every candidate tried
    assert most > 0.15
    for target in (0.05, 0.1, 0.15, min(most + 0.01, MAX_DENSITY)):
        w = _world(kind, 1, density=target)
        assert w.density >= min(target, most)
        # one obstacle more than needed at most: the share before the last one is below
        before = _blocked_of(w.boxes[:-1], (25.0, 25.0), 1.0, 0.5).mean()
        assert before < target or kind != "blocks"


def test_full_maze_is_a_spanning_tree_of_its_lattice():
    # Taking every wall that keeps the free space connected leaves no loop: one more wall
    # anywhere would cut it, so every rejected lattice edge is a passage.
    w = _world("maze", 5, density=MAX_DENSITY)
    assert w.density < MAX_DENSITY  # candidates ran out
    pitch = 4
    lattice_cells = (25 // pitch + 1) ** 2
    assert w.rejected == lattice_cells - 1  # a tree on the lattice cells has V - 1 passages


def test_walls_crossing_a_kept_cell_are_carved_not_dropped():
    keep = np.zeros((25, 25), bool)
    keep[:, 0] = True  # the whole left edge stays free
    w = _world("maze", 2, density=MAX_DENSITY, keep_free=keep)
    free = _world("maze", 2, density=MAX_DENSITY)
    assert not w.blocked[:, 0].any()
    assert free.blocked[:, 0].any()
    # the walls that crossed it still reach column 1
    assert w.blocked[:, 1].sum() >= 3


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"kind": "forest"}, "generator must be one of 'blocks', 'maze', 'office', got 'forest'"),
        ({"density": 0.0}, r"density must be in \(0, 0.6\], got 0.0"),
        ({"density": 0.9}, r"density must be in \(0, 0.6\], got 0.9"),
        ({"density": "many"}, "density must be a number, got 'many'"),
        ({"feature_size": -1.0}, r"feature_size must be in \(0, 25\], got -1.0"),
        ({"feature_size": 40.0}, r"feature_size must be in \(0, 25\], got 40.0"),
        ({"seed": -1}, "generator seed must be an integer >= 0, got -1"),
        ({"seed": 1.5}, "generator seed must be an integer >= 0, got 1.5"),
        ({"size": (25.5, 25.0)}, "must be whole numbers of cells"),
        ({"keep_free": np.zeros((3, 3), bool)}, r"keep_free must have shape \(ny, nx\)"),
        ({"clearance": -0.1}, r"clearance must be in \[0, inf\], got -0.1"),
    ],
)
def test_bad_knobs_are_refused(kwargs, match):
    args = {"kind": "blocks", "size": (25.0, 25.0), "cell_size": 1.0, "clearance": 0.5,
            "seed": 0} | kwargs
    kind = args.pop("kind")
    with pytest.raises(ValueError, match=match):
        generate_world(kind, **args)
