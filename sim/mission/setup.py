"""The offline products of a mission: the world's grid, communication map and meeting plan,
and the run's own draws (Algorithm 1, lines 1-8).

These are the offline steps of the paper's Algorithm 1 and the draws of a run that stay fixed
afterwards: the communication GPs are learned from a pilot survey of the true radio (paper III-B,
eq. 7), the meeting subarea of each area is chosen (eq. 9), the true field is drawn and its values
at the free cells kept (what err(y) is scored against), and sb^r of every meeting is drawn (Table
II). :func:`build_offline` puts them into the frozen record of :mod:`rmipp.sim.mission.state`.
What belongs to the world is built once per process and shared by every run
(:mod:`rmipp.sim.mission.cache`, and on disk).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from rmipp.planning.gp import squared_distances
from rmipp.planning.grid import Grid
from rmipp.planning.meetings import MeetingPlan, select_meetings
from rmipp.sim.mission.cache import cache_directory, entries, key_data, offline, world_key
from rmipp.sim.mission.field_source import draw_truth, reference_fit
from rmipp.sim.mission.goals import goal_placement, goal_placement_key, resolve_goals
from rmipp.sim.mission.outlook import radio_model  # lives where validation can load it
from rmipp.sim.mission.plan_cache import cached_plan, link_arrays, plan_key
from rmipp.sim.mission.scenario import Scenario
from rmipp.sim.mission.state import Offline, RobotState, Streams, WorldProducts
from rmipp.sim.mission.team import controller_params
from rmipp.sim.mission.truth import free_truth
from rmipp.sim.mission.venue import attacker_indices
from rmipp.sim.physics.comms import CommunicationMap, RadioModel
from rmipp.sim.physics.field import ScalarField
from rmipp.sim.physics.world import World, open_world

__all__ = [
    "RobotState",  # defined in rmipp.sim.mission.state; importable here as before
    "build_offline",
    "cell_distances",
    "comm_map",
    "draw_field",
    "meeting_arguments",
    "meeting_plan",
    "new_world",
    "offline_products",
    "radio_model",
    "random_subareas",
    "world_grid",
]


def new_world(scenario: Scenario) -> World:
    """A simulated world with the scenario's obstacles (its own PyBullet client; in a worker
    that reuses worlds, a released one of the same world: :func:`.world.open_world`)."""
    sc = scenario
    return open_world([o.to_box() for o in sc.world.obstacles], size=tuple(sc.world.size),
                      time_step=sc.motion.time_step)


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

    return offline("comm_map", comm_map_key(scenario), build)


def comm_map_key(scenario: Scenario) -> str:
    """The in-process cache key of the communication map: world, radio, survey, seed."""
    return world_key(scenario, "world", "radio", "survey")


def grid_key(scenario: Scenario) -> str:
    """The in-process cache key of the grid and the cell distances: the world and the seed."""
    return world_key(scenario, "world")


def world_grid(scenario: Scenario) -> Grid:
    """The grid G_d of the scenario's world, built once per process."""
    grid: Grid = offline("grid", grid_key(scenario), scenario.grid)
    return grid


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

    return offline("meetings", meeting_plan_key(scenario, F), build)


def meeting_plan_key(scenario: Scenario, F: int) -> str:
    """The in-process cache key of the meeting plan: what it depends on, but not where the
    team meets within it (``planning.meeting``, ``planning.placement``)."""
    data = key_data(scenario)
    data["planning"] = {**data["planning"], "meeting": "planned", "placement": "best"}
    return world_key(data, "world", "team", "radio", "survey", "planning",
                     extra=(F,))


def offline_products(scenario: Scenario) -> dict[tuple[str, str], object]:
    """Build the offline results of ``scenario``'s world and return them as cache entries.

    The grid, the communication GPs, the meeting plan (Algorithm 1, lines 1-8) and the goal
    placement of ``team.goals = "robust"``, exactly as
    a mission of ``scenario`` builds them (same keys, same seeds), so that a process that
    preloads them (:func:`~rmipp.sim.mission.cache.preload`) runs its missions without rebuilding
    them: Monte Carlo workers receive them from their parent instead of each building the
    plan again. Deterministic: the same scenario gives the same products.
    """
    sc = scenario
    kinds = ("grid", "comm_map", "meetings", "goals")
    grid = world_grid(sc)
    with new_world(sc) as world:
        comm, _ = comm_map(sc, grid, world, radio_model(sc))
        if sc.planning.areas > 1:
            meeting_plan(sc, grid, comm, sc.team.n, sc.consensus.F)
        if sc.team.robust_goals:
            goal_placement(sc, grid, comm)
    wanted = {
        ("grid", grid_key(sc)),
        ("comm_map", comm_map_key(sc)),
        ("meetings", meeting_plan_key(sc, sc.consensus.F)),
        ("goals", goal_placement_key(sc)),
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


def cell_distances(scenario: Scenario, grid: Grid) -> NDArray[np.float64] | None:
    """Squared distances between the cell centres (read-only, built once per world and
    process) for the exact information gains; None with local gains
    (``planning.gain_approximation``, Krause et al. 2008 section 5.2), which need no N x N
    matrix."""
    if scenario.planning.local_gains(grid.n_cells):
        return None

    def build() -> NDArray[np.float64]:
        d2 = squared_distances(grid.centres)
        d2.setflags(write=False)  # shared by every run of this world in the process
        return d2

    distances: NDArray[np.float64] = offline("cell_sqdist", grid_key(scenario), build)
    return distances


def draw_field(scenario: Scenario, streams: Streams) -> tuple[ScalarField, float, float]:
    """The run's true field and the (s_k, l_k) it is drawn with (paper eq. 3), from the
    ``field`` stream; a raster (``[field] source = "raster"``) and NaN, NaN
    (:func:`~rmipp.sim.mission.field_source.draw_truth`)."""
    return draw_truth(scenario, np.random.default_rng(streams.root("field")))


def build_offline(scenario: Scenario, seed: int, rule: str, products: WorldProducts,
                  drawn: tuple[ScalarField, float, float]) -> Offline:
    """The run's frozen record: the world's ``products``, the ``drawn`` field (from
    :func:`draw_field`), its values at the free cells, the attackers and sb^r.

    With ``team.goals = "robust"`` the record's scenario holds the chosen goal positions
    (:func:`~rmipp.sim.mission.goals.resolve_goals`). A raster has no drawn (s_k, l_k): its
    full-field fit over the free cells stands in for
    them (:func:`~rmipp.sim.mission.field_source.reference_fit`).
    """
    # team.goals = "robust": the final goals chosen by P_r (sim.mission.goals)
    sc, streams = resolve_goals(scenario, products.grid, products.comm), Streams(seed)
    field, signal, length = drawn
    if sc.field.is_raster:
        signal, length = reference_fit(sc, seed, products.grid, field)
    n = sc.team.n
    attackers = attacker_indices(sc, seed)
    return Offline(
        scenario=sc, seed=seed, rule=rule, streams=streams,
        names=tuple(f"robot{i}" for i in range(n)), attackers=attackers,
        attacked=tuple(i in set(attackers) for i in range(n)), world=products, field=field,
        true_signal=signal, true_length=length,
        truth=free_truth(sc, seed, field, products.grid),
        random_subareas=tuple(random_subareas(products.plan, streams.root("meetings"))),
        controller=controller_params(sc),
    )
