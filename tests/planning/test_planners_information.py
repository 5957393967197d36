"""Oracles for the planners' building blocks: path information, shortest legs, travel time.

PathInformation's gains against their definitions by direct solves (and the single-cell MI
gains against rmipp.planning.information); MotionGraph against networkx's Dijkstra; the tree
sums of the budgeted planner's screening against walking each path.
"""

from __future__ import annotations

import itertools
import math

import networkx as nx
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rmipp.planning.gp import se_kernel_from_sqdist, squared_distances
from rmipp.planning.grid import Grid
from rmipp.planning.information import information_gains
from rmipp.planning.planners.budgeted import tree_sums
from rmipp.planning.planners.motion import TravelTime, motion_graph
from rmipp.planning.planners.path_information import PathInformation


def prior(grid: Grid, signal=1.0, length=2.0, noise=0.05) -> np.ndarray:
    cov = se_kernel_from_sqdist(squared_distances(grid.centres), signal, length)
    cov[np.diag_indices_from(cov)] += noise**2
    return cov


def krause_mi(cov: np.ndarray, sensed) -> float:
    """F(A) = H(A) + H(V - A) - H(V) by log-determinants (Krause 2008, eq. 4)."""
    mask = np.zeros(len(cov), dtype=bool)
    mask[list(sensed)] = True
    total = -0.5 * np.linalg.slogdet(cov)[1]
    for part in (np.flatnonzero(mask), np.flatnonzero(~mask)):
        if part.size:
            total += 0.5 * np.linalg.slogdet(cov[np.ix_(part, part)])[1]
    return total


def total_variance(cov: np.ndarray, sensed, targets) -> float:
    """Sum over targets of Var(y_v | y_A), by a direct solve."""
    t = np.flatnonzero(targets)
    a = np.array(sorted(set(sensed)), dtype=int)
    base = float(np.trace(cov[np.ix_(t, t)]))
    if a.size == 0:
        return base
    k_ta = cov[np.ix_(t, a)]
    return base - float(np.trace(k_ta @ np.linalg.solve(cov[np.ix_(a, a)], k_ta.T)))


_WALL = np.zeros((5, 7), dtype=bool)
_WALL[1:3, 3] = True
GRID = Grid(7, 5, 1.0, blocked=_WALL)
COV = prior(GRID)
TARGETS = GRID.free


def test_single_mi_gains_match_the_information_module():
    sensed = [0, 8, 9, 20]
    ours = PathInformation(COV, sensed, criterion="mi").gains()
    ref = information_gains(COV, sensed=sensed)
    assert np.array_equal(np.isfinite(ours), np.isfinite(ref))
    assert np.allclose(ours[np.isfinite(ref)], ref[np.isfinite(ref)], atol=1e-10)


@settings(max_examples=25, deadline=None)
@given(st.lists(st.integers(0, 34), max_size=8), st.lists(st.integers(0, 34), max_size=6),
       st.sampled_from(["mi", "variance"]))
def test_set_gain_equals_the_definition(sensed, leg, criterion):
    info = PathInformation(COV, sensed, criterion=criterion, targets=TARGETS)
    if criterion == "mi":
        want = krause_mi(COV, set(sensed) | set(leg)) - krause_mi(COV, set(sensed))
    else:
        want = (total_variance(COV, sensed, TARGETS)
                - total_variance(COV, set(sensed) | set(leg), TARGETS))
    assert info.gain(leg) == pytest.approx(want, abs=1e-8)


@settings(max_examples=20, deadline=None)
@given(st.lists(st.integers(0, 34), max_size=6), st.lists(st.integers(0, 34), max_size=5),
       st.lists(st.integers(0, 34), max_size=5), st.sampled_from(["mi", "variance"]))
def test_commit_follows_the_chain_rule(sensed, first, second, criterion):
    """gain(B1 + B2 | A) = gain(B1 | A) + gain(B2 | A + B1), and commit returns gain(B1)."""
    info = PathInformation(COV, sensed, criterion=criterion, targets=TARGETS)
    together = info.gain([*first, *second])
    committed = info.commit(first)
    assert committed == pytest.approx(PathInformation(COV, sensed, criterion=criterion,
                                                      targets=TARGETS).gain(first), abs=1e-9)
    assert committed + info.gain(second) == pytest.approx(together, abs=1e-8)
    assert info.sensed[first].all()


def test_batched_gains_equal_one_at_a_time():
    info = PathInformation(COV, [3, 4], criterion="variance", targets=TARGETS)
    legs = [[5, 6, 7], [10], [3], [12, 13, 12, 19, 26]]
    assert np.allclose(info.gain_many(legs), [info.gain(leg) for leg in legs], atol=1e-12)
    assert info.gain([3, 4]) == 0.0  # nothing new


def test_variance_gain_is_monotone_and_mi_is_not():
    """The variance criterion never loses by sensing more; Krause's MI does once A is most of
    V (module doc of path_information)."""
    info = PathInformation(COV, list(range(28)), criterion="variance", targets=TARGETS)
    assert (info.gains()[28:] >= 0).all()
    mi = PathInformation(COV, list(range(28)), criterion="mi")
    assert (mi.gains()[28:] < 0).any()


def test_bad_input_is_refused():
    with pytest.raises(ValueError, match="criterion 'entropy'"):
        PathInformation(COV, criterion="entropy")
    with pytest.raises(ValueError, match="square"):
        PathInformation(np.ones((3, 4)))
    with pytest.raises(ValueError, match="sensed cells"):
        PathInformation(COV, [99])
    with pytest.raises(ValueError, match="positive variances"):
        PathInformation(-np.eye(4))
    with pytest.raises(ValueError, match="positive definite"):
        PathInformation(np.array([[1.0, 2.0], [2.0, 1.0]]), [0, 1])


def test_motion_graph_matches_networkx():
    blocked = np.zeros((9, 11), dtype=bool)
    blocked[2:7, 5] = True
    grid = Grid(11, 9, 0.5, blocked=blocked)
    graph = motion_graph(grid)
    assert motion_graph(grid) is graph  # one per grid
    for source in (0, 40, 98):
        want = nx.single_source_dijkstra_path_length(grid.graph, source)
        got = graph.distances(source)
        assert all(got[c] == pytest.approx(d, abs=1e-12) for c, d in want.items())
        assert np.isinf(np.delete(got, list(want))).all()
        for target in (10, 58, 94):
            leg = graph.leg(source, target)
            assert leg[0] == source
            assert leg[-1] == target
            assert all(grid.graph.has_edge(u, v) for u, v in itertools.pairwise(leg))
            length = sum(grid.graph.edges[u, v]["weight"] for u, v in itertools.pairwise(leg))
            assert length == pytest.approx(want[target], abs=1e-12)
    assert graph.route([0, 0, 10]).tolist() == graph.leg(0, 10).tolist()
    with pytest.raises(ValueError, match="not a free cell"):
        graph.distances(int(np.flatnonzero(blocked.reshape(-1))[0]))


def test_unreachable_leg_is_refused():
    blocked = np.zeros((3, 5), dtype=bool)
    blocked[:, 2] = True
    grid = Grid(5, 3, 1.0, blocked=blocked)
    with pytest.raises(ValueError, match="no path from cell 0 to cell 4"):
        motion_graph(grid).leg(0, 4)


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 34), st.lists(st.floats(0, 5), min_size=35, max_size=35))
def test_tree_sums_add_the_values_along_every_path(root, values):
    graph = motion_graph(GRID)
    if not GRID.free[root]:
        return
    values = np.array(values)
    sums = tree_sums(graph.predecessors(root), values, root)
    for cell in GRID.free_indices:
        path = graph.leg(root, int(cell))
        assert sums[cell] == pytest.approx(values[path[1:]].sum(), abs=1e-9)


def test_travel_time_of_simple_paths():
    travel = TravelTime(0.5, turn_rate=1.5, corner_time=3.5, start_time=5.0, stretch=1.1)
    straight = [[0.5, 0.5], [1.5, 0.5], [2.5, 0.5], [2.5, 0.5]]
    assert travel.seconds(straight) == pytest.approx(1.1 * 2 / 0.5 + 5.0)
    u_turn = [[0.5, 0.5], [1.5, 0.5], [1.5, 1.5], [0.5, 1.5]]  # two sharp 90-degree corners
    assert travel.seconds(u_turn) == pytest.approx(1.1 * 3 / 0.5 + math.pi / 1.5 + 2 * 3.5 + 5)
    gentle = [[0.5, 0.5], [1.5, 0.5], [2.5, 1.5]]  # 45 degrees: turning, not sharp
    assert travel.seconds(gentle) == pytest.approx(
        1.1 * (1 + math.sqrt(2)) / 0.5 + (math.pi / 4) / 1.5 + 5)
    assert travel.seconds([[1.0, 1.0]]) == 0.0
    with pytest.raises(ValueError, match=r"TravelTime\.speed must be a finite number > 0"):
        TravelTime(0.0)
    with pytest.raises(ValueError, match="stretch must be a finite number >= 1"):
        TravelTime(0.5, stretch=0.9)
