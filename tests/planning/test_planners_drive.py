"""The planners' paths driven: the meeting cell is reached within the time the plan budgeted.

The planners time their paths with :class:`rmipp.planning.planners.TravelTime`, a model; here
the kinematic robots of the mission (pure pursuit on an EKF estimate, odometry noise at the
mission's default, position fixes at 1 Hz) drive each planner's paths and must arrive at the
goal before the time limit. A mission with each planner completes without a time-out, and
the same seed gives the same record.
"""

from __future__ import annotations

import numpy as np
import pytest

from rmipp.planning.gp import se_kernel_from_sqdist, squared_distances
from rmipp.planning.grid import Grid
from rmipp.planning.planners import PLANNERS, AreaRequest, TravelTime, plan_area
from rmipp.scenarios import resolve
from rmipp.sim.mission.loop import run_mission
from rmipp.sim.mission.scenario import ScenarioError, load_scenario, with_overrides
from rmipp.sim.physics.control import ControllerParams, drive
from rmipp.sim.physics.localization import PoseEstimator
from rmipp.sim.physics.robot import DriveParams, KinematicWorld, OdometryNoise, make_robot

ALPHA = (0.02, 0.005, 0.02, 0.005)
SPEED = 0.5


def drive_paths(grid: Grid, paths, seed: int, max_time: float):
    world = KinematicWorld(time_step=1 / 240)
    seqs = np.random.SeedSequence(seed).spawn(2 * len(paths))
    robots, estimators = [], []
    for i, path in enumerate(paths):
        x, y = grid.centres[path[0]]
        pose = np.array([x, y, 0.0])
        robots.append(make_robot("kinematic", world, pose, params=DriveParams(max_speed=SPEED),
                                 odometry_noise=OdometryNoise(*ALPHA),
                                 rng=np.random.default_rng(seqs[2 * i])))
        estimators.append(PoseEstimator(
            pose, 1e-4, odometry_noise=OdometryNoise(*(a + 1e-4 for a in ALPHA),
                                                     wheel_slip=0.01),
            fix_rate=1.0, fix_std=0.2, rng=np.random.default_rng(seqs[2 * i + 1])))
    # TravelTime models driving, not waiting for teammates: the robots' collision avoidance
    # (ORCA, docs/navigation.md) is off here, so the time limit tests the model alone
    params = ControllerParams(lookahead=0.6, max_speed=SPEED, max_turn_rate=1.5,
                              arrival_tolerance=0.25, avoidance=False)
    return drive(world, robots, estimators, [grid.centres[p] for p in paths], params=params,
                 control_rate=20.0, max_time=max_time)


@pytest.mark.parametrize("name", ["budgeted", "lawnmower", "random"])
@pytest.mark.parametrize("limit", [60.0, 150.0])
def test_paths_arrive_within_the_time_limit(name, limit):
    blocked = np.zeros((14, 18), dtype=bool)
    blocked[5:9, 4:6] = True
    grid = Grid(18, 14, 1.0, blocked=blocked)
    cov = se_kernel_from_sqdist(squared_distances(grid.centres), 1.0, 2.5)
    cov[np.diag_indices_from(cov)] += 0.05**2
    starts = grid.index(np.array([1, 6, 12]), np.zeros(3, dtype=int))
    goals = grid.index(np.array([6, 7, 8]), np.full(3, 8))
    req = AreaRequest(grid, starts, goals, grid.areas(2)[0], covariances=[cov] * 3,
                      time_limit=limit, travel=TravelTime(SPEED, turn_rate=1.5), seed=3)
    plan = plan_area(name, req)
    reports = drive_paths(grid, plan.paths, seed=11, max_time=limit)
    for rp, report in zip(plan.robots, reports, strict=True):
        assert report.status == "arrived"
        assert report.time <= limit
        assert req.seconds(rp.cells) <= limit
    assert max(req.seconds(rp.cells) for rp in plan.robots) > 0.5 * limit  # time was used


@pytest.fixture(scope="module")
def quickstart():
    return with_overrides(load_scenario(resolve("quickstart")),
                          {"motion.backend": "kinematic", "motion.max_area_time": 120.0})


@pytest.mark.parametrize("name", list(PLANNERS))
def test_missions_with_every_planner(quickstart, name):
    sc = with_overrides(quickstart, {"planning.planner": name})
    first = run_mission(sc, seed=2)
    assert all(r.stuck == 0 for r in first.robots)  # no robot timed out or got stuck
    assert first.numbers() == run_mission(sc, seed=2).numbers()


def test_mission_budget_spent_by_the_budgeted_planner(quickstart):
    paper = run_mission(quickstart, seed=2)
    budgeted = run_mission(with_overrides(quickstart, {"planning.planner": "budgeted"}), seed=2)
    assert (sum(r.path_length for r in budgeted.robots)
            > 1.5 * sum(r.path_length for r in paper.robots))
    assert (sum(r.measurements for r in budgeted.robots)
            > sum(r.measurements for r in paper.robots))


def test_unknown_planner_in_a_scenario(quickstart):
    """The schema offers exactly the registered planners (it lists them by hand, so that it
    imports without numpy)."""
    names = ", ".join(repr(name) for name in PLANNERS)
    with pytest.raises(ScenarioError, match=rf"planning\.planner.*one of {names}"):
        with_overrides(quickstart, {"planning.planner": "tsp"})
