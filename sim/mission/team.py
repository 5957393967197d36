"""The team at its starts: pilot readings, prior, drives, pose estimators, sensors, injections.

Every robot starts with the shared pilot readings and the prior hyperparameters (paper Fig. 6b:
the initial knowledge), a drive of the scenario's backend with its odometry noise (Thrun et al.
2005, ch. 5), a pose estimator, a sensor and, when compromised, a false-data injection
m + epsilon, epsilon ~ U(a, b) (paper III-A), or the colluders' smooth bias of ``[attack] shape
= "smooth"`` (:mod:`rmipp.sim.mission.attacks`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from rmipp.planning.gp import Hyperparameters
from rmipp.planning.grid import Grid
from rmipp.sim.mission.attacks import attack_injections
from rmipp.sim.mission.scenario import Scenario
from rmipp.sim.mission.state import RobotState, Streams
from rmipp.sim.physics.control import ControllerParams, Robot
from rmipp.sim.physics.field import Injection, ScalarField, Sensor
from rmipp.sim.physics.localization import PoseEstimator
from rmipp.sim.physics.robot import DriveParams, OdometryNoise, make_robot
from rmipp.sim.physics.world import World

__all__ = [
    "INITIAL_POSE_VARIANCE",
    "ODOMETRY_FLOOR",
    "SLIP_FLOOR",
    "Team",
    "build_team",
    "controller_params",
]

#: Floor of the localisation filter's odometry noise model (alpha_i, rad^2/rad or m^2/m) and
#: of its wheel slip (relative, per metre): the physics wheels slip about 1 % at zero noise.
ODOMETRY_FLOOR = 1e-4
SLIP_FLOOR = 0.01
#: Variance of the initial pose estimate (m^2 and rad^2): starts are known.
INITIAL_POSE_VARIANCE = 1e-4


@dataclass
class Team:
    """The robots of a mission: knowledge, drives, pose estimators, sensors, injections."""

    robots: list[RobotState]
    sensors: list[Sensor]
    injections: dict[int, Injection]
    drivers: list[Robot]
    estimators: list[PoseEstimator]
    poses: NDArray[np.float64]
    est_poses: NDArray[np.float64]


def controller_params(scenario: Scenario) -> ControllerParams:
    """The team's pure-pursuit settings (Coulter 1992), acceptance rule, recovery and
    collision avoidance from ``[motion]``, ``team.speed`` and the cell size."""
    mo, cell = scenario.motion, scenario.world.cell_size
    return ControllerParams(
        lookahead=mo.lookahead,
        max_speed=scenario.team.speed,
        max_turn_rate=mo.max_turn_rate,
        arrival_tolerance=mo.arrival_tolerance,
        # a waypoint is accepted within the cell's inscribed disc at most, a robot that cannot
        # reach its goal parks in a neighbouring cell at most (docs/navigation.md)
        acceptance_sigmas=mo.acceptance_sigmas,
        acceptance_cap=max(0.45 * cell, mo.arrival_tolerance),
        max_recoveries=mo.max_recoveries,
        park_reach=1.5 * cell,
        avoidance=mo.avoidance,
    )


def build_team(
    scenario: Scenario,
    names: Sequence[str],
    attacked: Sequence[bool],
    truth: ScalarField,
    grid: Grid,
    world: World,
    streams: Streams,
) -> Team:
    """Every robot at its start with the shared pilot readings and the prior hyperparameters.

    The pilot readings (``[knowledge] pilot_measurements``, drawn from the ``knowledge`` stream)
    are what every robot knows before its first own reading (paper Fig. 6b). Per robot the
    ``robots`` stream is split into motion (odometry noise), localisation fixes, sensor noise
    and injection (paper III-A: m + epsilon, epsilon ~ U(a, b)).
    """
    sc, n = scenario, len(names)
    free = grid.free_indices
    rng = np.random.default_rng(streams.root("knowledge"))
    k = min(sc.knowledge.pilot_measurements, len(free))
    cells = rng.choice(free, size=k, replace=False) if k else np.zeros(0, np.intp)
    pilot_x = grid.centres[cells]
    pilot_sensor = Sensor(truth, sc.field.noise, rng)
    pilot_y = pilot_sensor.measure(pilot_x) if k else np.zeros(0)
    prior = Hyperparameters(
        sc.knowledge.prior_signal, sc.knowledge.prior_length, sc.knowledge.prior_noise
    )
    robots = [
        RobotState(name, att, prior, [pilot_x.copy()], [pilot_y.copy()])
        for name, att in zip(names, attacked, strict=True)
    ]
    robot_seqs = [seq.spawn(4) for seq in streams.root("robots").spawn(n)]
    motion_rngs, fix_rngs, sensor_rngs, attack_rngs = (
        [np.random.default_rng(seqs[k]) for seqs in robot_seqs] for k in range(4)
    )
    sensors = [Sensor(truth, sc.field.noise, r) for r in sensor_rngs]
    # paper III-A (or the colluders' smooth bias, [attack] shape; sim.mission.attacks)
    injections = attack_injections(sc, attacked, attack_rngs, streams.seed)
    starts = np.asarray(sc.team.start_positions, dtype=float)
    poses = np.column_stack([starts, np.zeros(n)])
    mo = sc.motion
    noise = OdometryNoise(*mo.odometry_alpha, wheel_slip=mo.wheel_slip, scale=mo.noise_scale)
    # The filter's model of the odometry error: the configured noise plus a floor, so that
    # position fixes are never ignored (the physics wheels slip about 1 % even at zero noise).
    believed = OdometryNoise(
        *(a * mo.noise_scale + ODOMETRY_FLOOR for a in mo.odometry_alpha),
        wheel_slip=math.hypot(mo.wheel_slip * math.sqrt(mo.noise_scale), SLIP_FLOOR),
    )
    params = DriveParams(max_speed=sc.team.speed)
    drivers: list[Robot] = [
        make_robot(
            mo.backend, world, poses[i], params=params, odometry_noise=noise, rng=motion_rngs[i]
        )
        for i in range(n)
    ]
    estimators = [
        PoseEstimator(
            poses[i], INITIAL_POSE_VARIANCE, odometry_noise=believed,
            fix_rate=sc.localization.fix_rate, fix_std=sc.localization.fix_std,
            rng=fix_rngs[i], kind=sc.localization.kind,
        )
        for i in range(n)
    ]
    return Team(robots, sensors, injections, drivers, estimators, poses, poses.copy())
