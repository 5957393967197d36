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
from rmipp.sim.physics.team_drive import Track, drive_fused, fused_applies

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
    the TRUE position to the commanded polyline, sampled at every control tick; localisation
    error is the distance between true and estimated positions.
    """

    status: Literal["arrived", "stuck", "timeout"]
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
    fused: bool = True,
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

    Returns one :class:`DriveReport` per robot (status "arrived", "stuck" or "timeout";
    ``time`` is the drive's duration for that robot).

    With ``fused`` (the default) a kinematic team runs in the fused driver of
    :mod:`rmipp.sim.physics.team_drive` when it applies (:func:`fused_applies`): the same
    numbers bit for bit, several times faster; the robot and estimator objects then receive
    their states when the drive ends rather than at every tick (callbacks get the poses as
    arguments). ``fused=False`` always runs the per-robot reference loop.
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
    controllers = []
    polys = []
    for path in paths:
        ctrl = PurePursuit(prm)
        ctrl.reset(path)
        controllers.append(ctrl)
        polys.append(ctrl.path)
    tracks = [Track() for _ in range(n)]
    max_ticks = math.floor(max_time / period + 1e-9)
    run = drive_fused if fused and fused_applies(world, robots, estimators) else _drive_per_robot
    run(
        world,
        robots,
        estimators,
        controllers,
        tracks,
        substeps=substeps,
        max_ticks=max_ticks,
        tick_n=tick_n,
        record_n=record_n,
        on_waypoint=on_waypoint,
        on_tick=on_tick,
    )

    reports = []
    for tr, poly in zip(tracks, polys, strict=True):
        ticks = max(tr.ticks, 1)
        xy = np.array(tr.positions, dtype=float).reshape(-1, 2)
        true_traj = np.array(tr.true, dtype=float).reshape(-1, 3)
        est_traj = np.array(tr.est, dtype=float).reshape(-1, 3)
        xte = np.concatenate(
            [np.zeros(0)]
            + [polyline_distance(xy[k : k + 4096], poly) for k in range(0, len(xy), 4096)]
        )
        distance = float(np.sum(np.hypot(*np.diff(xy, axis=0).T))) if len(xy) > 1 else 0.0
        reports.append(
            DriveReport(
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
                final_pose=true_traj[-1].copy() if tr.true else np.full(3, np.nan),
                final_est_pose=est_traj[-1].copy() if tr.est else np.full(3, np.nan),
            )
        )
    return reports


def _drive_per_robot(
    world: Stepper,
    robots: Sequence[Robot],
    estimators: Sequence[PoseEstimator],
    controllers: Sequence[PurePursuit],
    tracks: Sequence[Track],
    *,
    substeps: int,
    max_ticks: int,
    tick_n: int,
    record_n: int,
    on_waypoint: Callable[[int, int, NDArray[np.float64], NDArray[np.float64], float], None]
    | None,
    on_tick: Callable[[float, NDArray[np.float64], NDArray[np.float64]], None] | None,
) -> None:
    """The tick loop of :func:`drive`, one robot after the other through their methods (any
    backend; the reference the fused driver is checked against). Fills ``tracks``."""
    n = len(robots)
    t0 = world.time
    hypot = math.hypot
    driving = list(range(n))  # robots still driving, in index order
    team = list(zip(robots, estimators, controllers, tracks, strict=True))
    tick = 0
    while True:
        t_world = world.time
        t = t_world - t0
        record = tick % record_n == 0
        timeout = tick >= max_ticks
        finished = []
        for i in driving:
            robot, est, ctrl, tr = team[i]
            true = robot.pose_values()
            est.predict_values(*robot.read_odometry_values())
            if est.fix_rate > 0.0:
                est.maybe_fix(true, t_world)
            pose = est.pose_values()
            # statistics at every control tick (cross-track error computed at the end)
            tx, ty = true[0], true[1]
            tr.positions += (tx, ty)
            tr.loc_last = hypot(tx - pose[0], ty - pose[1])
            tr.loc_sum += tr.loc_last
            tr.ticks += 1
            if timeout:
                tr.status, tr.end_time = "timeout", t
                robot.command(0.0, 0.0)
            else:
                v, omega = ctrl.update_values(pose[0], pose[1], pose[2], t)
                for wp in ctrl.newly_passed:
                    tr.passed.append(wp)
                    if on_waypoint is not None:
                        on_waypoint(i, wp, np.array(true), np.array(pose), t)
                if ctrl.status != "driving":
                    tr.status, tr.end_time = ctrl.status, t
                    robot.command(0.0, 0.0)
                else:
                    robot.command(v, omega)
            if tr.status != "driving":
                finished.append(i)
                record_this = True
            else:
                record_this = record
            if record_this:
                tr.times.append(t)
                tr.true += true
                tr.est += pose
        if on_tick is not None and tick % tick_n == 0:
            on_tick(
                t,
                np.array([r.pose_values() for r in robots], dtype=float).reshape(n, 3),
                np.array([e.pose_values() for e in estimators], dtype=float).reshape(n, 3),
            )
        if finished:
            driving = [i for i in driving if i not in finished]
        if not driving:
            break
        world.step(substeps)
        tick += 1
