"""The online stages of a mission (sim.mission.stages) on their own.

Oracles: the SE kernel of planning.gp evaluated directly, a brute-force nearest free cell, the
field evaluated at the true positions, and a mission run end to end with the same seed.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from rmipp.planning.gp import Hyperparameters, se_kernel
from rmipp.sim.mission import fork
from rmipp.sim.mission.loop import prepare_mission, run_mission
from rmipp.sim.mission.observer import NullObserver
from rmipp.sim.mission.report import Reporter
from rmipp.sim.mission.scenario import load_scenario, with_overrides
from rmipp.sim.mission.stages import (
    drive_area,
    fit_team,
    gain_model,
    goal_cells,
    plan_area,
    prior_covariance,
    sense,
    start_cells,
)

ROOT = Path(__file__).resolve().parents[3]


@pytest.fixture(scope="module")
def quickstart():
    return with_overrides(load_scenario(ROOT / "scenarios" / "quickstart.toml"),
                          {"motion.backend": "kinematic"})


@pytest.fixture
def mission(quickstart):
    offline, state = prepare_mission(quickstart, 4)
    yield offline, state
    state.close()


def test_the_prior_covariance_is_the_se_kernel_plus_noise_and_is_shared(mission):
    offline, _ = mission
    grid = offline.world.grid
    hyper = Hyperparameters(1.3, 2.5, 0.2)
    memo: dict = {}
    cov = prior_covariance(offline.world.cell_sqdist, hyper, memo)
    expected = se_kernel(grid.centres, None, 1.3, 2.5) + 0.04 * np.eye(grid.n_cells)
    np.testing.assert_allclose(cov, expected, rtol=1e-12, atol=1e-12)
    assert prior_covariance(offline.world.cell_sqdist, hyper, memo) is cov
    other = prior_covariance(offline.world.cell_sqdist, hyper.replace(length=2.0), memo)
    assert other is not cov
    model = gain_model(offline, _robots_with(offline, mission[1], [hyper, hyper, hyper]))
    assert model.gains is None
    assert model.covariances[0] is model.covariances[1]  # robots that agree share one


def _robots_with(offline, state, hypers):
    robots = state.robots[: len(hypers)]
    for robot, hyper in zip(robots, hypers, strict=True):
        robot.hyper = hyper
    return robots


def test_robots_plan_from_the_nearest_free_cell(mission):
    offline, _ = mission
    world, grid = offline.world, offline.world.grid
    blocked = np.flatnonzero(grid.blocked.reshape(-1))
    assert blocked.size
    poses = np.zeros((3, 3))
    poses[0, :2] = grid.centres[blocked[0]]
    poses[1, :2] = grid.centres[world.free[5]]
    poses[2, :2] = [-3.0, 1e6]  # outside the world: clipped into it first
    got = start_cells(world, poses)
    for k in range(3):
        inside = np.clip(poses[k, :2], world.lo, world.hi - 1e-9)
        cell = int(grid.index_of(inside))
        if grid.free[cell]:
            assert got[k] == cell
        else:  # brute force over the free cells
            d = [np.sum((grid.centres[c] - grid.centres[cell]) ** 2) for c in world.free]
            assert got[k] == world.free[int(np.argmin(d))]
    assert got[1] == world.free[5]


def test_the_last_area_ends_at_the_final_goals(mission):
    offline, state = mission
    last = len(offline.world.areas) - 1
    starts = start_cells(offline.world, state.est_poses)
    goals = goal_cells(offline, state, last, starts)
    expected = offline.world.grid.index_of(np.asarray(offline.scenario.team.goal_positions))
    assert goals.tolist() == expected.tolist()
    first = goal_cells(offline, state, 0, starts)
    placement = offline.world.meeting(0).chosen_score
    assert sorted(first.tolist()) == sorted(placement.placements[placement.best].tolist())


def test_one_area_by_hand_equals_the_mission(quickstart, mission):
    """plan, drive, sense and fit of the first area, called one by one, leave the state the
    mission has before its first meeting (the fork's saved state)."""
    offline, state = mission
    report = Reporter(NullObserver())
    paths = plan_area(offline, state, 0, report)
    reports, readings = drive_area(offline, state, 0, paths, report)
    sense(offline, state, 0, reports, readings, report)
    fit_team(offline, state)
    noise = offline.scenario.field.noise
    for robot, batch in zip(state.robots, readings, strict=True):
        true_xy = np.array([r[0] for r in batch])
        est_xy = np.array([r[1] for r in batch])
        assert np.array_equal(robot.positions[-1], est_xy)  # stored where it believes it was
        if not robot.attacked:  # measured where it was: the field there plus sensor noise
            error = robot.values[-1] - offline.field.value(true_xy)
            assert np.all(np.abs(error) < 6 * noise)
    fork.clear()
    run_mission(quickstart, seed=4, rule="wmsr")
    saved = fork.saved()
    fork.clear()
    assert saved is not None
    assert state.t == saved.state.t
    assert np.array_equal(state.poses, saved.state.poses)
    for mine, theirs in zip(state.robots, saved.state.robots, strict=True):
        assert mine.hyper == theirs.hyper
        assert all(np.array_equal(a, b) for a, b in zip(mine.values, theirs.values, strict=True))
