"""Building a mission: the world, the field, the communication map, the meeting plan, the team.

These are the offline steps of the paper's Algorithm 1 (lines 1-8) and the initial state of the
online part: the true field is drawn, the communication GPs are learned from a pilot survey of
the true radio (paper III-B, eq. 7), the meeting subarea of each area is chosen (eq. 9), and every
robot starts with the shared pilot readings, the prior hyperparameters, a drive, a pose
estimator, a sensor and (when compromised) a false-data injection (paper III-A).

Randomness comes from one :class:`numpy.random.SeedSequence` split into the named
:data:`STREAMS`, so that recording, timing or the order of evaluation never change the numbers.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from rmipp.planning.gp import Hyperparameters
from rmipp.planning.grid import Grid
from rmipp.planning.meetings import AreaMeeting, MeetingPlan, select_meetings
from rmipp.sim.mission.attacks import attack_injections
from rmipp.sim.mission.cache import cache_directory, entries, offline, world_key
from rmipp.sim.mission.plan_cache import cached_plan, link_arrays, plan_key
from rmipp.sim.mission.scenario import Scenario
from rmipp.sim.physics.comms import CommunicationMap, RadioModel
from rmipp.sim.physics.control import ControllerParams
from rmipp.sim.physics.field import FalseDataInjection, GaussianField, Sensor, SmoothBiasInjection
from rmipp.sim.physics.localization import PoseEstimator
from rmipp.sim.physics.robot import DriveParams, OdometryNoise, make_robot
from rmipp.sim.physics.world import World

__all__ = [
    "INITIAL_POSE_VARIANCE",
    "ODOMETRY_FLOOR",
    "SLIP_FLOOR",
    "STREAMS",
    "RobotState",
    "Team",
    "build_team",
    "comm_map",
    "meeting_arguments",
    "meeting_plan",
    "offline_products",
    "radio_model",
    "random_subareas",
    "spawn_streams",
]

#: Floor of the localisation filter's odometry noise model (alpha_i, rad^2/rad or m^2/m) and
#: of its wheel slip (relative, per metre): the physics wheels slip about 1 % at zero noise.
ODOMETRY_FLOOR = 1e-4
SLIP_FLOOR = 0.01
#: Variance of the initial pose estimate (m^2 and rad^2): starts are known.
INITIAL_POSE_VARIANCE = 1e-4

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


def spawn_streams(seed: int) -> dict[str, np.random.SeedSequence]:
    """One child :class:`~numpy.random.SeedSequence` of ``seed`` per name of :data:`STREAMS`."""
    children = np.random.SeedSequence(seed).spawn(len(STREAMS))
    return dict(zip(STREAMS, children, strict=True))


@dataclass
class RobotState:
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
        """All readings so far: (k, 2) estimated positions and (k,) values."""
        return np.concatenate(self.positions), np.concatenate(self.values)


def radio_model(scenario: Scenario) -> RadioModel:
    """The true radio of the scenario's ``[radio]`` table (COST 231 multi-wall model)."""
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


# --------------------------------------------------------------------------- offline, lines 1-8
def comm_map(
    scenario: Scenario, grid: Grid, world: World, radio: RadioModel
) -> tuple[CommunicationMap, float]:
    """The communication GPs of the world (paper III-B, eq. 7) and their mean absolute error.

    They are known a priori: they belong to the world, not to the run, so their survey seed is
    the scenario file's seed and Monte Carlo runs over many field seeds share one map (cached in
    this process and on disk).
    """

    def build() -> tuple[CommunicationMap, float]:
        sv = scenario.survey
        comm = CommunicationMap.build(
            grid.centres,
            radio,
            world.count_obstacles,
            free=grid.free,
            pilot_samples=sv.pilot_samples,
            pings=sv.pings,
            seed=scenario.seed,
            cache_dir=cache_directory() if sv.cache else None,
        )
        return comm, comm_map_error(scenario, grid, world, radio, comm)

    return offline("comm_map", world_key(scenario, "world", "radio", "survey"), build)


def comm_map_error(
    scenario: Scenario,
    grid: Grid,
    world: World,
    radio: RadioModel,
    comm: CommunicationMap,
    pairs: int = 4000,
) -> float:
    """Mean absolute error of the comm GPs against the true radio on sampled cell pairs."""
    rng = np.random.default_rng(np.random.SeedSequence(scenario.seed).spawn(1)[0])
    free = grid.free_indices
    a = rng.choice(free, size=pairs)
    b = rng.choice(free, size=pairs)
    keep = a != b
    a, b = a[keep], b[keep]
    ca, cb = grid.centres[a], grid.centres[b]
    walls = world.count_obstacles(ca, cb)
    truth = radio.link_probability(ca, cb, walls)
    return float(np.abs(comm.pair_probabilities(a, b) - truth).mean())


def meeting_arguments(scenario: Scenario, n: int, F: int) -> dict[str, object]:
    """Keyword arguments of :func:`~rmipp.planning.meetings.select_meetings` for the scenario.

    Besides the grid and the link model, all the plan depends on: they also key the plan's
    disk cache (:func:`rmipp.sim.mission.plan_cache.plan_key`).
    """
    pl = scenario.planning
    return {
        "n": n,
        "F": F,
        "m": pl.areas,
        "f": pl.subareas,
        "samples": pl.meeting_samples,
        "seed": scenario.seed,
        "method": pl.probability_method,
        "probability_options": {"samples": pl.probability_samples},
        "search": pl.meeting_search,
    }


def meeting_plan(
    scenario: Scenario, grid: Grid, comm: CommunicationMap, n: int, F: int
) -> MeetingPlan:
    """The offline meeting selection (Algorithm 1, lines 1-8), computed once per world.

    Line 1 divides the world into m areas, line 3 every area but the last into f subareas;
    lines 5-6 place the robots at random in each subarea and estimate the probability that the
    communication graph is (F+1, F+1)-robust (eq. 9); line 7 keeps the best subarea. It depends
    on the world, the communication GPs and the team, not on the field: runs of the same
    scenario with different seeds share it (cached in this process and on disk,
    :mod:`rmipp.sim.mission.plan_cache`).
    """
    arguments = meeting_arguments(scenario, n, F)

    def build() -> MeetingPlan:
        # On disk too (unless [survey] cache = false): keyed by the grid, the link
        # probabilities, these arguments and the code (sim.mission.plan_cache).
        directory = cache_directory() if scenario.survey.cache else None
        key = plan_key(grid, link_arrays(comm), arguments)
        return cached_plan(
            key, directory, lambda: select_meetings(grid, comm.link_probability, **arguments)
        )

    # Where the team meets within the plan (planning.meeting, .placement) does not change it.
    neutral = dataclasses.replace(scenario.planning, meeting="planned", placement="best")
    key = world_key(dataclasses.replace(scenario, planning=neutral), "world", "team", "radio",
                    "survey", "planning", extra=(F,))
    return offline("meetings", key, build)


def offline_products(scenario: Scenario) -> dict[tuple[str, str], object]:
    """Build the offline results of ``scenario``'s world and return them as cache entries.

    The grid, the communication GPs and the meeting plan (Algorithm 1, lines 1-8), exactly as
    a mission of ``scenario`` builds them (same keys, same seeds), so that a process that
    preloads them (:func:`~rmipp.sim.mission.cache.preload`) runs its missions without rebuilding
    them: Monte Carlo workers receive them from their parent instead of each building the
    plan again. Deterministic: the same scenario gives the same products.
    """
    sc = scenario
    key = world_key(sc, "world")
    grid: Grid = offline("grid", key, sc.grid)
    kinds = ("grid", "comm_map", "meetings")
    with World([o.to_box() for o in sc.world.obstacles], size=tuple(sc.world.size),
               time_step=sc.motion.time_step) as world:
        comm, _ = comm_map(sc, grid, world, radio_model(sc))
        if sc.planning.areas > 1:
            meeting_plan(sc, grid, comm, sc.team.n, sc.consensus.F)
    wanted = {
        ("grid", key),
        ("comm_map", world_key(sc, "world", "radio", "survey")),
        ("meetings", world_key(sc, "world", "team", "radio", "survey", "planning",
                               extra=(sc.consensus.F,))),
    }
    return {k: v for k, v in entries(kinds).items() if k in wanted}


def random_subareas(plan: MeetingPlan | None, stream: np.random.SeedSequence) -> list[int]:
    """sb^r of paper Table II: a random feasible subarea per planned meeting, drawn per run."""
    rng = np.random.default_rng(stream)
    chosen = []
    for meeting in plan.meetings if plan is not None else ():
        feasible = [j for j, score in enumerate(meeting.scores) if score.feasible]
        chosen.append(int(rng.choice(feasible)))
    return chosen


def area_meeting(plan: MeetingPlan | None, area: int) -> AreaMeeting | None:
    """The planned meeting at the end of ``area``; None for the last area (or no plan)."""
    if plan is None or area >= len(plan.meetings):
        return None
    return plan.meetings[area]


# --------------------------------------------------------------------------- the team
@dataclass
class Team:
    """The robots of a mission: knowledge, drives, pose estimators, sensors, injections."""

    robots: list[RobotState]
    sensors: list[Sensor]
    injections: dict[int, FalseDataInjection | SmoothBiasInjection]
    drivers: list
    estimators: list[PoseEstimator]
    controller: ControllerParams
    poses: NDArray[np.float64]
    est_poses: NDArray[np.float64]


def build_team(
    scenario: Scenario,
    names: list[str],
    attacked: list[bool],
    truth: GaussianField,
    grid: Grid,
    world: World,
    streams: dict[str, np.random.SeedSequence],
) -> Team:
    """Every robot at its start with the shared pilot readings and the prior hyperparameters.

    The pilot readings (``[knowledge] pilot_measurements``, drawn from the ``knowledge`` stream)
    are what every robot knows before its first own reading (paper Fig. 6b). Per robot the
    ``robots`` stream is split into motion (odometry noise), localisation fixes, sensor noise
    and injection (paper III-A: m + epsilon, epsilon ~ U(a, b)).
    """
    sc, n = scenario, len(names)
    free = grid.free_indices
    rng = np.random.default_rng(streams["knowledge"])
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
    robot_seqs = [seq.spawn(4) for seq in streams["robots"].spawn(n)]
    motion_rngs, fix_rngs, sensor_rngs, attack_rngs = (
        [np.random.default_rng(seqs[k]) for seqs in robot_seqs] for k in range(4)
    )
    sensors = [Sensor(truth, sc.field.noise, r) for r in sensor_rngs]
    # paper III-A (or the colluders' smooth bias, [attack] shape; sim.mission.attacks)
    injections = attack_injections(sc, attacked, attack_rngs, int(streams["robots"].entropy))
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
    drivers = [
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
    controller = ControllerParams(
        lookahead=mo.lookahead,
        max_speed=sc.team.speed,
        max_turn_rate=mo.max_turn_rate,
        arrival_tolerance=mo.arrival_tolerance,
    )
    return Team(robots, sensors, injections, drivers, estimators, controller, poses,
                poses.copy())
