from __future__ import annotations

import heapq
import itertools
import math

import networkx as nx
import numpy as np
import pytest

from rmipp.planning.gp import se_kernel
from rmipp.planning.grid import Grid
from rmipp.planning.information import information_gains
from rmipp.planning.paths import (
    EdgeCosts,
    PlanFlag,
    UnreachableError,
    path_cost,
    plan_team,
    shortest_path,
    waypoints,
)


def random_grid(seed: int, nx_: int = 12, ny: int = 9, density: float = 0.25) -> Grid:
    rng = np.random.default_rng(seed)
    return Grid(nx_, ny, 0.5, (0.0, 0.0), rng.random((ny, nx_)) < density)


def naive_dijkstra(grid: Grid, s: int, weight) -> dict[int, float]:
    """Reference Dijkstra over the 8-neighbourhood rule, written from the grid mask alone."""
    blocked = grid.blocked
    dist = {s: 0.0}
    heap = [(0.0, s)]
    done: set[int] = set()
    while heap:
        d, u = heapq.heappop(heap)
        if u in done:
            continue
        done.add(u)
        ru, cu = divmod(u, grid.nx)
        for dr in (-1, 0, 1):
            for dc in (-1, 0, 1):
                r, c = ru + dr, cu + dc
                if (dr, dc) == (0, 0) or not (0 <= r < grid.ny and 0 <= c < grid.nx):
                    continue
                if blocked[r, c] or (dr and dc and (blocked[ru + dr, cu] or blocked[ru, cu + dc])):
                    continue
                v = r * grid.nx + c
                nd = d + weight(u, v)
                if nd < dist.get(v, math.inf):
                    dist[v] = nd
                    heapq.heappush(heap, (nd, v))
    return dist


def euclid(grid: Grid):
    c = grid.centres
    return lambda u, v: float(np.hypot(*(c[u] - c[v])))


def covariance(grid: Grid, signal: float = 1.0, length: float = 1.0, noise: float = 0.1):
    k = se_kernel(grid.centres, grid.centres, signal, length)
    return k + noise**2 * np.eye(grid.n_cells)


def assert_valid_path(grid: Grid, cells, s: int, t: int):
    cells = np.asarray(cells)
    assert cells[0] == s
    assert cells[-1] == t
    assert np.all(grid.free[cells])
    for u, v in itertools.pairwise(cells):
        assert grid.graph.has_edge(int(u), int(v))


@pytest.mark.parametrize("seed", range(6))
def test_dijkstra_cost_matches_networkx_and_naive_reference(seed):
    grid = random_grid(seed)
    rng = np.random.default_rng(100 + seed)
    free = grid.free_indices
    s = int(rng.choice(free))
    ref = naive_dijkstra(grid, s, euclid(grid))
    targets = rng.choice(free, size=10, replace=False)
    for t in targets.tolist():
        if t not in ref:
            with pytest.raises(UnreachableError, match=f"cell {t}"):
                shortest_path(grid.graph, s, t)
            continue
        p = shortest_path(grid.graph, s, t)
        assert p.cost == pytest.approx(ref[t], rel=1e-12, abs=1e-12)
        assert p.cost == pytest.approx(nx.shortest_path_length(grid.graph, s, t, "weight"))
        assert p.cost == pytest.approx(path_cost(grid.graph, p.cells))
        assert_valid_path(grid, p.cells, s, t)


def test_dijkstra_with_inflated_costs_matches_naive_reference():
    grid = random_grid(11, density=0.15)
    costs = EdgeCosts(grid.graph, 2.5)
    rng = np.random.default_rng(5)
    free = grid.free_indices.tolist()
    s, t = free[0], free[-1]
    first = shortest_path(grid.graph, s, t, weight=costs)
    costs.inflate(first.cells)
    inflated = {(int(u), int(v)) for u, v in itertools.pairwise(first.cells)}
    inflated |= {(v, u) for u, v in inflated}
    base = euclid(grid)
    ref = naive_dijkstra(grid, s, lambda u, v: base(u, v) * (2.5 if (u, v) in inflated else 1))
    for t2 in rng.choice(free, 8, replace=False).tolist():
        if t2 in ref:
            assert shortest_path(grid.graph, s, t2, weight=costs).cost == pytest.approx(ref[t2])
    # the base graph is untouched
    assert path_cost(grid.graph, first.cells) == pytest.approx(first.cost)


def test_unreachable_and_blocked_cells_are_named():
    blocked = np.zeros((4, 6), bool)
    blocked[:, 3] = True
    grid = Grid(6, 4, 1.0, blocked=blocked)
    with pytest.raises(UnreachableError, match="no path from cell 0 to cell 5") as info:
        shortest_path(grid.graph, 0, 5)
    assert (info.value.source, info.value.target) == (0, 5)
    assert isinstance(info.value, ValueError)
    with pytest.raises(UnreachableError, match="target cell 3 is blocked"):
        shortest_path(grid.graph, 0, 3)


def test_edge_costs_validation():
    grid = Grid(3, 3, 1.0)
    with pytest.raises(ValueError, match="alpha must be a finite number >= 1"):
        EdgeCosts(grid.graph, 0.5)
    with pytest.raises(ValueError, match="not joined by an edge"):
        path_cost(grid.graph, [0, 8])


def test_waypoints_drop_repeats():
    grid = Grid(4, 3, 2.0, (10.0, 20.0))
    w = waypoints(grid, [0, 0, 1, 5, 5, 5, 6])
    np.testing.assert_allclose(w, [[11, 21], [13, 21], [13, 23], [15, 23]])
    assert waypoints(grid, []).shape == (0, 2)


# --------------------------------------------------------------------------- team planner


def second_robot_overlap(alpha: float) -> int:
    """Two robots from the same start to the same meeting cell, area = two stacked cells."""
    grid = Grid(11, 7, 1.0)
    s, t = grid.index(3, 0), grid.index(3, 10)
    c, c_up = int(grid.index(3, 5)), int(grid.index(4, 5))
    cov = covariance(grid)
    plan = plan_team(
        grid,
        starts=[s, s],
        goals=[t, t],
        area_cells=[c, c_up],
        covariances=[cov, cov],
        sensed=[[c_up], []],  # robot 0 can only pick c; robot 1 then gets c_up
        alpha=alpha,
    )
    r0, r1 = plan.robots
    assert r0.q == c
    assert r1.q == c_up
    return len(set(r0.cells.tolist()) & set(r1.cells.tolist()))


def test_alpha_reduces_overlap_of_second_robot():
    plain = second_robot_overlap(1.0)
    inflated = second_robot_overlap(3.0)
    assert inflated < plain
    assert inflated == 2  # only the shared start and meeting cells


def random_team_case(seed: int, n: int = 3):
    rng = np.random.default_rng(seed)
    blocked = rng.random((10, 14)) < 0.15
    grid0 = Grid(14, 10, 0.5, (0.0, 0.0), blocked)
    seed_cell = int(grid0.free_indices[0])
    grid = grid0.with_blocked(~grid0.reachable([seed_cell]))
    free = grid.free_indices
    starts = rng.choice(free[grid.centres[free, 0] < 1.5], n, replace=False)
    goals = rng.choice(free[grid.centres[free, 0] > 5.0], n, replace=False)
    area = grid.areas(2)[0]
    covs = [covariance(grid, 1.0, float(ell)) for ell in rng.uniform(0.5, 1.5, n)]
    sensed = [rng.choice(free, 5, replace=False) for _ in range(n)]
    return grid, starts, goals, area, covs, sensed


@pytest.mark.parametrize("seed", range(3))
def test_each_q_is_argmax_of_gains_given_earlier_paths(seed):
    grid, starts, goals, area, covs, sensed = random_team_case(seed)
    plan = plan_team(grid, starts=starts, goals=goals, area_cells=area, covariances=covs,
                     sensed=sensed, alpha=2.0)
    cand = grid.free_cells(area)
    base = euclid(grid)
    mult: dict[tuple[int, int], float] = {}
    for k, r in enumerate(plan.robots):
        earlier = [p.cells for p in plan.robots[:k]]
        sensed_k = np.unique(np.concatenate([sensed[k], *earlier])).astype(int)
        gains = information_gains(covs[k], candidates=cand, sensed=sensed_k)
        assert r.q == int(np.argmax(gains))
        assert r.gain == gains[r.q]
        assert r.flags == ()
        assert_valid_path(grid, r.cells, starts[k], goals[k])
        assert r.q in r.cells
        assert r.cost == pytest.approx(sum(base(u, v) for u, v in itertools.pairwise(r.cells)))
        # oracle of the inflation: each edge costs base * alpha^(earlier robots that used it)
        def w(u, v, _d=None, mult=mult):
            return base(u, v) * mult.get((u, v), 1.0)
        assert r.inflated_cost == pytest.approx(
            sum(w(int(u), int(v)) for u, v in itertools.pairwise(r.cells))
        )
        # both legs are shortest under those inflated costs
        i_q = int(np.flatnonzero(r.cells == r.q)[0])
        leg1, leg2 = r.cells[: i_q + 1], r.cells[i_q:]
        for leg in (leg1, leg2):
            best = nx.shortest_path_length(grid.graph, int(leg[0]), int(leg[-1]), weight=w)
            got = sum(w(int(u), int(v)) for u, v in itertools.pairwise(leg))
            assert got == pytest.approx(best)
        used = {(int(u), int(v)) for u, v in itertools.pairwise(r.cells) if u != v}
        for u, v in used | {(v, u) for u, v in used}:
            mult[u, v] = mult.get((u, v), 1.0) * 2.0
    assert plan.total_cost == pytest.approx(sum(r.cost for r in plan.robots))


def test_plan_is_deterministic():
    case = random_team_case(4)
    grid, starts, goals, area, covs, sensed = case
    kw = {"starts": starts, "goals": goals, "area_cells": area, "covariances": covs,
          "sensed": sensed, "alpha": 1.5, "budget": None}
    a, b = plan_team(grid, **kw), plan_team(grid, **kw)
    for x, y in zip(a.robots, b.robots, strict=True):
        np.testing.assert_array_equal(x.cells, y.cells)
        assert (x.q, x.gain, x.cost, x.inflated_cost) == (y.q, y.gain, y.cost, y.inflated_cost)


@pytest.mark.parametrize("seed", range(8))
def test_budget_is_respected(seed):
    grid, starts, goals, area, covs, sensed = random_team_case(seed, n=4)
    rng = np.random.default_rng(seed)
    shortest = sum(nx.shortest_path_length(grid.graph, int(s), int(t), "weight")
                   for s, t in zip(starts, goals, strict=True))
    budget = shortest * float(rng.uniform(1.0, 1.6))
    plan = plan_team(grid, starts=starts, goals=goals, area_cells=area, covariances=covs,
                     sensed=sensed, alpha=2.0, budget=budget)
    assert plan.total_cost <= budget * (1 + 1e-9)
    free_plan = plan_team(grid, starts=starts, goals=goals, area_cells=area, covariances=covs,
                          sensed=sensed, alpha=2.0)
    for k, r in enumerate(plan.robots):
        assert_valid_path(grid, r.cells, starts[k], goals[k])
        if PlanFlag.DIRECT in r.flags:
            assert r.q is None
            assert math.isnan(r.gain)
        else:
            assert r.q in r.cells
    if free_plan.total_cost <= budget:
        # a budget that the unconstrained plan meets changes nothing
        assert [r.q for r in plan.robots] == [r.q for r in free_plan.robots]


def test_tight_budget_forces_direct_paths_and_too_small_budget_is_an_error():
    grid, starts, goals, area, covs, sensed = random_team_case(2, n=3)
    shortest = sum(nx.shortest_path_length(grid.graph, int(s), int(t), "weight")
                   for s, t in zip(starts, goals, strict=True))
    kw = {"starts": starts, "goals": goals, "area_cells": area, "covariances": covs,
          "sensed": sensed, "alpha": 2.0}
    plan = plan_team(grid, budget=shortest, **kw)
    assert plan.total_cost == pytest.approx(shortest)
    g = grid.graph
    for k, r in enumerate(plan.robots):
        d_st = nx.shortest_path_length(g, int(starts[k]), int(goals[k]), "weight")
        assert r.cost == pytest.approx(d_st)
        if r.q is None:
            assert PlanFlag.DIRECT in r.flags
        else:  # q lies on a shortest s-t path
            d_sq = nx.shortest_path_length(g, int(starts[k]), r.q, "weight")
            d_qt = nx.shortest_path_length(g, r.q, int(goals[k]), "weight")
            assert d_sq + d_qt == pytest.approx(d_st)
    with pytest.raises(ValueError, match=r"budget .* is below"):
        plan_team(grid, budget=0.9 * shortest, **kw)


def test_plan_team_validation():
    grid = Grid(5, 5, 1.0, blocked=np.eye(5, dtype=bool)[::-1])
    cov = covariance(grid)
    kw = {"goals": [0], "area_cells": np.arange(25), "covariances": [cov], "alpha": 1.0}
    with pytest.raises(ValueError, match="starts contains blocked cells"):
        plan_team(grid, starts=[4], **kw)
    with pytest.raises(ValueError, match="one matrix per robot"):
        plan_team(grid, starts=[0], **{**kw, "covariances": [cov, cov]})
    with pytest.raises(ValueError, match=r"shape \(25, 25\)"):
        plan_team(grid, starts=[0], **{**kw, "covariances": [cov[:5, :5]]})
    with pytest.raises(ValueError, match="no free cell"):
        plan_team(grid, starts=[0], **{**kw, "area_cells": [4, 8]})
    with pytest.raises(ValueError, match="alpha"):
        plan_team(grid, starts=[0], **{**kw, "alpha": 0.0})
    # the anti-diagonal wall splits the grid: the goal on the other side is unreachable
    with pytest.raises(UnreachableError, match="cell 24"):
        plan_team(grid, starts=[0], **{**kw, "goals": [24], "area_cells": [1]})


def test_direct_path_falls_back_to_the_shortest_route_when_avoidance_breaks_the_budget():
    """Two robots, the same start and goal on one row (the straight row is the unique shortest
    path), no area cell on it, budget = exactly two shortest paths: the second robot's
    overlap-avoiding route costs more than its allowance, so it must take the straight row."""
    grid = Grid(7, 5, 1.0, (0.0, 0.0), np.zeros((5, 7), dtype=bool))
    s, t = 2 * 7 + 0, 2 * 7 + 6
    area = np.array([c for c in range(grid.n_cells) if c // 7 != 2])
    d_st = nx.shortest_path_length(grid.graph, s, t, "weight")
    assert d_st == pytest.approx(6.0)
    plan = plan_team(grid, starts=[s, s], goals=[t, t], area_cells=area,
                     covariances=[covariance(grid)] * 2, alpha=10.0, budget=2 * d_st)
    straight = np.arange(s, t + 1)
    for r in plan.robots:
        assert PlanFlag.DIRECT in r.flags
        assert r.q is None
        np.testing.assert_array_equal(r.cells, straight)
    assert plan.total_cost == pytest.approx(2 * d_st)


# --------------------------------------------------------------------------- sparse search


def networkx_path(graph, s, t, weight="weight"):
    return nx.single_source_dijkstra(graph, s, t, weight=weight)


@pytest.mark.parametrize("seed", range(8))
def test_sparse_search_returns_networkx_paths_ties_included(seed):
    """On open and cluttered grids (where many paths tie in cost), with Euclidean and with
    alpha-inflated costs, shortest_path (scipy's Dijkstra plus networkx's tie rule) returns the
    very cells networkx's Dijkstra returns, at the same floating-point cost."""
    rng = np.random.default_rng(seed)
    grid = random_grid(seed, 14, 11, density=0.0 if seed % 2 else 0.2)
    free = grid.free_indices
    costs = EdgeCosts(grid.graph, 1.5 + seed % 3)
    for _ in range(12):
        s, t = (int(c) for c in rng.choice(free, 2))
        try:
            want_cost, want = networkx_path(grid.graph, s, t)
        except nx.NetworkXNoPath:
            with pytest.raises(UnreachableError):
                shortest_path(grid.graph, s, t)
            continue
        got = shortest_path(grid.graph, s, t)
        assert got.cells.tolist() == want
        assert got.cost == want_cost
        # the same under the working costs, inflated along the paths found so far
        inflated_cost, inflated = networkx_path(grid.graph, s, t, lambda u, v, d: costs(u, v, d))
        got = shortest_path(grid.graph, s, t, weight=costs)
        assert got.cells.tolist() == inflated
        assert got.cost == inflated_cost
        costs.inflate(got.cells)


def test_sparse_search_on_a_large_open_grid():
    """Corner to corner of a 120 x 120 open grid: a long walk back through many ties."""
    grid = Grid(120, 120, 1.0)
    for s, t in ((0, grid.n_cells - 1), (119, 120 * 119), (5, 120 * 60 + 100)):
        want_cost, want = networkx_path(grid.graph, s, t)
        got = shortest_path(grid.graph, s, t)
        assert got.cells.tolist() == want
        assert got.cost == want_cost


def test_path_lengths_equal_networkx_both_ways():
    from rmipp.planning.paths import path_lengths

    grid = random_grid(3, density=0.3)
    costs = EdgeCosts(grid.graph, 3.0, symmetric=False)
    s = int(grid.free_indices[0])
    costs.inflate(shortest_path(grid.graph, s, int(grid.free_indices[-1])).cells)
    fwd = path_lengths(costs.matrix, s)
    back = path_lengths(costs.matrix, s, reverse=True)
    weight = lambda u, v, d: costs(u, v, d)  # noqa: E731
    want_fwd = nx.single_source_dijkstra_path_length(grid.graph, s, weight=weight)
    want_back = nx.single_source_dijkstra_path_length(grid.graph.reverse(), s,
                                                      weight=lambda u, v, d: costs(v, u, d))
    for dist, want in ((fwd, want_fwd), (back, want_back)):
        assert set(np.flatnonzero(np.isfinite(dist)).tolist()) == set(want)
        for c, d in want.items():
            assert dist[c] == pytest.approx(d, rel=1e-12)


def test_edge_costs_inflate_once_per_distinct_edge_and_keep_the_dict_view():
    grid = Grid(4, 3, 1.0)
    costs = EdgeCosts(grid.graph, 2.0)
    path = [0, 1, 2, 1, 0, 5]  # 0 -> 1 twice (and 1 -> 0 as its reverse), then a diagonal
    costs.inflate(path)
    assert costs.costs[0, 1] == 2.0
    assert costs.costs[1, 0] == 2.0
    assert costs.costs[1, 2] == 2.0
    assert costs.costs[2, 1] == 2.0
    assert costs.costs[0, 5] == pytest.approx(2.0 * math.sqrt(2.0))
    assert costs.costs[5, 0] == pytest.approx(2.0 * math.sqrt(2.0))
    assert costs.costs[4, 5] == 1.0
    assert costs.cost(path) == pytest.approx(8.0 + 2.0 * math.sqrt(2.0))
    assert costs(0, 1, {}) == 2.0
    assert grid.graph.edges[0, 1]["weight"] == 1.0  # the grid's graph is never touched
    one_way = EdgeCosts(grid.graph, 3.0, symmetric=False)
    one_way.inflate([0, 1])
    assert (one_way.costs[0, 1], one_way.costs[1, 0]) == (3.0, 1.0)
    with pytest.raises(ValueError, match="not joined by an edge"):
        costs.inflate([0, 2])
    with pytest.raises(ValueError, match="not joined by an edge"):
        costs.cost([0, 7])


def test_edge_costs_of_a_plain_networkx_graph():
    g = nx.DiGraph()
    g.add_weighted_edges_from([(0, 1, 1.0), (1, 2, 1.0), (0, 2, 2.5), (2, 0, 1.0)])
    costs = EdgeCosts(g, 2.0)
    assert shortest_path(g, 0, 2, weight=costs).cells.tolist() == [0, 1, 2]
    costs.inflate([0, 1, 2])
    assert shortest_path(g, 0, 2, weight=costs).cells.tolist() == [0, 2]
    named = nx.DiGraph()
    named.add_edge("a", "b", weight=1.0)
    with pytest.raises(ValueError, match="integer cells"):
        EdgeCosts(named, 2.0)


def test_plan_team_checks_each_distinct_covariance_once(monkeypatch):
    import rmipp.planning.paths as paths_module

    grid = Grid(8, 6, 1.0)
    shared = covariance(grid, length=1.5)
    other = covariance(grid, length=2.5)
    calls = []
    real = paths_module._validate

    def counting(c, check=True):
        calls.append((id(c), check))
        return real(c, check)

    monkeypatch.setattr(paths_module, "_validate", counting)
    kwargs = {"starts": [0, 8, 16], "goals": [47, 39, 31], "area_cells": np.arange(grid.n_cells),
              "alpha": 2.0}
    plan = plan_team(grid, covariances=[shared, shared, other], **kwargs)
    assert calls == [(id(shared), True), (id(other), True)]
    calls.clear()
    unchecked = plan_team(grid, covariances=[shared, shared, other], check_covariances=False,
                          **kwargs)
    assert all(check is False for _, check in calls)
    assert [r.cells.tolist() for r in unchecked.robots] == [r.cells.tolist() for r in plan.robots]
    asymmetric = shared.copy()
    asymmetric[0, 1] += 1e-3
    with pytest.raises(ValueError, match="not symmetric"):
        plan_team(grid, covariances=[asymmetric, shared, other], **kwargs)
