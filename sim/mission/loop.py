"""The resilient MIPP mission: the paper's Algorithm 1, run in the physical world.

:meth:`_Mission.run` is Algorithm 1. Line numbers count every line the paper's algorithm
numbers, its two headings included: "Offline Computations" is line 1, "Online Computations"
line 9.

Offline (lines 1-8, :meth:`_Mission.setup` with :mod:`rmipp.sim.mission.setup`): the world is
divided into m areas along x (line 2) and each area but the last into f subareas (line 4); the
communication GPs are learned from a pilot survey of the true radio (paper III-B, eq. 7), and the
meeting subarea of each area is the one with the highest mean probability that the team's
communication graph is (F+1, F+1)-robust over random placements (lines 5-8, eq. 9).

Online (lines 9-18), for every area:

1. the team plans sequentially (lines 13-16, :meth:`_Mission.plan_area`): each robot picks the
   cell of highest mutual information in the area given its own measurements and the paths of
   the robots before it, and plans the Dijkstra path start -> q -> meeting cell (paper III-D);
2. the robots drive their paths in the World (line 17, :meth:`_Mission.drive_area`), measuring
   at every planned cell: the value comes from the true position, the reading is tagged with
   the estimated position, and a compromised robot's readings carry the false-data injection
   m + epsilon, epsilon ~ U(a, b) (paper III-A);
3. at the meeting (lines 10-12 of the next location, :meth:`_Mission.meet`), every robot updates
   its GP from its own measurements (line 11: hyperparameters fitted by maximum likelihood,
   warm-started from its current estimate); the robots retry communication rounds, each a graph
   drawn from the true radio at their actual positions, until the union of the realised graphs
   is (F+1, F+1)-robust or the round cap is hit (then they proceed on the union they have and
   the meeting record says so); then they run consensus on (s_k, l_k) (line 12): W-MSR
   (resilient, ``R``) or linear consensus (non-resilient, ``NR``);
4. they replan from there (line 18: "repeat until the end of the environment").

After the last area the robots meet at their goals ("the robots will meet at the end location of
the environment", paper III-D) for a final consensus, and every robot's map is scored
(:mod:`rmipp.sim.mission.metrics`, paper Section IV).

Randomness comes from one :class:`numpy.random.SeedSequence` split into named streams
(:data:`~rmipp.sim.mission.setup.STREAMS`), so that recording, timing or the order of evaluation
never change the numbers.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from rmipp.planning.gp import (
    GPPosterior,
    Hyperparameters,
    condition,
    fit_hyperparameters,
    se_kernel_from_sqdist,
    squared_distances,
)
from rmipp.planning.grid import Grid
from rmipp.planning.local_information import LocalGains
from rmipp.planning.meetings import AreaMeeting, assign_goals
from rmipp.planning.paths import plan_team
from rmipp.sim.mission import fork
from rmipp.sim.mission.cache import cache_directory, offline, world_key
from rmipp.sim.mission.faults import MissionFaults
from rmipp.sim.mission.fusion import start_fusion
from rmipp.sim.mission.meeting import hold_meeting
from rmipp.sim.mission.metrics import Timer, robot_errors, score_robot
from rmipp.sim.mission.observer import MissionObserver, NullObserver
from rmipp.sim.mission.oracle import oracle_fit
from rmipp.sim.mission.results import MeetingOutcome, MissionResult, RobotOutcome
from rmipp.sim.mission.scenario import Scenario
from rmipp.sim.mission.setup import (
    STREAMS,
    RobotState,
    area_meeting,
    build_team,
    comm_map,
    meeting_plan,
    radio_model,
    random_subareas,
    spawn_streams,
)
from rmipp.sim.mission.venue import attacker_indices, meeting_cells, placement_rng
from rmipp.sim.physics.control import drive
from rmipp.sim.physics.field import GaussianField
from rmipp.sim.physics.world import World

__all__ = ["STREAMS", "cache_directory", "run_mission"]

log = logging.getLogger(__name__)


class _Mission:
    """One run of Algorithm 1; :func:`run_mission` is the public entry point."""

    def __init__(
        self,
        scenario: Scenario,
        seed: int,
        rule: str,
        observer: MissionObserver,
        progress: Callable[[str], None] | None,
        on_step: Callable[[int, int, str], None] | None = None,
    ) -> None:
        self.sc = scenario
        self.on_step = on_step
        self.steps_done = 0
        #: Steps reported to ``on_step``: comm map, meeting plan, four per area, scoring.
        self.steps_total = 3 + 4 * scenario.planning.areas
        self.seed = seed
        self.rule = rule
        self.obs = observer
        self.progress = progress or (lambda text: None)
        self.quiet = progress is None
        self.timer = Timer()
        self.streams = spawn_streams(seed)
        self.n = scenario.team.n
        self.F = scenario.consensus.F
        self.r, self.s = scenario.robustness
        self.attackers = attacker_indices(scenario, seed)
        self.attacked = [i in set(self.attackers) for i in range(self.n)]
        self.placement_rng = placement_rng(seed)
        self.names = [f"robot{i}" for i in range(self.n)]
        self.t = 0.0
        self.meetings: list[MeetingOutcome] = []
        self._early_events: list[tuple[float, str, str]] | None = []

    # ------------------------------------------------------------------ Algorithm 1
    def run(self) -> MissionResult:
        """Algorithm 1: the offline meeting plan, then plan, drive, meet and replan per area."""
        try:
            # The other rule's run of this seed may have left its first area (sim.mission.fork).
            forked = fork.can_fork(self)
            resumed = forked and fork.restore(self)
            if not resumed:
                self.setup()  # lines 1-8: areas, subareas, comm GPs, meeting plan; the team
                self.faults = MissionFaults(self.sc.faults, self.n)  # scenario [faults]
                self.log_maps()  # the initial knowledge (paper Fig. 6b): prior + pilot readings
            m = len(self.areas)
            for area in range(m):  # line 18: repeat until the end of the environment
                if not (resumed and area == 0):
                    self.step(f"area {area + 1}/{m}: planning")
                    paths = self.plan_area(area)  # lines 13-16: sequential MI picks and paths
                    self.step(f"area {area + 1}/{m}: driving")
                    self.drive_area(area, paths)  # line 17: execute the plan, measuring
                    self.step(f"area {area + 1}/{m}: GP fits", event=False)
                    self.fit_all()  # line 11: every robot updates its GP
                    if forked and area == 0:
                        fork.save(self)  # the rule is read for the first time below
                self.step(f"area {area + 1}/{m}: meeting", event=False)
                self.meet(area)  # line 12: retry rounds, then W-MSR on (s_k, l_k)
                self.log_maps()
            self.step("scoring the maps", event=False)
            outcome = self.result(self.score())
            self.steps_done = self.steps_total
            if self.on_step is not None:
                self.on_step(self.steps_done, self.steps_total, "done")
            return outcome
        finally:
            world = getattr(self, "world", None)
            if world is not None:
                world.close()

    # ------------------------------------------------------------------ helpers
    def step(self, text: str, *, event: bool = True) -> None:
        """A new stage starts: tell ``on_step`` (done, total, text) and, with ``event``, log it."""
        if self.on_step is not None:
            self.on_step(self.steps_done, self.steps_total, text)
        self.steps_done += 1
        if event:
            self.event(text)

    def event(self, text: str, level: str = "INFO") -> None:
        log.log(getattr(logging, level, logging.INFO), text)
        if self._early_events is None:
            self.obs.on_event(t=self.t, text=text, level=level)
        else:  # the observer hears nothing before on_setup: keep until then
            self._early_events.append((self.t, text, level))
        self.progress(text)

    def covariance(self, hyper: Hyperparameters) -> NDArray[np.float64]:
        """Prior covariance over all cells under a robot's hyperparameters (for MI).

        Built from the grid's squared distances, computed once per world and process
        (:meth:`setup`), and memoised per hyperparameters within an area (robots that agree
        on them share one matrix; plan_team does not modify it).
        """
        key = (hyper.signal, hyper.length, hyper.noise)
        cov = self._covariances.get(key)
        if cov is None:
            cov = se_kernel_from_sqdist(self.cell_sqdist, hyper.signal, hyper.length)
            cov[np.diag_indices_from(cov)] += hyper.noise**2
            self._covariances[key] = cov
        return cov

    def gain_model(self) -> dict[str, list]:
        """plan_team's view of every robot's prior: N x N covariances (exact gains) or
        local gain functions (``planning.gain_approximation``, Krause 2008 section 5.2)."""
        if not self.local_gains:
            return {"covariances": [self.covariance(r.hyper) for r in self.robots]}
        radius = self.sc.planning.gain_radius
        return {"gains": [LocalGains(self.grid.centres, r.hyper.signal, r.hyper.length,
                                     r.hyper.noise, radius=radius) for r in self.robots]}

    def posterior(self, robot: RobotState) -> GPPosterior:
        x, y = robot.data()
        return condition(x, y, robot.hyper)

    def sensed_cells(self, robot: RobotState) -> NDArray[np.intp]:
        x, _ = robot.data()
        inside = np.clip(x, self.lo + 1e-9, self.hi - 1e-9)
        return np.unique(self.grid.index_of(inside))

    def _cell_sqdist(self) -> NDArray[np.float64]:
        d2 = squared_distances(self.grid.centres)
        d2.setflags(write=False)  # shared by every run of this world in the process
        return d2

    def _choice(self, area: int) -> AreaMeeting | None:
        return area_meeting(self.plan, area)

    # ------------------------------------------------------------------ offline, lines 1-8
    def setup(self) -> None:
        """Algorithm 1, lines 1-8, and the team at its starts (:mod:`~rmipp.sim.mission.setup`)."""
        sc = self.sc
        with self.timer("setup"):
            field_rng = np.random.default_rng(self.streams["field"])
            self.true_signal, self.true_length = sc.field.draw(field_rng)
            self.field = GaussianField(
                self.true_signal, self.true_length, rng=field_rng, n_features=sc.field.features
            )
            # The grid (with its motion graph) and the squared distances between its cell
            # centres belong to the world: built once per process, shared by every run.
            key = world_key(sc, "world")
            self.grid: Grid = offline("grid", key, sc.grid)
            # The exact gains need each robot's N x N prior; the local ones no N x N matrix.
            self.local_gains = sc.planning.local_gains(self.grid.n_cells)
            if not self.local_gains:
                self.cell_sqdist = offline("cell_sqdist", key, self._cell_sqdist)
            self._covariances: dict[tuple[float, float, float], NDArray[np.float64]] = {}
            self.lo = np.array([0.0, 0.0])
            self.hi = np.array(sc.world.size, dtype=float)
            self.free = self.grid.free_indices
            self.boxes = [o.to_box() for o in sc.world.obstacles]
            self.world = World(self.boxes, size=tuple(sc.world.size), time_step=sc.motion.time_step)
            self.radio = radio_model(sc)
        self.step("communication map: pilot survey of the radio and comm GP fit")
        with self.timer("comm_map"):
            self.comm, self.comm_error = comm_map(sc, self.grid, self.world, self.radio)
        self.event(
            f"field s_k={self.true_signal:.3f} l_k={self.true_length:.3f}; "
            f"comm GP mean abs error {self.comm_error:.3f}"
        )
        self.step("meeting plan: P_r of every subarea (Algorithm 1, lines 1-8)")
        with self.timer("meetings"):
            m = sc.planning.areas
            self.areas = self.grid.areas(m)  # line 2
            self.plan = meeting_plan(sc, self.grid, self.comm, self.n, self.F) if m > 1 else None
            self.random_subareas = random_subareas(self.plan, self.streams["meetings"])
        self.init_robots()
        self.fusion = start_fusion(sc, self.seed, self.attacked, self.robots, self.grid.centres,
                                   self.free, self.field.value, self.injections)  # or None
        self.observe_setup()

    def init_robots(self) -> None:
        """The team at its starts: pilot readings, prior, drives, estimators, sensors."""
        team = build_team(
            self.sc, self.names, self.attacked, self.field, self.grid, self.world, self.streams
        )
        self.robots = team.robots
        self.sensors, self.injections = team.sensors, team.injections
        self.drivers, self.estimators = team.drivers, team.estimators
        self.controller = team.controller
        self.poses, self.est_poses = team.poses, team.est_poses

    def observe_setup(self) -> None:
        """Tell the observer the static scene, then the events that happened before it."""
        sc, m = self.sc, len(self.areas)
        f = sc.planning.subareas
        choices = [self._choice(a) for a in range(m)]
        self.obs.on_setup(
            world_size=tuple(sc.world.size),
            obstacles=[(b.centre, b.half_extents, b.height, b.yaw) for b in self.boxes],
            cell_size=sc.world.cell_size,
            grid_shape=self.grid.shape,
            centres=self.grid.centres,
            blocked=self.grid.blocked.reshape(-1),
            areas=self.areas,
            subareas=[self.grid.subareas(self.areas[a], f) if a < m - 1 else [] for a in range(m)],
            meeting_subareas=[None if c is None else int(c.chosen) for c in choices],
            subarea_scores=[np.zeros(0) if c is None else c.means for c in choices],
            true_field=self.field.value(self.grid.centres),
            robot_names=self.names,
            attacked=self.attacked,
            starts=np.asarray(sc.team.start_positions, dtype=float),
            goals=np.asarray(sc.team.goal_positions, dtype=float),
            true_signal=float(self.true_signal),
            true_length=float(self.true_length),
        )
        early, self._early_events = self._early_events or [], None
        for t, text, level in early:
            self.obs.on_event(t=t, text=text, level=level)

    # ------------------------------------------------------------------ online, lines 9-18
    def goals_for(self, area: int, starts: NDArray[np.intp]) -> NDArray[np.intp]:
        """Goal cell of every robot for an area: its meeting placement or its final goal."""
        choice = self._choice(area)
        if choice is None:
            targets = np.asarray(self.sc.team.goal_positions, dtype=float)
            return self.grid.index_of(targets)
        pl = self.sc.planning
        _, cells = meeting_cells(choice, self.random_subareas[area], meeting=pl.meeting,
                                 placement=pl.placement, rng=self.placement_rng)
        return assign_goals(self.grid, starts, cells)

    def plan_area(self, area: int) -> list[NDArray[np.intp]]:
        """Algorithm 1, lines 13-16: each robot in turn picks q of highest MI and plans its path.

        Robot k plans start -> q -> goal given its own readings and the paths of robots 0..k-1
        (line 16, "shares planning information"); paper III-D.
        """
        with self.timer("planning"):
            self._covariances = {}
            # Robots plan from where they believe they are.
            starts = self.grid.index_of(np.clip(self.est_poses[:, :2], self.lo, self.hi - 1e-9))
            starts = np.array([self._nearest_free(c) for c in starts])
            goals = self.goals_for(area, starts)
            team = plan_team(
                self.grid,
                starts=starts,
                goals=goals,
                area_cells=self.areas[area],
                **self.gain_model(),
                sensed=[self.sensed_cells(r) for r in self.robots],
                alpha=self.sc.planning.alpha,
                budget=None if math.isinf(self.sc.planning.budget) else self.sc.planning.budget,
                redundancy=self.sc.planning.redundancy,
            )
        if self.fusion is not None:  # beyond the paper: the announced plans bind the readings
            self.fusion.on_plan(area, team.paths)
        for k, rp in enumerate(team.robots):
            q = self.grid.centres[rp.q] if rp.q is not None else self.grid.centres[rp.goal]
            self.obs.on_plan(
                t=self.t,
                area=area,
                robot=k,
                path=self.grid.centres[rp.cells],
                q=q,
                gain=float(rp.gain),
            )
            if rp.flags:
                self.event(f"{self.names[k]} plan: {', '.join(map(str, rp.flags))}", "WARN")
        return team.paths

    def _nearest_free(self, cell: int) -> int:
        if self.grid.free[cell]:
            return int(cell)
        d = ((self.grid.centres[self.free] - self.grid.centres[cell]) ** 2).sum(1)
        return int(self.free[int(np.argmin(d))])

    def drive_area(self, area: int, paths: list[NDArray[np.intp]]) -> None:
        """Algorithm 1, line 17: drive the agreed plan and measure at every planned cell."""
        paths = self.faults.before_drive(self, area, paths)  # failed or stuck robots stay
        readings: list[list[tuple[NDArray, NDArray, float]]] = [[] for _ in range(self.n)]
        start = self.t

        def on_waypoint(robot: int, waypoint: int, true_pose, est_pose, t) -> None:
            pose, estimate = np.asarray(true_pose[:2]), np.asarray(est_pose[:2])
            readings[robot].append((pose, estimate, start + t))

        def on_tick(t, true_poses, est_poses) -> None:
            self.obs.on_poses(t=self.t + t, true_poses=true_poses, est_poses=est_poses)

        with self.timer("driving"):
            reports = drive(
                self.world,
                self.drivers,
                self.estimators,
                [self.grid.centres[p] for p in paths],
                params=self.controller,
                control_rate=self.sc.motion.control_rate,
                max_time=self.sc.motion.max_area_time,
                on_waypoint=on_waypoint,
                on_tick=on_tick,
                tick_every=1.0 / self.sc.recording.pose_rate,
                # the reports' trajectories are not read (poses reach the observer through
                # on_tick): record only the first and the last tick
                record_every=self.sc.motion.max_area_time,
            )
        self.t += max(rep.time for rep in reports)
        self.faults.after_drive(self, start, readings)  # no readings after a failure
        with self.timer("sensing"):
            for i, (robot, rep) in enumerate(zip(self.robots, reports, strict=True)):
                robot.distance += rep.distance
                robot.tracking.append(rep.cross_track_mean)
                robot.localization.append(rep.localization_mean)
                if rep.status != "arrived":
                    robot.stuck += 1
                    self.event(
                        f"{robot.name} {rep.status} in area {area} after {rep.time:.2f} s",
                        "WARN",
                    )
                if not readings[i]:
                    continue
                true_xy = np.array([tp for tp, _, _ in readings[i]])
                est_xy = np.array([ep for _, ep, _ in readings[i]])
                times = np.array([t for _, _, t in readings[i]])
                values = self.sensors[i].measure(true_xy)
                if i in self.injections:
                    values = self.injections[i].corrupt(values)
                robot.positions.append(est_xy)
                robot.values.append(values)
                robot.own_readings += len(values)
                self.obs.on_measurements(
                    t=self.t, robot=i, positions=est_xy, values=values, attacked=robot.attacked,
                    times=times,
                )
            self.poses = np.array([rep.final_pose for rep in reports], dtype=float)
            self.est_poses = np.array([rep.final_est_pose for rep in reports], dtype=float)
            self.faults.freeze_poses(self)

    def fit_all(self) -> None:
        """Algorithm 1, line 11: every robot fits its GP hyperparameters to its own readings."""
        sc = self.sc
        fit_rng = np.random.default_rng(self.streams["fits"].spawn(1)[0])
        with self.timer("gp_fits"):
            for robot in self.robots:
                x, y = robot.data()
                result = fit_hyperparameters(
                    x,
                    y,
                    initial=robot.hyper,
                    restarts=sc.knowledge.fit_restarts,
                    seed=fit_rng,
                    fit_noise=sc.knowledge.fit_noise,
                )
                robot.hyper = result.hyper
                robot.fits_converged += int(result.converged)
                robot.fits_fallback += int(result.fallback)

    def meet(self, area: int) -> None:
        """Algorithm 1, line 12: rounds until the union is robust, then consensus (Sec. IV),
        among the robots present (:func:`~rmipp.sim.mission.meeting.hold_meeting`)."""
        hold_meeting(self, area)

    def log_maps(self) -> None:
        """Send every robot's learned mean and variance maps (only when someone observes)."""
        if not self.sc.recording.maps_every_area or type(self.obs) is NullObserver:
            return
        for i, robot in enumerate(self.robots):
            mean, var = self.posterior(robot).predict(self.grid.centres, return_var=True)
            self.obs.on_maps(t=self.t, robot=i, mean=mean, variance=var)

    # ------------------------------------------------------------------ scoring
    def score(self) -> list[RobotOutcome]:
        """err(s_k), err(l_k), err(y) of every robot (paper Section IV)."""
        cells = self.grid.centres[self.free]
        truth = self.field.value(cells)
        with self.timer("oracle"):
            self.oracle = oracle_fit(self.sc, self.seed, cells, truth, self.true_signal,
                                     self.true_length)
        outcomes = []
        for i, robot in enumerate(self.robots):
            outcome = score_robot(robot, self.posterior(robot), cells, truth,
                                  self.true_signal, self.true_length, self.oracle)
            outcomes.append(outcome)
            self.obs.on_robot_metrics(t=self.t, robot=i, metrics=robot_errors(outcome))
        return outcomes

    def result(self, robots: list[RobotOutcome]) -> MissionResult:
        """The record of the run; the team metrics go to the observer."""
        result = MissionResult(
            scenario=self.sc.name,
            seed=self.seed,
            rule=self.rule,
            backend=self.sc.motion.backend,
            n=self.n,
            F=self.F,
            attackers=list(self.attackers),
            true_signal=float(self.true_signal),
            true_length=float(self.true_length),
            robots=robots,
            meetings=self.meetings,
            comm_map_error=self.comm_error,
            sim_time=float(self.t),
            oracle_signal=self.oracle.signal,
            oracle_length=self.oracle.length,
            timings=dict(self.timer.seconds),
            faults=list(self.faults.log),
            fusion=None if self.fusion is None else self.fusion.finish(self.robots, self.obs,
                                                                       self.t),
        )
        self.obs.on_metrics(t=self.t, metrics=result.summary)
        return result


def run_mission(
    scenario: Scenario,
    *,
    seed: int | None = None,
    rule: str | None = None,
    observer: MissionObserver | None = None,
    progress: Callable[[str], None] | None = None,
    on_step: Callable[[int, int, str], None] | None = None,
) -> MissionResult:
    """Run the resilient MIPP mission of ``scenario`` (paper Algorithm 1).

    Parameters
    ----------
    scenario : Scenario
        A validated scenario (:func:`rmipp.sim.mission.scenario.load_scenario`).
    seed : int, optional
        Overrides ``scenario.seed``. Every random draw of the run descends from it.
    rule : {"wmsr", "linear"}, optional
        Overrides ``scenario.consensus.rule``: resilient (R) or non-resilient (NR) MIPP.
    observer : MissionObserver, optional
        Receives the run as it happens (e.g.
        :class:`~rmipp.sim.mission.recording.RerunRecorder`); it never changes the numbers.
        Not closed here.
    progress : callable, optional
        Called with a short text at every stage.
    on_step : callable, optional
        ``on_step(done, total, text)`` when a step of the mission starts (the communication
        map, the meeting plan, then planning, driving, GP fits and meeting per area, scoring),
        and ``(total, total, "done")`` at the end: enough for a progress bar with an estimate
        of the time left. It never changes the numbers.

    Returns
    -------
    MissionResult
    """
    use_seed = scenario.seed if seed is None else int(seed)
    if use_seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {use_seed}")
    use_rule = scenario.consensus.rule if rule is None else rule
    if use_rule not in ("wmsr", "linear"):
        raise ValueError(f"rule must be 'wmsr' or 'linear', got {use_rule!r}")
    mission = _Mission(
        scenario, use_seed, use_rule, observer or NullObserver(), progress, on_step
    )
    return mission.run()
