"""``team.goals = "robust"``: the schema key and the goals a mission resolves."""

from __future__ import annotations

import numpy as np
import pytest

from rmipp import scenarios as shipped
from rmipp.planning.meetings import link_matrix
from rmipp.resilience.probability import probability_rs_robust
from rmipp.sim.mission import setup
from rmipp.sim.mission.goals import resolve_goals
from rmipp.sim.mission.scenario import ScenarioError, load_scenario, parse_scenario
from rmipp.sim.mission.scenario.loading import with_overrides


def _products(sc):
    grid = setup.world_grid(sc)
    with setup.new_world(sc) as world:
        comm, _ = setup.comm_map(sc, grid, world, setup.radio_model(sc))
    return grid, comm


def _pr(sc, grid, comm, positions):
    p = link_matrix(comm.link_probability, np.asarray(positions, dtype=float))
    r, s = sc.robustness
    return probability_rs_robust(p, r, s, method="exact").value


def test_walls_goals_are_distinct_reachable_cells_of_the_last_area_and_robust():
    sc = load_scenario(shipped.path("walls"))
    assert sc.team.robust_goals
    assert sc.team.goal_positions == ()
    grid, comm = _products(sc)
    resolved = resolve_goals(sc, grid, comm)
    goals = grid.index_of(np.asarray(resolved.team.goal_positions))
    starts = grid.index_of(np.asarray(sc.team.start_positions))
    assert len(set(goals.tolist())) == sc.team.n
    assert grid.free[goals].all()
    assert grid.reachable(starts)[goals].all()
    assert set(goals.tolist()) <= set(grid.areas(sc.planning.areas)[-1].tolist())
    chosen = _pr(sc, grid, comm, resolved.team.goal_positions)
    right = with_overrides(sc, {"team.goals": "right"})
    before = _pr(sc, grid, comm, right.team.goal_positions)
    assert before < 1e-6 < 0.9 < chosen  # the walls of the last wing: 6e-12 before
    # the file's scenario is untouched, the run's copy differs in its goals only
    assert sc.team.goal_positions == ()
    assert resolved.team.goals == "robust"
    assert resolved.world == sc.world


def test_fixed_goals_are_left_as_they_are():
    sc = load_scenario(shipped.path("quickstart"))
    assert resolve_goals(sc, None, None) is sc  # nothing is computed for fixed goals


def _data(**team):
    return {"name": "t", "world": {"size": [6.0, 6.0]}, "planning": {"areas": 2, "subareas": 1},
            "team": {"n": 3, **team}}


def test_a_bad_goals_value_is_one_line_naming_the_options():
    with pytest.raises(ScenarioError) as info:
        parse_scenario(_data(goals="robustly"))
    text = "\n".join(info.value.problems)
    assert "team.goals" in text
    assert "'robust'" in text
    assert "'right'" in text


def test_robust_goals_need_n_free_cells_in_the_last_area():
    # a block over x in [3, 5] (with the clearance) leaves the last area, columns 3-5 of the
    # 6 x 6 grid, fewer than 8 free cells
    data = _data(goals="robust", n=8)
    data["world"]["obstacles"] = [{"centre": [4.0, 3.0], "half_extents": [1.0, 3.0],
                                   "height": 1.0}]
    with pytest.raises(ScenarioError) as info:
        parse_scenario(data)
    assert any("'robust' places team.n = 8 robots" in p for p in info.value.problems)
    assert parse_scenario(_data(goals="robust")).team.goal_positions == ()
