"""Waypoint following: the team driver used by the mission (the controller is in
:mod:`rmipp.sim.physics.pursuit`, re-exported here).

:class:`PurePursuit` implements Coulter 1992 (CMU-RI-TR-92-01): steer along the arc through
a goal point one look-ahead distance further along the path, curvature ``2 y / L^2`` with
(x, y) the goal point in the robot frame and L its distance. It drives on the pose ESTIMATE,
stops and turns at sharp corners, slows before them and at the end, reports each waypoint
as it is passed and declares itself stuck when it makes no progress for a while.

:func:`drive` steps a team of robots (either backend) with their estimators until every robot
has arrived, got stuck, or time runs out, calling back at waypoints and at a decimated rate.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Literal, Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rmipp.sim.physics.localization import PoseEstimator
from rmipp.sim.physics.pursuit import (
    PROJECTION_WINDOW,
    ControllerParams,
    PurePursuit,
    PursuitParams,
    polyline_distance,
)
from rmipp.sim.physics.robot import KinematicRobot, PhysicsRobot
from rmipp.sim.physics.team_drive import Replanner, TeamDrive, Track

__all__ = [
    "PROJECTION_WINDOW",
    "ControllerParams",
    "DriveReport",
    "PurePursuit",
    "PursuitParams",
    "Stepper",
    "drive",
    "polyline_distance",
]

# ---------------------------------------------------------------------- team driver
class Stepper(Protocol):
    """What :func:`drive` needs from a world: World or KinematicWorld."""

    @property
    def time(self) -> float: ...

    time_step: float

    def step(self, n: int = 1) -> None: ...


Robot = PhysicsRobot | KinematicRobot


@dataclass(frozen=True)
class DriveReport:
    """Outcome of one robot's drive along its path.

    ``times`` (s since the start of the drive), ``true_trajectory`` (m, 3) and
    ``est_trajectory`` (m, 3) are sampled every ``record_every`` seconds (every control tick
    by default) plus the final tick; ``final_pose`` and ``final_est_pose`` are the true and
    estimated poses when the robot finished. Cross-track error is the distance of
    the TRUE position to the commanded polyline (after a recovery, the replanned one), sampled
    at every control tick; localisation error is the distance between true and estimated
    positions. ``waypoints_skipped`` are the waypoints the robot gave up after its recoveries
    (no reading is taken there); ``recoveries`` counts the recoveries it started;
    ``robot_contacts`` the contacts with other robots it began (physics: PyBullet's contact
    points between robot bodies after each tick; kinematic: its footprint disc began to
    overlap another's).
    """

    status: Literal["arrived", "parked", "stuck", "timeout"]
    time: float
    times: NDArray[np.float64]
    true_trajectory: NDArray[np.float64]
    est_trajectory: NDArray[np.float64]
    cross_track_mean: float
    cross_track_max: float
    localization_error_mean: float
    localization_error_final: float
    distance: float
    waypoints_passed: tuple[int, ...] = field(default=())
    waypoints_skipped: tuple[int, ...] = field(default=())
    recoveries: int = 0
    robot_contacts: int = 0
    final_pose: NDArray[np.float64] = field(default_factory=lambda: np.zeros(3))
    final_est_pose: NDArray[np.float64] = field(default_factory=lambda: np.zeros(3))

    @property
    def localization_mean(self) -> float:
        """Alias of ``localization_error_mean``."""
        return self.localization_error_mean


def drive(
    world: Stepper,
    robots: Sequence[Robot],
    estimators: Sequence[PoseEstimator],
    paths: Sequence[ArrayLike],
    *,
    params: PursuitParams | None = None,
    control_rate: float = 20.0,
    max_time: float = 600.0,
    on_waypoint: Callable[[int, int, NDArray[np.float64], NDArray[np.float64], float], None]
    | None = None,
    on_tick: Callable[[float, NDArray[np.float64], NDArray[np.float64]], None] | None = None,
    tick_every: float | None = None,
    record_every: float | None = None,
    replan: Replanner | None = None,
) -> list[DriveReport]:
    """Drive every robot along its path until all arrived or got stuck, or ``max_time``.

    Each control tick (period ``1 / control_rate``, a whole number of world steps), for
    every robot still driving: read odometry, predict the estimator, take a position fix if
    one is due, run pure pursuit on the ESTIMATE, call ``on_waypoint(robot, waypoint,
    true_pose, est_pose, t)`` for each waypoint passed, send the command; then the world is
    stepped. Finished robots are commanded to stop. ``on_tick(t, true_poses (n, 3),
    est_poses (n, 3))`` is called at the first tick and then every ``tick_every`` seconds
    (every control tick when None); trajectories are recorded every ``record_every``
    seconds likewise. In callbacks and reports ``t`` is the time since the start of this
    drive (position fixes are scheduled on the world's clock).

    Returns one :class:`DriveReport` per robot (status "arrived", "parked", "stuck" or "timeout";
    ``time`` is the drive's duration for that robot).

    A robot that makes no progress recovers (stop for a fix, back off, replan from its
    estimate: :func:`rmipp.sim.physics.kernel.pursue`); ``replan(robot, estimate, waypoint)``
    gives the detour's points, e.g. a shortest path over the grid's motion graph (default:
    straight to the waypoint).

    The loop is :class:`~rmipp.sim.physics.team_drive.TeamDrive` on the compiled kernel of
    :mod:`rmipp.sim.physics.kernel` for either backend (n = 1 included). The robot and
    estimator objects receive their states when the drive ends (also on an exception); the
    callbacks get the poses as arguments and run when the kernel returns to Python, in tick
    order (for a kinematic team at least every 2048 ticks and at every position fix; for
    the physics backend after every tick). An exception in a callback ends the drive with the
    robots where the kernel had brought them.
    """
    n = len(robots)
    if len(estimators) != n or len(paths) != n:
        raise ValueError(
            f"robots, estimators and paths must have the same length, got {n}, "
            f"{len(estimators)}, {len(paths)}"
        )
    if not (math.isfinite(control_rate) and control_rate > 0):
        raise ValueError(f"control_rate must be a finite number > 0 (Hz), got {control_rate!r}")
    if not (math.isfinite(max_time) and max_time >= 0):
        raise ValueError(f"max_time must be a finite number >= 0 (s), got {max_time!r}")
    for name, value in (("tick_every", tick_every), ("record_every", record_every)):
        if value is not None and not (math.isfinite(value) and value >= 0):
            raise ValueError(f"{name} must be None or a finite number >= 0 (s), got {value!r}")
    ratio = 1.0 / (control_rate * world.time_step)
    substeps = round(ratio)
    if substeps < 1 or abs(ratio - substeps) > 1e-6 * max(ratio, 1.0):
        raise ValueError(
            f"the control period 1/{control_rate} s must be a whole number of world time "
            f"steps ({world.time_step} s)"
        )
    period = substeps * world.time_step
    # decimation in whole ticks (at least 1)
    tick_n = 1 if tick_every is None else max(1, round(tick_every / period))
    record_n = 1 if record_every is None else max(1, round(record_every / period))
    prm = params or PursuitParams()
    prm = PursuitParams(**{**prm.__dict__, "dt": period})
    polys = [np.asarray(path, dtype=float) for path in paths]
    team = TeamDrive(
        world, robots, estimators, polys, prm, substeps=substeps,
        max_ticks=math.floor(max_time / period + 1e-9), tick_n=tick_n, record_n=record_n,
        publish=on_tick is not None, replan=replan,
    )
    team.run(on_waypoint, on_tick)
    return [_report(tr) for tr in team.tracks]


def _report(tr: Track) -> DriveReport:
    """The :class:`DriveReport` of one robot's track of a finished drive."""
    ticks = max(tr.ticks, 1)
    xy, true_traj, est_traj, xte = tr.positions, tr.true, tr.est, tr.cross_track
    distance = float(np.sum(np.hypot(*np.diff(xy, axis=0).T))) if len(xy) > 1 else 0.0
    return DriveReport(
        status=tr.status,  # type: ignore[arg-type]
        time=tr.end_time,
        times=np.asarray(tr.times, dtype=float),
        true_trajectory=true_traj,
        est_trajectory=est_traj,
        cross_track_mean=float(xte.mean()) if xte.size else 0.0,
        cross_track_max=float(xte.max()) if xte.size else 0.0,
        localization_error_mean=tr.loc_sum / ticks,
        localization_error_final=tr.loc_last,
        distance=distance,
        waypoints_passed=tuple(tr.passed),
        waypoints_skipped=tuple(tr.skipped),
        recoveries=tr.recoveries,
        robot_contacts=tr.contacts,
        final_pose=true_traj[-1].copy() if len(true_traj) else np.full(3, np.nan),
        final_est_pose=est_traj[-1].copy() if len(est_traj) else np.full(3, np.nan),
    )
