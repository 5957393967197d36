"""The online stages of Algorithm 1 within one area: plan, drive, sense, fit.

Each stage reads the run's frozen :class:`~rmipp.sim.mission.state.Offline` record, changes its
:class:`~rmipp.sim.mission.state.MissionState` and reports through a
:class:`~rmipp.sim.mission.report.Reporter`:

1. :func:`plan_area` (Algorithm 1, lines 13-16): each robot in turn picks the cell of highest
   mutual information in the area given its own readings and the paths of the robots before it
   (Krause et al. 2008), and plans the Dijkstra path start -> q -> meeting cell (paper III-D);
2. :func:`drive_area` (line 17): the robots drive their paths in the simulated world (pure
   pursuit on the pose estimate, Coulter 1992), passing every planned cell;
3. :func:`sense` (line 17): every reading's value comes from the true position, the reading is
   tagged with the estimated position, and a compromised robot's readings carry the false-data
   injection m + epsilon, epsilon ~ U(a, b) (paper III-A);
4. :func:`fit_team` (line 11, at the next meeting): every robot fits its GP hyperparameters to
   its own readings by maximum likelihood (Rasmussen & Williams 2006, section 5.4.1),
   warm-started from its current estimate.

The meeting that follows is :func:`rmipp.sim.mission.meeting.meet`; the faults of ``[faults]``
hook in before and after the drive (:class:`~rmipp.sim.mission.faults.MissionFaults`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from rmipp.planning.gp import Hyperparameters, fit_hyperparameters, se_kernel_from_sqdist
from rmipp.planning.local_information import LocalGains
from rmipp.planning.meetings import assign_goals
from rmipp.planning.planners import AreaRequest, TravelTime
from rmipp.planning.planners import plan_area as plan_with
from rmipp.sim.mission.report import Reporter
from rmipp.sim.mission.state import (
    STREAMS,
    MissionState,
    Offline,
    Reading,
    RobotState,
    WorldProducts,
)
from rmipp.sim.mission.venue import meeting_cells
from rmipp.sim.physics.control import DriveReport, drive
from rmipp.sim.physics.replan import GridReplanner

__all__ = [
    "GainModel",
    "drive_area",
    "fit_team",
    "gain_model",
    "goal_cells",
    "plan_area",
    "prior_covariance",
    "send_maps",
    "sense",
    "start_cells",
]

Path = NDArray[np.intp]


# ------------------------------------------------------------------ plan, lines 13-16
def prior_covariance(
    sqdist: NDArray[np.float64],
    hyper: Hyperparameters,
    memo: dict[tuple[float, float, float], NDArray[np.float64]],
) -> NDArray[np.float64]:
    """Prior covariance over all cells under ``hyper`` (SE kernel, paper eq. 3) plus the noise.

    Built from the grid's squared distances ``sqdist`` and memoised in ``memo`` per
    hyperparameters (robots that agree on them share one matrix; the planner does not modify it).
    """
    key = (hyper.signal, hyper.length, hyper.noise)
    cov = memo.get(key)
    if cov is None:
        cov = se_kernel_from_sqdist(sqdist, hyper.signal, hyper.length)
        cov[np.diag_indices_from(cov)] += hyper.noise**2
        memo[key] = cov
    return cov


@dataclass(frozen=True)
class GainModel:
    """The planner's view of every robot's prior: exactly one of the two is set."""

    covariances: list[NDArray[np.float64]] | None = None
    gains: list[LocalGains] | None = None


def gain_model(off: Offline, robots: list[RobotState]) -> GainModel:
    """Every robot's prior for the planner: N x N covariances (exact gains) or local gain
    functions (``planning.gain_approximation``, Krause et al. 2008 section 5.2)."""
    world = off.world
    if world.cell_sqdist is not None:
        memo: dict[tuple[float, float, float], NDArray[np.float64]] = {}
        return GainModel(covariances=[prior_covariance(world.cell_sqdist, r.hyper, memo)
                                      for r in robots])
    radius = off.scenario.planning.gain_radius
    return GainModel(gains=[LocalGains(world.grid.centres, r.hyper.signal, r.hyper.length,
                                       r.hyper.noise, radius=radius) for r in robots])


def start_cells(world: WorldProducts, est_poses: NDArray[np.float64]) -> Path:
    """The free cell every robot plans from: where it believes it is, or the nearest free one."""
    grid, free = world.grid, world.free
    cells = grid.index_of(np.clip(est_poses[:, :2], world.lo, world.hi - 1e-9))
    out = []
    for cell in cells:
        if grid.free[cell]:
            out.append(int(cell))
            continue
        d = ((grid.centres[free] - grid.centres[cell]) ** 2).sum(1)
        out.append(int(free[int(np.argmin(d))]))
    return np.array(out)


def goal_cells(off: Offline, st: MissionState, area: int, starts: Path) -> Path:
    """Goal cell of every robot for ``area``: its meeting placement or its final goal."""
    grid = off.world.grid
    choice = off.world.meeting(area)
    if choice is None:
        team = off.scenario.team
        targets = grid.index_of(np.asarray(team.goal_positions, dtype=float))
        # chosen goals (team.goals = "robust") are a placement: the nearest cell for each
        return assign_goals(grid, starts, targets) if team.robust_goals else targets
    pl = off.scenario.planning
    _, cells = meeting_cells(choice, off.random_subareas[area], meeting=pl.meeting,
                             placement=pl.placement, rng=st.placement_rng)
    return assign_goals(grid, starts, cells)


def sensed_cells(world: WorldProducts, robot: RobotState) -> Path:
    """The cells of every reading a robot holds (where it believes it took them)."""
    x, _ = robot.data()
    inside = np.clip(x, world.lo + 1e-9, world.hi - 1e-9)
    return np.unique(world.grid.index_of(inside))


def plan_area(off: Offline, st: MissionState, area: int, report: Reporter) -> list[Path]:
    """Algorithm 1, lines 13-16: each robot in turn picks q of highest MI and plans its path.

    Robot k plans start -> q -> goal given its own readings and the paths of robots 0..k-1
    (line 16, "shares planning information"); paper III-D. Robots plan from where they believe
    they are.
    """
    world = off.world
    with st.timer("planning"):
        starts = start_cells(world, st.est_poses)
        goals = goal_cells(off, st, area, starts)
        model = gain_model(off, st.robots)
        sc = off.scenario
        request = AreaRequest(
            world.grid,
            starts=starts,
            goals=goals,
            area_cells=world.areas[area],
            covariances=model.covariances,
            gains=model.gains,
            sensed=[sensed_cells(world, r) for r in st.robots],
            alpha=sc.planning.alpha,
            budget=off.budget,
            time_limit=sc.motion.max_area_time,  # the time to the meeting
            travel=TravelTime(sc.team.speed, sc.motion.max_turn_rate),
            # the planner's stream: grandchild (len(STREAMS), area) of SeedSequence(seed)
            seed=np.random.SeedSequence(off.seed, spawn_key=(len(STREAMS), area)),
            redundancy=sc.planning.redundancy,  # beyond the paper: k robots per region
        )
        team = plan_with(sc.planning.planner, request)  # [planning] planner
    if st.fusion is not None:  # beyond the paper: the announced plans bind the readings
        st.fusion.on_plan(area, team.paths)
    centres = world.grid.centres
    for k, rp in enumerate(team.robots):
        if report.listening:
            q = centres[rp.q] if rp.q is not None else centres[rp.goal]
            report.observer.on_plan(t=st.t, area=area, robot=k, path=centres[rp.cells], q=q,
                                    gain=float(rp.gain))
        if rp.flags:
            report.event(f"{off.names[k]} plan: {', '.join(map(str, rp.flags))}", "WARN",
                         t=st.t)
    return list(team.paths)


# ------------------------------------------------------------------ drive and sense, line 17
def drive_area(
    off: Offline, st: MissionState, area: int, paths: list[Path], report: Reporter
) -> tuple[list[DriveReport], list[list[Reading]]]:
    """Algorithm 1, line 17: drive the agreed plan, passing every planned cell.

    Returns every robot's drive report and the readings it took (true and estimated position,
    time), the faults' hooks applied before and after the drive.
    """
    sc = off.scenario
    paths, stuck = st.faults.before_drive(area, st.t, paths, st.poses, st.est_poses,
                                          report.warner(st.t))  # failed or stuck robots stay
    for k in stuck:
        st.robots[k].stuck += 1
    readings: list[list[Reading]] = [[] for _ in range(off.n)]
    start = st.t

    def on_waypoint(robot: int, waypoint: int, true_pose: NDArray[np.float64],
                    est_pose: NDArray[np.float64], t: float) -> None:
        pose, estimate = np.asarray(true_pose[:2]), np.asarray(est_pose[:2])
        readings[robot].append((pose, estimate, start + t))

    def on_tick(t: float, true_poses: NDArray[np.float64],
                est_poses: NDArray[np.float64]) -> None:
        report.observer.on_poses(t=start + t, true_poses=true_poses, est_poses=est_poses)

    with st.timer("driving"):
        reports = drive(
            st.world,
            st.drivers,
            st.estimators,
            [off.world.grid.centres[p] for p in paths],
            params=off.controller,
            control_rate=sc.motion.control_rate,
            max_time=sc.motion.max_area_time,
            on_waypoint=on_waypoint,
            on_tick=on_tick if report.listening else None,
            tick_every=1.0 / sc.recording.pose_rate,
            # the reports' trajectories are not read (poses reach the observer through
            # on_tick): record only the first and the last tick
            record_every=sc.motion.max_area_time,
            # a recovery replans over the grid's motion graph, around teammates standing still
            replan=GridReplanner(off.world.grid),
        )
    st.t += max(rep.time for rep in reports)
    kept = st.faults.after_drive(st.t, readings, st.poses, st.est_poses,
                                 report.warner(st.t))  # no readings after a failure
    return reports, kept


def sense(
    off: Offline, st: MissionState, area: int, reports: list[DriveReport],
    readings: list[list[Reading]], report: Reporter,
) -> None:
    """Algorithm 1, line 17: measure at the readings' true positions, store the readings at
    the estimated ones (with the injection of a compromised robot, paper III-A), and keep the
    drive's records and the robots' final poses."""
    with st.timer("sensing"):
        for i, (robot, rep) in enumerate(zip(st.robots, reports, strict=True)):
            robot.distance += rep.distance
            robot.tracking.append(rep.cross_track_mean)
            robot.localization.append(rep.localization_mean)
            robot.recoveries += rep.recoveries
            robot.skipped += len(rep.waypoints_skipped)
            robot.robot_contacts += rep.robot_contacts
            if rep.status == "parked":  # short of its goal cell after its recoveries
                robot.parked += 1
                report.event(f"{robot.name} parked short of its goal in area {area} after "
                             f"{rep.time:.2f} s", "WARN", t=st.t)
            elif rep.status != "arrived":
                robot.stuck += 1
                report.event(f"{robot.name} {rep.status} in area {area} after {rep.time:.2f} s",
                             "WARN", t=st.t)
            if not readings[i]:
                continue
            true_xy = np.array([tp for tp, _, _ in readings[i]])
            est_xy = np.array([ep for _, ep, _ in readings[i]])
            values = st.sensors[i].measure(true_xy)
            if i in st.injections:  # the smooth bias reads the true positions
                values = st.injections[i].corrupt(values, true_xy)
            robot.positions.append(est_xy)
            robot.values.append(values)
            robot.own_readings += len(values)
            if report.listening:
                times = np.array([t for _, _, t in readings[i]])
                report.observer.on_measurements(t=st.t, robot=i, positions=est_xy,
                                                values=values, attacked=robot.attacked,
                                                times=times)
        st.poses = np.array([rep.final_pose for rep in reports], dtype=float)
        st.est_poses = np.array([rep.final_est_pose for rep in reports], dtype=float)
        st.faults.hold(st.poses, st.est_poses)


# ------------------------------------------------------------------ fit, line 11
def fit_team(off: Offline, st: MissionState) -> None:
    """Algorithm 1, line 11: every robot fits its GP hyperparameters to its own readings.

    A fit that ends on a bound of the search box is restarted from the scenario's prior
    (``[knowledge] prior_*``) and from the data's scale
    (:func:`~rmipp.planning.likelihood.fit.fit_hyperparameters`); the robot counts the fits
    that still end there (``fits_bound``).
    """
    knowledge = off.scenario.knowledge
    prior = Hyperparameters(knowledge.prior_signal, knowledge.prior_length,
                            knowledge.prior_noise)
    fit_rng = np.random.default_rng(st.next_seed(off.streams, "fits"))
    with st.timer("gp_fits"):
        for robot in st.robots:
            x, y = robot.data()
            result = fit_hyperparameters(
                x,
                y,
                initial=robot.hyper,
                restarts=knowledge.fit_restarts,
                seed=fit_rng,
                fit_noise=knowledge.fit_noise,
                prior=prior,
            )
            robot.hyper = result.hyper
            robot.fits_converged += int(result.converged)
            robot.fits_fallback += int(result.fallback)
            robot.fits_bound += int(result.on_bound)


def send_maps(off: Offline, st: MissionState, report: Reporter) -> None:
    """Every robot's learned mean and variance maps, to a listening observer only (and only
    with ``recording.maps_every_area``)."""
    if not (off.scenario.recording.maps_every_area and report.listening):
        return
    for i, robot in enumerate(st.robots):
        mean, var = robot.posterior().predict(off.world.grid.centres, return_var=True)
        report.observer.on_maps(t=st.t, robot=i, mean=mean, variance=var)
