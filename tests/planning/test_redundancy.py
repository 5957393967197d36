"""Redundancy-aware planning (planning.redundancy): squads, the leaders' plans against the
paper's planner over the leaders alone, every leader cell on every member's path, and the
hook in plan_team."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from rmipp.planning.paths import path_cost, plan_team, shortest_path
from rmipp.planning.redundancy import plan_redundant, squads
from tests.planning.test_paths import random_team_case


@given(st.integers(1, 14), st.data())
def test_squads_partition_the_team_in_consecutive_groups_of_at_least_k(n, data):
    k = data.draw(st.integers(1, n))
    teams = squads(n, k)
    assert [i for team in teams for i in team] == list(range(n))
    assert len(teams) == n // k
    assert all(len(team) >= k for team in teams)
    assert max(map(len, teams)) - min(map(len, teams)) <= 1


def test_squads_reject_bad_sizes():
    with pytest.raises(ValueError, match="redundancy=5"):
        squads(4, 5)
    with pytest.raises(ValueError, match="redundancy=0"):
        squads(4, 0)


@pytest.mark.parametrize("seed", range(3))
def test_redundancy_one_is_the_papers_planner(seed):
    grid, starts, goals, area, covs, sensed = random_team_case(seed, n=4)
    kw = dict(starts=starts, goals=goals, area_cells=area, covariances=covs, sensed=sensed,
              alpha=2.0)
    paper = plan_team(grid, **kw)
    same = plan_redundant(grid, redundancy=1, **kw)
    for a, b in zip(paper.robots, same.robots, strict=True):
        np.testing.assert_array_equal(a.cells, b.cells)
        assert a.q == b.q


@pytest.mark.parametrize(("seed", "k"), [(0, 2), (1, 2), (2, 3), (3, 2)])
def test_every_leader_cell_is_sensed_by_its_whole_squad(seed, k):
    n = 5
    grid, starts, goals, area, covs, sensed = random_team_case(seed, n=n)
    kw = dict(starts=starts, goals=goals, area_cells=area, covariances=covs, sensed=sensed,
              alpha=2.0)
    plan = plan_team(grid, redundancy=k, **kw)  # the hook
    teams = squads(n, k)
    leaders = [t[0] for t in teams]
    # the leaders plan exactly as the paper's planner would plan a team of the leaders
    alone = plan_team(grid, starts=starts[leaders], goals=goals[leaders], area_cells=area,
                      covariances=[covs[i] for i in leaders],
                      sensed=[sensed[i] for i in leaders], alpha=2.0)
    for lead, ref in zip((plan.robots[i] for i in leaders), alone.robots, strict=True):
        np.testing.assert_array_equal(lead.cells, ref.cells)
    for team in teams:
        lead = plan.robots[team[0]]
        for member in team[1:]:
            rp = plan.robots[member]
            assert set(lead.cells.tolist()) <= set(rp.cells.tolist())
            assert rp.start == starts[member]
            assert rp.goal == goals[member]
            assert rp.cells[0] == starts[member]
            assert rp.cells[-1] == goals[member]
            assert rp.q == lead.q
            assert math.isnan(rp.gain)
            assert rp.cost == pytest.approx(path_cost(grid.graph, rp.cells))
            # consecutive cells are neighbours: a drivable path
            for u, v in zip(rp.cells[:-1], rp.cells[1:], strict=False):
                assert grid.graph.has_edge(int(u), int(v))
            # and no longer than needed: shortest legs to and from the leader's path
            legs = (shortest_path(grid.graph, int(starts[member]), int(lead.cells[0])).cost
                    + lead.cost
                    + shortest_path(grid.graph, int(lead.cells[-1]), int(goals[member])).cost)
            assert rp.cost == pytest.approx(legs)


def test_redundancy_refuses_a_budget():
    grid, starts, goals, area, covs, sensed = random_team_case(0, n=4)
    with pytest.raises(ValueError, match="budget"):
        plan_team(grid, starts=starts, goals=goals, area_cells=area, covariances=covs,
                  sensed=sensed, alpha=2.0, budget=100.0, redundancy=2)
