"""The resilient MIPP mission: Algorithm 1 of the paper, run in the physical world.

Offline (Algorithm 1, lines 1-8): the world is divided into m areas along x and each area but the
last into f subareas; the communication GPs are learned from a pilot survey of the true radio
(paper IV-B, eq. 7), and the meeting subarea of each area is the one with the highest mean
probability that the team's communication graph is (F+1, F+1)-robust (eq. 9).

Online (lines 9-19), for every area:

1. every robot updates its GP from its own measurements (hyperparameters fitted by maximum
   likelihood, warm-started from its current estimate) -- from the second area on;
2. the robots run consensus on (s_k, l_k): W-MSR (resilient, ``R``) or linear consensus
   (non-resilient, ``NR``); first they retry communication rounds, each a graph drawn from the
   true radio at their actual positions, until the union of the realised graphs is
   (F+1, F+1)-robust or the round cap is hit (then they proceed on the union they have and the
   meeting record says so);
3. the team plans sequentially: each robot picks the cell of highest mutual information in the
   area given its own measurements and the paths of the robots before it, and plans the
   Dijkstra path start -> q -> meeting cell (paper IV-D);
4. the robots drive their paths in the World, measuring at every planned cell: the value comes
   from the true position, the reading is tagged with the estimated position, and a compromised
   robot's readings carry the false-data injection m + epsilon, epsilon ~ U(a, b) (paper III-A).

After the last area the robots meet at their goals ("the robots will meet at the end location of
the environment", paper IV-D) for a final consensus, and every robot's map is scored.

Randomness comes from one :class:`numpy.random.SeedSequence` split into named streams, so that
recording, timing or the order of evaluation never change the numbers.
"""

from __future__ import annotations

import json
import logging
import math
import os
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rmipp.planning.gp import Hyperparameters, condition, fit_hyperparameters, se_kernel
from rmipp.planning.grid import Grid
from rmipp.planning.meetings import (
    AreaMeeting,
    MeetingPlan,
    assign_goals,
    select_meetings,
)
from rmipp.planning.paths import plan_team
from rmipp.resilience.consensus import run_consensus
from rmipp.resilience.probability import probability_rs_robust
from rmipp.sim.mission.meeting import (
    RetryOutcome,
    capped_rounds,
    make_attacker,
    rounds_until_robust,
)
from rmipp.sim.mission.observer import MissionObserver, NullObserver
from rmipp.sim.mission.results import MeetingOutcome, MissionResult, RobotOutcome
from rmipp.sim.mission.scenario import Scenario, scenario_to_dict
from rmipp.sim.physics.comms import CommunicationMap, RadioModel
from rmipp.sim.physics.control import ControllerParams, drive
from rmipp.sim.physics.field import FalseDataInjection, GaussianField, Sensor
from rmipp.sim.physics.localization import PoseEstimator
from rmipp.sim.physics.robot import DriveParams, OdometryNoise, make_robot
from rmipp.sim.physics.world import World

__all__ = ["STREAMS", "cache_directory", "run_mission"]

log = logging.getLogger(__name__)

#: Floor of the localisation filter's odometry noise model (alpha_i, rad^2/rad or m^2/m) and
#: of its wheel slip (relative, per metre): the physics wheels slip about 1 % at zero noise.
ODOMETRY_FLOOR = 1e-4
SLIP_FLOOR = 0.01
#: Variance of the initial pose estimate (m^2 and rad^2): starts are known.
INITIAL_POSE_VARIANCE = 1e-4

#: Offline results (communication maps, meeting plans) by kind and settings; see _offline.
_OFFLINE_CACHE: dict[tuple[str, str], Any] = {}
_OFFLINE_CACHE_SIZE = 16


def _offline(kind: str, key: str, build: Callable[[], Any]) -> Any:
    """Memoise a world-level offline computation in this process (small FIFO cache)."""
    entry = _OFFLINE_CACHE.get((kind, key))
    if entry is None:
        entry = _OFFLINE_CACHE[(kind, key)] = build()
        while len(_OFFLINE_CACHE) > _OFFLINE_CACHE_SIZE:
            _OFFLINE_CACHE.pop(next(iter(_OFFLINE_CACHE)))
    return entry


#: Named random streams of a mission, spawned in this order from ``SeedSequence(seed)``.
STREAMS = (
    "field",
    "knowledge",
    "meetings",
    "survey",
    "rounds",
    "consensus",
    "fits",
    "robots",
)


@dataclass
class _RobotState:
    """What one robot knows: its own readings and its current hyperparameter estimate."""

    name: str
    attacked: bool
    hyper: Hyperparameters
    positions: list[NDArray[np.float64]] = field(default_factory=list)
    values: list[NDArray[np.float64]] = field(default_factory=list)
    own_readings: int = 0
    fits_converged: int = 0
    fits_fallback: int = 0
    stuck: int = 0
    distance: float = 0.0
    tracking: list[float] = field(default_factory=list)
    localization: list[float] = field(default_factory=list)

    def data(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        return np.concatenate(self.positions), np.concatenate(self.values)


class _Timer:
    """Wall-clock seconds per mission stage (reported only, never used in a decision)."""

    def __init__(self) -> None:
        self.seconds: dict[str, float] = {}

    @contextmanager
    def __call__(self, stage: str) -> Iterator[None]:
        start = time.perf_counter()
        try:
            yield
        finally:
            self.seconds[stage] = self.seconds.get(stage, 0.0) + time.perf_counter() - start


def cache_directory() -> Path:
    """Where communication maps are cached: ``$RMIPP_CACHE`` or ``~/.cache/rmipp``."""
    env = os.environ.get("RMIPP_CACHE")
    return Path(env) if env else Path.home() / ".cache" / "rmipp"


def _streams(seed: int) -> dict[str, np.random.SeedSequence]:
    children = np.random.SeedSequence(seed).spawn(len(STREAMS))
    return dict(zip(STREAMS, children, strict=True))


def _radio(scenario: Scenario) -> RadioModel:
    r = scenario.radio
    return RadioModel(
        tx_power_dbm=r.tx_power,
        sensitivity_dbm=r.sensitivity,
        reference_loss_db=r.path_loss_d0,
        reference_distance=r.d0,
        path_loss_exponent=r.exponent,
        wall_loss_db=r.wall_loss,
        shadowing_std_db=max(r.shadowing_std, 1e-6),
    )


class _Mission:
    """One run of Algorithm 1; :func:`run_mission` is the public entry point."""

    def __init__(
        self,
        scenario: Scenario,
        seed: int,
        rule: str,
        observer: MissionObserver,
        progress: Callable[[str], None] | None,
    ) -> None:
        self.sc = scenario
        self.seed = seed
        self.rule = rule
        self.obs = observer
        self.progress = progress or (lambda text: None)
        self.timer = _Timer()
        self.streams = _streams(seed)
        self.n = scenario.team.n
        self.F = scenario.consensus.F
        self.r, self.s = scenario.robustness
        self.attacked = [i in set(scenario.attackers) for i in range(self.n)]
        self.names = [f"robot{i}" for i in range(self.n)]
        self.t = 0.0
        self.meetings: list[MeetingOutcome] = []
        self._early_events: list[tuple[float, str, str]] | None = []

    # ------------------------------------------------------------------ helpers
    def event(self, text: str, level: str = "INFO") -> None:
        log.log(getattr(logging, level, logging.INFO), text)
        if self._early_events is None:
            self.obs.on_event(t=self.t, text=text, level=level)
        else:  # the observer hears nothing before on_setup: keep until then
            self._early_events.append((self.t, text, level))
        self.progress(text)

    def covariance(self, hyper: Hyperparameters) -> NDArray[np.float64]:
        """Prior covariance over all cells under a robot's hyperparameters (for MI)."""
        c = self.grid.centres
        cov = se_kernel(c, c, hyper.signal, hyper.length)
        cov[np.diag_indices_from(cov)] += hyper.noise**2
        return cov

    def posterior(self, robot: _RobotState):
        x, y = robot.data()
        return condition(x, y, robot.hyper)

    def sensed_cells(self, robot: _RobotState) -> NDArray[np.intp]:
        x, _ = robot.data()
        inside = np.clip(x, self.lo + 1e-9, self.hi - 1e-9)
        return np.unique(self.grid.index_of(inside))

    # ------------------------------------------------------------------ offline
    def setup(self) -> None:
        sc = self.sc
        with self.timer("setup"):
            field_rng = np.random.default_rng(self.streams["field"])
            self.true_signal, self.true_length = sc.field.draw(field_rng)
            self.field = GaussianField(
                self.true_signal, self.true_length, rng=field_rng, n_features=sc.field.features
            )
            self.grid: Grid = sc.grid()
            self.lo = np.array([0.0, 0.0])
            self.hi = np.array(sc.world.size, dtype=float)
            self.free = self.grid.free_indices
            self.boxes = [o.to_box() for o in sc.world.obstacles]
            self.world = World(self.boxes, size=tuple(sc.world.size), time_step=sc.motion.time_step)
            self.radio = _radio(sc)
        with self.timer("comm_map"):
            # The communication GPs are known a priori (paper IV-B): they belong to the world,
            # not to the run, so their survey seed is the scenario file's seed and Monte Carlo
            # runs over many field seeds share one map (cached in this process and on disk).
            self.comm, self.comm_error = _offline(
                "comm_map", self._world_key("world", "radio", "survey"), self._build_comm_map
            )
        self.event(
            f"field s_k={self.true_signal:.3f} l_k={self.true_length:.3f}; "
            f"comm GP mean abs error {self.comm_error:.3f}"
        )
        with self.timer("meetings"):
            m = sc.planning.areas
            self.areas = self.grid.areas(m)
            self.plan = self._meeting_plan() if m > 1 else None
            # sb^r of paper Table II: a random feasible subarea per area, drawn for each run.
            rng = np.random.default_rng(self.streams["meetings"])
            self.random_subareas = []
            for meeting in self.plan.meetings if self.plan is not None else ():
                feasible = [j for j, score in enumerate(meeting.scores) if score.feasible]
                self.random_subareas.append(int(rng.choice(feasible)))
        self.init_robots()
        self.obs.on_setup(
            world_size=tuple(sc.world.size),
            obstacles=[(b.centre, b.half_extents, b.height, b.yaw) for b in self.boxes],
            cell_size=sc.world.cell_size,
            grid_shape=self.grid.shape,
            centres=self.grid.centres,
            blocked=self.grid.blocked.reshape(-1),
            areas=self.areas,
            subareas=self._subareas(),
            meeting_subareas=self._chosen_subareas(),
            subarea_scores=self._subarea_scores(),
            true_field=self.field.value(self.grid.centres),
            robot_names=self.names,
            attacked=self.attacked,
            starts=np.asarray(sc.team.start_positions, dtype=float),
            goals=np.asarray(sc.team.goal_positions, dtype=float),
        )
        early, self._early_events = self._early_events or [], None
        for t, text, level in early:
            self.obs.on_event(t=t, text=text, level=level)

    def _world_key(self, *tables: str, extra: tuple[Any, ...] = ()) -> str:
        """Cache key of offline results: the named scenario tables and the scenario seed."""
        data = scenario_to_dict(self.sc)
        parts = [data[t] for t in tables] + [self.sc.seed, *extra]
        return json.dumps(parts, sort_keys=True, default=str)

    def _build_comm_map(self) -> tuple[CommunicationMap, float]:
        sc = self.sc
        comm = CommunicationMap.build(
            self.grid.centres,
            self.radio,
            self.world.count_obstacles,
            free=self.grid.free,
            pilot_samples=sc.survey.pilot_samples,
            pings=sc.survey.pings,
            seed=sc.seed,
            cache_dir=cache_directory() if sc.survey.cache else None,
        )
        return comm, self._comm_map_error(comm)

    def _meeting_plan(self) -> MeetingPlan:
        """The offline meeting selection (Algorithm 1, lines 1-8), computed once per world.

        It depends on the world, the communication GPs and the team, not on the field: runs of
        the same scenario with different seeds share it (cached in this process).
        """
        sc = self.sc

        def build() -> MeetingPlan:
            return select_meetings(
                self.grid,
                self.comm.link_probability,
                n=self.n,
                F=self.F,
                m=sc.planning.areas,
                f=sc.planning.subareas,
                samples=sc.planning.meeting_samples,
                seed=sc.seed,
                method=sc.planning.probability_method,
                probability_options={"samples": sc.planning.probability_samples},
                search=sc.planning.meeting_search,
            )

        key = self._world_key(
            "world", "team", "radio", "survey", "planning", extra=(sc.consensus.F,)
        )
        return _offline("meetings", key, build)

    def _comm_map_error(self, comm: CommunicationMap, pairs: int = 4000) -> float:
        """Mean absolute error of the comm GPs against the true radio on sampled cell pairs."""
        rng = np.random.default_rng(np.random.SeedSequence(self.sc.seed).spawn(1)[0])
        a = rng.choice(self.free, size=pairs)
        b = rng.choice(self.free, size=pairs)
        keep = a != b
        a, b = a[keep], b[keep]
        ca, cb = self.grid.centres[a], self.grid.centres[b]
        walls = self.world.count_obstacles(ca, cb)
        truth = self.radio.link_probability(ca, cb, walls)
        return float(np.abs(comm.p[a, b] - truth).mean())

    def _subareas(self) -> list[list[NDArray[np.intp]]]:
        f = self.sc.planning.subareas
        m = len(self.areas)
        return [self.grid.subareas(self.areas[a], f) if a < m - 1 else [] for a in range(m)]

    def _choice(self, area: int) -> AreaMeeting | None:
        if self.plan is None or area >= len(self.plan.meetings):
            return None
        return self.plan.meetings[area]

    def _chosen_subareas(self) -> list[int | None]:
        choices = [self._choice(a) for a in range(len(self.areas))]
        return [None if c is None else int(c.chosen) for c in choices]

    def _subarea_scores(self) -> list[NDArray[np.float64]]:
        choices = [self._choice(a) for a in range(len(self.areas))]
        return [np.zeros(0) if c is None else c.means for c in choices]

    def init_robots(self) -> None:
        sc = self.sc
        rng = np.random.default_rng(self.streams["knowledge"])
        k = min(sc.knowledge.pilot_measurements, len(self.free))
        cells = rng.choice(self.free, size=k, replace=False) if k else np.zeros(0, np.intp)
        pilot_x = self.grid.centres[cells]
        pilot_sensor = Sensor(self.field, sc.field.noise, rng)
        pilot_y = pilot_sensor.measure(pilot_x) if k else np.zeros(0)
        prior = Hyperparameters(
            sc.knowledge.prior_signal, sc.knowledge.prior_length, sc.knowledge.prior_noise
        )
        self.robots = [
            _RobotState(name, att, prior, [pilot_x.copy()], [pilot_y.copy()])
            for name, att in zip(self.names, self.attacked, strict=True)
        ]
        # Per robot: motion (odometry noise), localisation fixes, sensor noise, injection.
        robot_seqs = [seq.spawn(4) for seq in self.streams["robots"].spawn(self.n)]
        motion_rngs, fix_rngs, sensor_rngs, attack_rngs = (
            [np.random.default_rng(seqs[k]) for seqs in robot_seqs] for k in range(4)
        )
        self.sensors = [Sensor(self.field, sc.field.noise, r) for r in sensor_rngs]
        lo_eps, hi_eps = sc.attack.injection
        self.injections = {
            i: FalseDataInjection(lo_eps, hi_eps, attack_rngs[i])
            for i in range(self.n)
            if self.attacked[i]
        }
        starts = np.asarray(sc.team.start_positions, dtype=float)
        self.poses = np.column_stack([starts, np.zeros(self.n)])
        self.est_poses = self.poses.copy()
        mo = sc.motion
        noise = OdometryNoise(
            *mo.odometry_alpha, wheel_slip=mo.wheel_slip, scale=mo.noise_scale
        )
        # The filter's model of the odometry error: the configured noise plus a floor, so that
        # position fixes are never ignored (the physics wheels slip about 1 % even at zero noise).
        believed = OdometryNoise(
            *(a * mo.noise_scale + ODOMETRY_FLOOR for a in mo.odometry_alpha),
            wheel_slip=math.hypot(mo.wheel_slip * math.sqrt(mo.noise_scale), SLIP_FLOOR),
        )
        params = DriveParams(max_speed=sc.team.speed)
        self.drivers = [
            make_robot(
                mo.backend, self.world, self.poses[i], params=params,
                odometry_noise=noise, rng=motion_rngs[i],
            )
            for i in range(self.n)
        ]
        self.estimators = [
            PoseEstimator(
                self.poses[i], INITIAL_POSE_VARIANCE, odometry_noise=believed,
                fix_rate=sc.localization.fix_rate, fix_std=sc.localization.fix_std,
                rng=fix_rngs[i], kind=sc.localization.kind,
            )
            for i in range(self.n)
        ]
        self.controller = ControllerParams(
            lookahead=sc.motion.lookahead,
            max_speed=sc.team.speed,
            max_turn_rate=sc.motion.max_turn_rate,
            arrival_tolerance=sc.motion.arrival_tolerance,
        )

    # ------------------------------------------------------------------ online
    def goals_for(self, area: int, starts: NDArray[np.intp]) -> NDArray[np.intp]:
        """Goal cell of every robot for an area: its meeting placement or its final goal."""
        choice = self._choice(area)
        if choice is None:
            targets = np.asarray(self.sc.team.goal_positions, dtype=float)
            return self.grid.index_of(targets)
        return assign_goals(self.grid, starts, choice.placement)

    def plan_area(self, area: int) -> list[NDArray[np.intp]]:
        with self.timer("planning"):
            # Robots plan from where they believe they are.
            starts = self.grid.index_of(np.clip(self.est_poses[:, :2], self.lo, self.hi - 1e-9))
            starts = np.array([self._nearest_free(c) for c in starts])
            goals = self.goals_for(area, starts)
            team = plan_team(
                self.grid,
                starts=starts,
                goals=goals,
                area_cells=self.areas[area],
                covariances=[self.covariance(r.hyper) for r in self.robots],
                sensed=[self.sensed_cells(r) for r in self.robots],
                alpha=self.sc.planning.alpha,
                budget=None if math.isinf(self.sc.planning.budget) else self.sc.planning.budget,
            )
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
            )
        self.t += max(rep.time for rep in reports)
        with self.timer("sensing"):
            for i, (robot, rep) in enumerate(zip(self.robots, reports, strict=True)):
                robot.distance += rep.distance
                robot.tracking.append(rep.cross_track_mean)
                robot.localization.append(rep.localization_mean)
                if rep.status != "arrived":
                    robot.stuck += 1
                    self.event(f"{robot.name} {rep.status} in area {area}", "WARN")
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

    def fit_all(self) -> None:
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

    def _retry(
        self,
        positions: NDArray[np.float64],
        rng: np.random.Generator,
        meeting: int | None = None,
        true_p: NDArray[np.float64] | None = None,
    ) -> RetryOutcome:
        """The retry protocol at ``positions``; with ``meeting``, every round is observed
        (``true_p``: the link probabilities there, shown with each round)."""
        on_round = None
        if meeting is not None:

            def on_round(k: int, realised, union, robust: bool) -> None:
                self.obs.on_comm_round(
                    t=self.t, meeting=meeting, round=k, positions=positions,
                    probabilities=true_p, realised=realised, union=union, robust=robust,
                )

        return rounds_until_robust(
            self.radio, positions, self.world.count_obstacles, rng,
            cap=self.sc.consensus.max_rounds, r=self.r, s=self.s, on_round=on_round,
        )

    def meet(self, area: int) -> None:
        """Communication rounds until the union is robust, then consensus (paper V)."""
        sc = self.sc
        rng = np.random.default_rng(self.streams["rounds"].spawn(1)[0])
        positions = self.poses[:, :2].copy()
        with self.timer("communication"):
            true_p = self.radio.probability_matrix(positions, self.world.count_obstacles)
            retry = self._retry(positions, rng, meeting=area, true_p=true_p)
            rounds, robust, union = retry.rounds, retry.robust, retry.union
            actual = probability_rs_robust(
                true_p,
                self.r,
                self.s,
                method=sc.planning.probability_method,
                samples=sc.planning.probability_samples,
                seed=rng,
            ).value
        if not robust:
            self.event(
                f"meeting {area}: union not ({self.r},{self.s})-robust after {rounds} rounds; "
                "consensus proceeds on the union it has",
                "WARN",
            )
        with self.timer("consensus"):
            initial = np.array([[r.hyper.signal, r.hyper.length] for r in self.robots])
            attackers = {
                i: make_attacker(
                    sc.attack.behaviour, initial[i], stubborn_value=sc.attack.stubborn_value,
                    byzantine_factors=sc.attack.byzantine_factors,
                )
                for i in range(self.n)
                if self.attacked[i]
            }
            window = sc.consensus.window
            if window > 0:

                def graphs(_t: int) -> NDArray[np.bool_]:
                    return self.radio.sample_graph(positions, self.world.count_obstacles, rng)

                rule = "sw-msr" if self.rule == "wmsr" else "linear"
            else:
                graphs = union
                rule = self.rule
            result = run_consensus(
                initial,
                graphs,
                F=self.F,
                rule=rule,
                window=max(window, 1),
                attackers=attackers,
                max_rounds=sc.consensus.iterations,
                tol=sc.consensus.tolerance,
                seed=int(self.streams["consensus"].spawn(1)[0].generate_state(1)[0]),
            )
            for robot, (signal, length) in zip(self.robots, result.final, strict=True):
                lo = 1e-3
                robot.hyper = robot.hyper.replace(
                    signal=float(max(signal, lo)), length=float(max(length, lo))
                )
        self.obs.on_consensus(
            t=self.t,
            meeting=area,
            values=np.asarray(result.history),
            rule=rule,
            converged=bool(result.converged),
        )
        choice = self._choice(area)
        random = None if choice is None else choice.scores[self.random_subareas[area]]
        random_realised = None
        if random is not None:
            # What meeting at sb^r would have cost: the same retry protocol at its best
            # sampled placement (the counterfactual of paper Table II).
            spot = self.grid.centres[random.placements[random.best]]
            random_realised = self._retry(spot, rng).rounds
        cap = float(sc.consensus.max_rounds)
        self.meetings.append(
            MeetingOutcome(
                area=area,
                subarea=None if choice is None else int(choice.chosen),
                planned_probability=None if choice is None else choice.chosen_score.mean,
                planned_rounds=None if choice is None else capped_rounds(choice.chosen_score, cap),
                random_subarea=None if random is None else random.subarea,
                random_probability=None if random is None else random.mean,
                random_rounds=None if random is None else capped_rounds(random, cap),
                random_rounds_realised=random_realised,
                probability=float(actual),
                rounds=int(rounds),
                robust=robust,
                consensus_rule=rule,
                consensus_converged=bool(result.converged),
                consensus_iterations=int(result.rounds),
                consensus_value=[float(v) for v in result.consensus_value],
            )
        )
        self.event(
            f"meeting {area}: {rounds} round(s), robust={robust}, P_r={actual:.3f}, "
            f"{rule} -> s_k={result.consensus_value[0]:.3f} l_k={result.consensus_value[1]:.3f}"
        )

    def log_maps(self) -> None:
        """Send every robot's learned mean and variance maps (only when someone observes)."""
        if not self.sc.recording.maps_every_area or type(self.obs) is NullObserver:
            return
        for i, robot in enumerate(self.robots):
            mean, var = self.posterior(robot).predict(self.grid.centres, return_var=True)
            self.obs.on_maps(t=self.t, robot=i, mean=mean, variance=var)

    def score(self) -> list[RobotOutcome]:
        truth = self.field.value(self.grid.centres[self.free])
        outcomes = []
        for robot in self.robots:
            mean, var = self.posterior(robot).predict(self.grid.centres[self.free], return_var=True)
            err = mean - truth
            outcome = RobotOutcome(
                name=robot.name,
                attacked=robot.attacked,
                signal=robot.hyper.signal,
                length=robot.hyper.length,
                err_signal=abs(robot.hyper.signal - self.true_signal),
                err_length=abs(robot.hyper.length - self.true_length),
                err_field=float(np.abs(err).mean()),
                rmse=float(np.sqrt((err**2).mean())),
                mean_variance=float(var.mean()),
                measurements=robot.own_readings,
                path_length=float(robot.distance),
                tracking_error=float(np.mean(robot.tracking)) if robot.tracking else 0.0,
                localization_error=(
                    float(np.mean(robot.localization)) if robot.localization else 0.0
                ),
                fits_converged=robot.fits_converged,
                fits_fallback=robot.fits_fallback,
                stuck=robot.stuck,
            )
            outcomes.append(outcome)
            self.obs.on_robot_metrics(
                t=self.t,
                robot=self.names.index(robot.name),
                metrics={
                    "err_signal": outcome.err_signal,
                    "err_length": outcome.err_length,
                    "err_field": outcome.err_field,
                    "rmse": outcome.rmse,
                },
            )
        return outcomes

    def run(self) -> MissionResult:
        try:
            self.setup()
            self.log_maps()  # the initial knowledge (paper Fig. 6b): prior + pilot readings
            m = len(self.areas)
            for area in range(m):
                self.event(f"area {area + 1}/{m}: planning")
                paths = self.plan_area(area)
                self.event(f"area {area + 1}/{m}: driving")
                self.drive_area(area, paths)
                self.fit_all()
                self.meet(area)
                self.log_maps()
            robots = self.score()
            result = MissionResult(
                scenario=self.sc.name,
                seed=self.seed,
                rule=self.rule,
                backend=self.sc.motion.backend,
                n=self.n,
                F=self.F,
                attackers=list(self.sc.attackers),
                true_signal=float(self.true_signal),
                true_length=float(self.true_length),
                robots=robots,
                meetings=self.meetings,
                comm_map_error=self.comm_error,
                sim_time=float(self.t),
                timings=dict(self.timer.seconds),
            )
            self.obs.on_metrics(t=self.t, metrics=result.summary)
            return result
        finally:
            world = getattr(self, "world", None)
            if world is not None:
                world.close()


def run_mission(
    scenario: Scenario,
    *,
    seed: int | None = None,
    rule: str | None = None,
    observer: MissionObserver | None = None,
    progress: Callable[[str], None] | None = None,
) -> MissionResult:
    """Run the resilient MIPP mission of ``scenario`` (paper Algorithm 1).

    Parameters
    ----------
    scenario : Scenario
        A validated scenario (:func:`sim.scenario.load_scenario`).
    seed : int, optional
        Overrides ``scenario.seed``. Every random draw of the run descends from it.
    rule : {"wmsr", "linear"}, optional
        Overrides ``scenario.consensus.rule``: resilient (R) or non-resilient (NR) MIPP.
    observer : MissionObserver, optional
        Receives the run as it happens (e.g. :class:`sim.recording.RerunRecorder`); it never
        changes the numbers. Not closed here.
    progress : callable, optional
        Called with a short text at every stage.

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
    mission = _Mission(scenario, use_seed, use_rule, observer or NullObserver(), progress)
    return mission.run()
