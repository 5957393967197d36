"""Planning on the paper's 25 x 25 grid (625 cells of 1 m, m = 3 areas, f = 10 subareas).

* ``plan_team`` for n = 7 robots over one area (target: under 0.5 s), without and with a budget.
* ``select_meetings`` for n = 5, F = 1, K = 10 placements per subarea, with a distance-based
  link probability (log-distance path loss, logistic reception); time reported.
* Side by side in one run (CPU time): the path searches against networkx's Dijkstra, and
  ``plan_team`` with and without its covariance checks.

Run: ``.venv/bin/python -m pytest benchmarks/bench_planning.py --benchmark-enable
-p no:cacheprovider -s``.
"""

from __future__ import annotations

import contextlib
import time

import numpy as np
import pytest

from rmipp.planning.gp import se_kernel
from rmipp.planning.grid import Grid
from rmipp.planning.meetings import select_meetings
from rmipp.planning.paths import plan_team

SIDE = 25


GRID_BLOCKED = np.zeros((SIDE, SIDE), dtype=bool)
GRID_BLOCKED[4:14, 12] = True  # short walls in the first two areas, as in the wall scenarios
GRID_BLOCKED[14:23, 4] = True


def _grid() -> Grid:
    return Grid(SIDE, SIDE, 1.0, (0.0, 0.0), GRID_BLOCKED)


def link_probability(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Multi-wall path loss (COST 231 form): 40 dB at 1 m, exponent 3, 6 dB per blocked cell
    crossed by the straight line; reception probability logistic around 55 dB (3 dB scale)."""
    d = np.maximum(np.linalg.norm(a[:, None, :] - b[None, :, :], axis=2), 0.5)
    t = np.linspace(0.0, 1.0, 64)
    pts = a[:, None, None, :] + t[None, None, :, None] * (b[None, :, None, :] - a[:, None, None, :])
    cells = np.clip(np.floor(pts).astype(int), 0, SIDE - 1)
    hit = GRID_BLOCKED[cells[..., 1], cells[..., 0]]  # (k, l, 64)
    flat = cells[..., 1] * SIDE + cells[..., 0]
    walls = np.array([[len(set(flat[i, j][hit[i, j]].tolist())) for j in range(len(b))]
                      for i in range(len(a))])
    loss = 40.0 + 30.0 * np.log10(d) + 6.0 * walls
    return 1.0 / (1.0 + np.exp((loss - 55.0) / 3.0))


@pytest.fixture(scope="module")
def team_case():
    grid = _grid()
    rng = np.random.default_rng(0)
    n = 7
    area = grid.areas(3)[0]
    rows = np.linspace(2, SIDE - 3, n).astype(int)
    starts = grid.index(rows, np.zeros(n, int))
    goals = grid.index(np.arange(10, 10 + n), np.full(n, 7))
    covs, sensed = [], []
    for _ in range(n):
        signal, length = rng.uniform(0.8, 1.2), rng.uniform(2.0, 4.0)
        k = se_kernel(grid.centres, grid.centres, signal, length)
        covs.append(k + 0.1**2 * np.eye(grid.n_cells))
        sensed.append(rng.choice(grid.free_indices, 8, replace=False))
    return grid, starts, goals, area, covs, sensed


def _blas_limit(threads: int | None):
    """Limit BLAS threads (a loaded 2-core machine thrashes with a multithreaded Cholesky)."""
    if threads is None:
        return contextlib.nullcontext()
    threadpoolctl = pytest.importorskip("threadpoolctl")
    return threadpoolctl.threadpool_limits(threads)


@pytest.mark.parametrize("blas_threads", [None, 1])
@pytest.mark.parametrize("budgeted", [False, True])
def test_plan_team_n7_one_area(benchmark, team_case, budgeted, blas_threads):
    grid, starts, goals, area, covs, sensed = team_case
    _ = grid.graph  # built once per grid; not part of a planning round
    budget = None
    if budgeted:
        free_plan = plan_team(grid, starts=starts, goals=goals, area_cells=area,
                              covariances=covs, sensed=sensed, alpha=2.0)
        budget = 0.8 * free_plan.total_cost

    def run():
        return plan_team(grid, starts=starts, goals=goals, area_cells=area, covariances=covs,
                         sensed=sensed, alpha=2.0, budget=budget)

    with _blas_limit(blas_threads):
        plan = benchmark(run)
    benchmark.extra_info["total_cost_m"] = plan.total_cost
    benchmark.extra_info["flags"] = [list(map(str, r.flags)) for r in plan.robots]
    print(f"\nplan_team n=7 blas_threads={blas_threads} budget={budget}: "
          f"total {plan.total_cost:.1f} m, cells {plan.planned_cells.size}, "
          f"mean {benchmark.stats.stats.mean * 1e3:.1f} ms")
    if budget is not None:
        assert plan.total_cost <= budget * (1 + 1e-9)


def test_select_meetings_paper_configuration(benchmark):
    grid = _grid()

    def run():
        return select_meetings(grid, link_probability, n=5, F=1, m=3, f=10, samples=10, seed=0)

    plan = benchmark.pedantic(run, rounds=1, iterations=1)
    for meeting in plan.meetings:
        print(f"\narea {meeting.area}: sb* {meeting.chosen} P_r {meeting.chosen_score.mean:.3f} "
              f"rounds {meeting.chosen_score.mean_rounds:.2f} | sb^r {meeting.random_subarea} "
              f"P_r {meeting.random_score.mean:.3f} rounds {meeting.random_score.mean_rounds:.2f}"
              f" | methods {sorted(set(meeting.chosen_score.methods))}")
        benchmark.extra_info[f"area{meeting.area}"] = {
            "chosen": meeting.chosen, "p_r": meeting.chosen_score.mean,
            "random": meeting.random_subarea, "p_r_random": meeting.random_score.mean,
        }
    print(f"select_meetings 25x25 m=3 f=10 K=10 n=5 F=1: {benchmark.stats.stats.mean:.2f} s")


def _cpu_best(fn, rounds: int = 7) -> float:
    best = float("inf")
    for _ in range(rounds):
        start = time.process_time()
        fn()
        best = min(best, time.process_time() - start)
    return best


def test_paths_sparse_vs_networkx(team_case):
    """The planner's path searches (scipy's Dijkstra with networkx's tie order) against
    networkx's Dijkstra on the same inflated costs, side by side (CPU time, one run): the same
    cells and costs, and the ratio."""
    import networkx as nx

    from rmipp.planning.paths import EdgeCosts, shortest_path

    grid = team_case[0]
    costs = EdgeCosts(grid.graph, 2.0)
    rng = np.random.default_rng(1)
    pairs = [tuple(int(c) for c in rng.choice(grid.free_indices, 2)) for _ in range(40)]
    for s, t in pairs[:10]:
        costs.inflate(shortest_path(grid.graph, s, t, weight=costs).cells)

    def weight(u, v, d):
        return costs(u, v, d)

    for s, t in pairs:
        want_cost, want = nx.single_source_dijkstra(grid.graph, s, t, weight=weight)
        got = shortest_path(grid.graph, s, t, weight=costs)
        assert got.cells.tolist() == want
        assert got.cost == want_cost
    ours = _cpu_best(lambda: [shortest_path(grid.graph, s, t, weight=costs) for s, t in pairs])
    theirs = _cpu_best(lambda: [nx.single_source_dijkstra(grid.graph, s, t, weight=weight)
                                for s, t in pairs])
    print(f"\n40 path searches on 25 x 25: sparse {ours * 1e3:.1f} ms CPU, networkx "
          f"{theirs * 1e3:.1f} ms CPU: {theirs / ours:.1f}x")


def test_plan_team_checked_vs_unchecked(team_case):
    """plan_team with the covariance checks (each distinct matrix once) and without them (for
    covariances the caller built, as the mission does), side by side: identical plans."""
    grid, starts, goals, area, covs, sensed = team_case
    kwargs = {"starts": starts, "goals": goals, "area_cells": area, "covariances": covs,
              "sensed": sensed, "alpha": 2.0}
    checked = plan_team(grid, **kwargs)
    unchecked = plan_team(grid, check_covariances=False, **kwargs)
    assert [r.cells.tolist() for r in checked.robots] == [r.cells.tolist()
                                                         for r in unchecked.robots]
    with_checks = _cpu_best(lambda: plan_team(grid, **kwargs), 5)
    without = _cpu_best(lambda: plan_team(grid, check_covariances=False, **kwargs), 5)
    print(f"\nplan_team n=7: checked {with_checks * 1e3:.1f} ms CPU, unchecked "
          f"{without * 1e3:.1f} ms CPU: {with_checks / without:.2f}x")
