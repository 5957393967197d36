"""The area planners: budgets kept, valid paths to the meeting cells, the greedy step against
brute force, the lawnmower's strips, determinism and bad input."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rmipp.planning.gp import se_kernel_from_sqdist, squared_distances
from rmipp.planning.grid import Grid
from rmipp.planning.paths import PlanFlag, plan_team
from rmipp.planning.planners import PLANNERS, AreaRequest, TravelTime, plan_area
from rmipp.planning.planners.budgeted import plan_budgeted
from rmipp.planning.planners.lawnmower import strip_rows
from rmipp.planning.planners.path_information import PathInformation
from rmipp.planning.planners.request import path_length

BUDGETED = ("budgeted", "lawnmower", "random")


def world(nx=15, ny=12, wall=True) -> Grid:
    blocked = np.zeros((ny, nx), dtype=bool)
    if wall:
        blocked[4:8, 3:5] = True
    return Grid(nx, ny, 1.0, blocked=blocked)


def prior(grid: Grid, length=2.0, noise=0.05) -> np.ndarray:
    cov = se_kernel_from_sqdist(squared_distances(grid.centres), 1.0, length)
    cov[np.diag_indices_from(cov)] += noise**2
    return cov


def request(grid=None, n=3, budget=None, time_limit=None, seed=0, **kw) -> AreaRequest:
    grid = grid or world()
    rows = np.linspace(1, grid.ny - 2, n).astype(int)
    starts = grid.index(rows, np.zeros(n, dtype=int))
    goals = grid.index(np.arange(n) + grid.ny // 2 - 1, np.full(n, grid.nx // 2))
    cov = prior(grid)
    area = grid.areas(2)[0]
    return AreaRequest(grid, starts, goals, area, covariances=[cov] * n,
                       sensed=kw.pop("sensed", [[]] * n), alpha=2.0, budget=budget,
                       time_limit=time_limit,
                       travel=TravelTime(0.5) if time_limit is not None else None,
                       seed=seed, **kw)


def check_paths(req: AreaRequest, plan) -> None:
    graph = req.grid.graph
    assert len(plan.robots) == req.n
    for k, rp in enumerate(plan.robots):
        cells = rp.cells
        assert cells[0] == req.starts[k]
        assert cells[-1] == req.goals[k]
        assert req.grid.free[cells].all()
        assert all(u == v or graph.has_edge(u, v) for u, v in itertools.pairwise(cells.tolist()))
        assert rp.cost == pytest.approx(path_length(req.grid, cells))


@pytest.mark.parametrize("name", BUDGETED)
@pytest.mark.parametrize("budget", [30.0, 45.0, 80.0])
def test_team_budget_is_never_exceeded(name, budget):
    req = request(budget=budget)
    plan = plan_area(name, req)
    check_paths(req, plan)
    assert plan.total_cost <= budget + 1e-9
    spent = 0.0
    for k, rp in enumerate(plan.robots):  # sequential planners keep each robot's allowance
        assert name == "budgeted" or rp.cost <= req.allowance(k, spent) + 1e-9
        spent += rp.cost
    assert plan.total_cost > req.shortest().sum()  # the slack was used


@pytest.mark.parametrize("name", BUDGETED)
@pytest.mark.parametrize("limit", [40.0, 90.0])
def test_time_to_the_meeting_is_kept(name, limit):
    req = request(time_limit=limit)
    plan = plan_area(name, req)
    check_paths(req, plan)
    for rp in plan.robots:
        assert req.seconds(rp.cells) <= limit + 1e-9
    assert max(req.seconds(rp.cells) for rp in plan.robots) > 0.6 * limit


@settings(max_examples=15, deadline=None)
@given(st.integers(0, 10_000), st.floats(1.0, 3.0), st.sampled_from(BUDGETED))
def test_random_worlds_keep_both_budgets(seed, factor, name):
    rng = np.random.default_rng(seed)
    grid = Grid(12, 10, 1.0, blocked=rng.random((10, 12)) < 0.12)
    free = grid.free_indices[grid.reachable([int(grid.free_indices[0])])[grid.free_indices]]
    n = int(rng.integers(1, 4))
    starts, goals = rng.choice(free, n), rng.choice(free, n)
    probe = AreaRequest(grid, starts, goals, free, covariances=[prior(grid)] * n)
    shortest = probe.shortest()
    budget = float(shortest.sum() * factor + 1.0)
    travel = TravelTime(0.5)
    limit = max(travel.seconds(grid.centres[probe.graph.leg(int(s), int(t))])
                for s, t in zip(starts, goals, strict=True)) * factor + 1.0
    req = AreaRequest(grid, starts, goals, free, covariances=[prior(grid)] * n, budget=budget,
                      time_limit=limit, travel=travel, seed=seed)
    plan = plan_area(name, req)
    check_paths(req, plan)
    assert plan.total_cost <= budget + 1e-9
    assert all(req.seconds(rp.cells) <= limit + 1e-9 for rp in plan.robots)


def brute_force_first_leg(req: AreaRequest, criterion: str):
    """The insertion rule by brute force: for every waypoint c whose whole path fits, the
    information of the cells of s -> c -> t less that of s -> t (a fresh PathInformation
    each time, no screening or batches) per metre of detour."""
    s, t = int(req.starts[0]), int(req.goals[0])

    def fresh():
        return PathInformation(req.covariances[0], [s], criterion=criterion,
                               targets=req.grid.free)

    direct = req.graph.leg(t, s)[::-1]
    base = fresh().gain(direct)
    best = None
    for c in req.area_cells.tolist():
        if c == s:
            continue
        path = np.concatenate([req.graph.leg(s, c), req.graph.leg(t, c)[::-1][1:]])
        if not req.fits(0, path, 0.0):
            continue
        detour = max(path_length(req.grid, path) - path_length(req.grid, direct), 0.1)
        rate = (fresh().gain(path) - base) / detour
        if best is None or rate > best[0] + 1e-12:
            best = (rate, c)
    return best


@pytest.mark.parametrize("criterion", ["mi", "variance"])
@pytest.mark.parametrize("budget", [12.0, 20.0])
def test_greedy_first_waypoint_is_the_brute_force_best(criterion, budget):
    """One robot: its first waypoint is the feasible cell of highest information per metre
    of detour, found by trying every cell with a fresh PathInformation."""
    grid = world(7, 6, wall=False)
    req = AreaRequest(grid, [0], [grid.index(np.array(3), np.array(6)).item()], np.arange(42),
                      covariances=[prior(grid, length=1.5)], budget=budget)
    plan = plan_budgeted(req, criterion=criterion, min_rate=0.0)
    _, best = brute_force_first_leg(req, criterion)
    assert plan.waypoints[0][0] == best


def path_value(req, cells, criterion):
    info = PathInformation(req.covariances[0], [], criterion=criterion, targets=req.grid.free)
    return info.gain(cells)


@pytest.mark.parametrize("criterion", ["mi", "variance"])
def test_greedy_path_against_brute_force_over_two_waypoints(criterion):
    """On a 6 x 5 grid, the greedy path's information against the best of every path
    start -> w1 -> w2 -> goal (shortest legs) within the same budget: at least 85 %."""
    grid = world(6, 5, wall=False)
    goal = grid.index(np.array(2), np.array(5)).item()
    req = AreaRequest(grid, [0], [goal], np.arange(30), covariances=[prior(grid, length=1.5)],
                      budget=11.0)
    plan = plan_budgeted(req, criterion=criterion, min_rate=0.0)
    ours = path_value(req, plan.robots[0].cells, criterion)
    best = 0.0
    for w1, w2 in itertools.product(range(30), repeat=2):
        cells = req.graph.route([0, w1, w2, goal])
        if path_length(grid, cells) <= 11.0 + 1e-9:
            best = max(best, path_value(req, cells, criterion))
    assert ours >= 0.85 * best
    assert plan.robots[0].gain == pytest.approx(ours, rel=1e-9, abs=1e-9)


@pytest.mark.parametrize("allocation", ["team", "sequential"])
def test_budgeted_values_the_team_plans_so_far(allocation):
    """Robots plan given each other's paths: two robots with the same start and goal share
    little beyond their ends, and (sequential) the second gains less than it would alone."""
    grid = world(wall=False)
    start, goal = grid.index(np.array(5), np.array(0)).item(), grid.index(np.array(6),
                                                                         np.array(7)).item()
    cov = prior(grid)
    req = AreaRequest(grid, [start, start], [goal, goal], grid.areas(2)[0],
                      covariances=[cov, cov], budget=40.0)
    plan = plan_budgeted(req, allocation=allocation)
    first, second = (set(rp.cells.tolist()) for rp in plan.robots)
    assert len(first & second) <= 4  # the start, the goal and a cell next to each
    if allocation == "sequential":
        alone = plan_budgeted(AreaRequest(grid, [start], [goal], grid.areas(2)[0],
                                          covariances=[cov], budget=20.0),
                              allocation=allocation)
        assert plan.robots[1].gain < alone.robots[0].gain


def test_budgeted_skips_what_a_robot_has_sensed():
    grid = world(wall=False)
    req = request(grid, n=1, budget=40.0)
    area = np.asarray(req.area_cells)
    done = request(grid, n=1, budget=40.0, sensed=[area])
    plan = plan_budgeted(done)
    assert plan.robots[0].flags == (PlanFlag.DIRECT,)
    assert plan_budgeted(req).robots[0].flags == ()


def test_strip_rows_spread_evenly():
    band = np.arange(10, 16)
    assert strip_rows(band, 1).tolist() == [13]
    assert strip_rows(band, 2).tolist() == [11, 14]
    assert strip_rows(band, 3).tolist() == [11, 13, 15]
    assert strip_rows(band, 6).tolist() == band.tolist()
    with pytest.raises(ValueError, match="count must be in"):
        strip_rows(band, 7)


@pytest.mark.parametrize("budget", [40.0, 70.0, None])
def test_lawnmower_covers_its_strips(budget):
    """Every cell of every strip row of a robot's band, between the area's first and last
    column, is on its path; the strips stay in the robot's band."""
    grid = world(14, 12, wall=False)
    req = request(grid, n=2, budget=budget, time_limit=400.0)
    plan = plan_area("lawnmower", req)
    check_paths(req, plan)
    cols = np.unique(np.asarray(req.area_cells) % grid.nx)
    bands = np.array_split(np.arange(grid.ny), 2)
    for k, rp in enumerate(plan.robots):
        rows = np.unique(plan.waypoints[k] // grid.nx)
        assert rows.size >= 1
        assert set(rows) <= set(bands[k])
        on_path = set(rp.cells.tolist())
        for r in rows:
            assert {int(r) * grid.nx + int(c) for c in cols} <= on_path
    if budget is None:  # the time allows every row: the area is covered
        assert set(np.asarray(req.area_cells).tolist()) <= set(plan.planned_cells.tolist())


def test_lawnmower_drives_around_obstacles():
    req = request(world(), n=3, budget=90.0)
    plan = plan_area("lawnmower", req)
    check_paths(req, plan)
    assert all(rp.flags == () for rp in plan.robots)


@pytest.mark.parametrize("name", list(PLANNERS))
def test_same_request_same_plan(name):
    first = plan_area(name, request(budget=50.0, time_limit=200.0, seed=7))
    second = plan_area(name, request(budget=50.0, time_limit=200.0, seed=7))
    assert [p.tolist() for p in first.paths] == [p.tolist() for p in second.paths]


def test_random_depends_on_its_seed_only():
    seq = np.random.SeedSequence(5)
    a = plan_area("random", request(budget=60.0, seed=seq))
    b = plan_area("random", request(budget=60.0, seed=seq))  # the caller's object is not used up
    c = plan_area("random", request(budget=60.0, seed=6))
    assert [p.tolist() for p in a.paths] == [p.tolist() for p in b.paths]
    assert [p.tolist() for p in a.paths] != [p.tolist() for p in c.paths]


def test_paper_planner_is_plan_team():
    req = request(budget=50.0)
    ours = plan_area("paper", req)
    ref = plan_team(req.grid, starts=req.starts, goals=req.goals, area_cells=req.area_cells,
                    covariances=req.covariances, sensed=req.sensed, alpha=2.0, budget=50.0)
    assert [p.tolist() for p in ours.paths] == [p.tolist() for p in ref.paths]
    assert [r.q for r in ours.robots] == [r.q for r in ref.robots]


def test_unknown_planner_is_refused():
    with pytest.raises(ValueError, match="unknown planner 'tsp': expected one of 'paper'"):
        plan_area("tsp", request())


@pytest.mark.parametrize("name", BUDGETED)
def test_too_short_budgets_are_refused(name):
    with pytest.raises(ValueError, match=r"budget 5 m is below .* shortest start-to-goal"):
        plan_area(name, request(budget=5.0))
    with pytest.raises(ValueError, match=r"time_limit 10 s is below the .* s robot 0 needs"):
        plan_area(name, request(time_limit=10.0))


def test_bad_requests_are_refused():
    grid = world()
    cov = prior(grid)
    with pytest.raises(ValueError, match="same n >= 1 robots"):
        AreaRequest(grid, [0, 1], [2], grid.areas(2)[0], covariances=[cov])
    with pytest.raises(ValueError, match="exactly one of covariances and gains"):
        AreaRequest(grid, [0], [2], grid.areas(2)[0])
    with pytest.raises(ValueError, match="blocked cells"):
        AreaRequest(grid, [4 * 15 + 3], [2], grid.areas(2)[0], covariances=[cov])
    with pytest.raises(ValueError, match="budget must be a finite number >= 0"):
        AreaRequest(grid, [0], [2], grid.areas(2)[0], covariances=[cov], budget=-1.0)
    with pytest.raises(ValueError, match="time_limit needs a travel model"):
        AreaRequest(grid, [0], [2], grid.areas(2)[0], covariances=[cov], time_limit=60.0)
    with pytest.raises(ValueError, match="criterion 'entropy'"):
        plan_budgeted(request(), criterion="entropy")
    with pytest.raises(ValueError, match="min_rate must be"):
        plan_budgeted(request(), min_rate=-1.0)
    with pytest.raises(ValueError, match="covariances\\[0\\] must have shape"):
        plan_budgeted(AreaRequest(grid, [0], [2], grid.areas(2)[0], covariances=[np.eye(3)]))


def test_budgeted_with_local_gain_functions():
    """Worlds planned with local gains (no N x N prior): the MI criterion from the gain
    functions, budgets kept; the variance criterion needs covariances."""
    from rmipp.planning.local_information import LocalGains

    grid = world()
    gains = [LocalGains(grid.centres, 1.0, 2.0, 0.05, radius=4.0)] * 2
    rows = np.array([2, 9])
    req = AreaRequest(grid, grid.index(rows, np.zeros(2, dtype=int)),
                      grid.index(rows - 1, np.full(2, 7)), grid.areas(2)[0], gains=gains,
                      budget=40.0)
    plan = plan_budgeted(req, criterion="mi")
    check_paths(req, plan)
    assert req.shortest().sum() < plan.total_cost <= 40.0 + 1e-9
    with pytest.raises(ValueError, match="needs covariances"):
        plan_budgeted(req)


@pytest.mark.parametrize("name", BUDGETED)
def test_a_time_limit_below_the_model_leaves_the_shortest_path(name):
    """Above the straight-line time but below the model's estimate of the shortest path: no
    waypoint fits, the robot drives its shortest path."""
    probe = request(n=1)
    travel = TravelTime(0.5)
    straight = max(probe.shortest() / travel.speed)
    modelled = max(travel.seconds(probe.grid.centres[probe.graph.leg(int(s), int(t))])
                   for s, t in zip(probe.starts, probe.goals, strict=True))
    assert straight < modelled
    plan = plan_area(name, request(n=1, time_limit=(straight + modelled) / 2))
    assert plan.robots[0].flags == (PlanFlag.DIRECT,)
    assert plan.total_cost == pytest.approx(probe.shortest().sum())
