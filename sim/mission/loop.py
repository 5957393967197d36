"""The resilient MIPP mission: the paper's Algorithm 1, run in the physical world.

:func:`run_mission` is Algorithm 1. Line numbers count every line the paper's algorithm
numbers, its two headings included: "Offline Computations" is line 1, "Online Computations"
line 9.

Offline (lines 1-8, :func:`prepare_mission` with :mod:`rmipp.sim.mission.setup`): the world is
divided into m areas along x (line 2) and each area but the last into f subareas (line 4); the
communication GPs are learned from a pilot survey of the true radio (paper III-B, eq. 7), and the
meeting subarea of each area is the one with the highest mean probability that the team's
communication graph is (F+1, F+1)-robust over random placements (lines 5-8, eq. 9).

Online (lines 9-18), for every area (:mod:`rmipp.sim.mission.stages`):

1. the team plans sequentially (lines 13-16, :func:`~.stages.plan_area`): each robot picks the
   cell of highest mutual information in the area given its own measurements and the paths of
   the robots before it, and plans the Dijkstra path start -> q -> meeting cell (paper III-D);
2. the robots drive their paths in the World (line 17, :func:`~.stages.drive_area` and
   :func:`~.stages.sense`), measuring
   at every planned cell: the value comes from the true position, the reading is tagged with
   the estimated position, and a compromised robot's readings carry the false-data injection
   m + epsilon, epsilon ~ U(a, b) (paper III-A);
3. at the meeting (lines 10-12 of the next location, :func:`~.stages.fit_team` and
   :func:`~rmipp.sim.mission.meeting.meet`), every robot updates its GP from its own
   measurements (line 11: hyperparameters fitted by maximum likelihood,
   warm-started from its current estimate); the robots retry communication rounds, each a graph
   drawn from the true radio at their actual positions, until the union of the realised graphs
   is (F+1, F+1)-robust or the round cap is hit (then they proceed on the union they have and
   the meeting record says so); then they run consensus on (s_k, l_k) (line 12): W-MSR
   (resilient, ``R``) or linear consensus (non-resilient, ``NR``);
4. they replan from there (line 18: "repeat until the end of the environment").

After the last area the robots meet at their goals ("the robots will meet at the end location of
the environment", paper III-D) for a final consensus, and every robot's map is scored
(:func:`~rmipp.sim.mission.metrics.mission_result`, paper Section IV).

The run's data live in two records (:mod:`rmipp.sim.mission.state`): the frozen
:class:`~rmipp.sim.mission.state.Offline` products and the mutable
:class:`~rmipp.sim.mission.state.MissionState`; every stage takes them and a
:class:`~rmipp.sim.mission.report.Reporter`. Randomness comes from one
:class:`numpy.random.SeedSequence` split into named streams
(:data:`~rmipp.sim.mission.state.STREAMS`), so that recording, timing or the order of evaluation
never change the numbers.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from rmipp.sim.mission import fork
from rmipp.sim.mission.cache import cache_directory
from rmipp.sim.mission.faults import MissionFaults
from rmipp.sim.mission.fusion import start_fusion
from rmipp.sim.mission.meeting import meet
from rmipp.sim.mission.metrics import mission_result
from rmipp.sim.mission.observer import MissionObserver, NullObserver
from rmipp.sim.mission.report import ProgressCallback, Reporter, StepCallback
from rmipp.sim.mission.results import MissionResult
from rmipp.sim.mission.scenario import Scenario
from rmipp.sim.mission.setup import (
    build_offline,
    cell_distances,
    comm_map,
    draw_field,
    meeting_plan,
    new_world,
    radio_model,
    world_grid,
)
from rmipp.sim.mission.stages import drive_area, fit_team, plan_area, send_maps, sense
from rmipp.sim.mission.state import STREAMS, MissionState, Offline, Streams, Timer, WorldProducts
from rmipp.sim.mission.team import build_team
from rmipp.sim.mission.venue import placement_rng
from rmipp.sim.physics.world import World

__all__ = ["STREAMS", "cache_directory", "prepare_mission", "run_mission"]


def prepare_mission(
    scenario: Scenario, seed: int, rule: str = "wmsr", report: Reporter | None = None
) -> tuple[Offline, MissionState]:
    """Algorithm 1, lines 1-8, and the team at its starts: the run's two records.

    The world's grid, communication map (eq. 7) and meeting plan (eq. 9) come from the process
    caches (built on a miss); the field, the attackers and sb^r are drawn from ``seed``; the
    team starts with the pilot readings (:func:`~rmipp.sim.mission.team.build_team`). The
    caller owns the state's world: :meth:`MissionState.close` releases it. ``report`` (default:
    nobody listens) hears the steps, and the scene once it is set up.
    """
    sc = scenario
    report = report or Reporter(NullObserver())
    timer, streams = Timer(), Streams(seed)
    with timer("setup"):
        drawn = draw_field(sc, streams)
        grid = world_grid(sc)
        sqdist = cell_distances(sc, grid)
        world = new_world(sc)
        radio = radio_model(sc)
    try:
        report.step("communication map: pilot survey of the radio and comm GP fit", t=0.0)
        with timer("comm_map"):
            comm, error = comm_map(sc, grid, world, radio)
        report.event(f"field s_k={drawn[1]:.3f} l_k={drawn[2]:.3f}; "
                     f"comm GP mean abs error {error:.3f}", t=0.0)
        report.step("meeting plan: P_r of every subarea (Algorithm 1, lines 1-8)", t=0.0)
        with timer("meetings"):
            m = sc.planning.areas
            products = WorldProducts(
                grid=grid, areas=tuple(grid.areas(m)), free=grid.free_indices,  # line 2
                boxes=tuple(o.to_box() for o in sc.world.obstacles), cell_sqdist=sqdist,
                radio=radio, comm=comm, comm_error=error,
                plan=meeting_plan(sc, grid, comm, sc.team.n, sc.consensus.F) if m > 1 else None,
                lo=np.array([0.0, 0.0]), hi=np.array(sc.world.size, dtype=float),
            )
            off = build_offline(sc, seed, rule, products, drawn)
        state = _start_state(off, world, timer)
    except BaseException:
        world.close()
        raise
    report.setup(lambda: _scene(off))
    return off, state


def _start_state(off: Offline, world: World, timer: Timer) -> MissionState:
    """The mission state at the start: the team at its starts, no fault yet, no meeting."""
    sc = off.scenario
    team = build_team(sc, off.names, off.attacked, off.field, off.world.grid, world,
                      off.streams)
    fusion = start_fusion(sc, off.seed, list(off.attacked), team.robots, off.world.grid.centres,
                          off.world.free, off.field.value, team.injections)  # or None
    return MissionState(
        world=world, robots=team.robots, sensors=team.sensors, injections=team.injections,
        drivers=team.drivers, estimators=team.estimators, poses=team.poses,
        est_poses=team.est_poses,
        faults=MissionFaults(sc.faults, off.names, off.F, sc.consensus.max_rounds),
        fusion=fusion, placement_rng=placement_rng(off.seed), timer=timer,
    )


def _scene(off: Offline) -> dict[str, Any]:
    """What a listening observer's ``on_setup`` receives: the static scene of the run."""
    sc, world = off.scenario, off.world
    grid, m, f = world.grid, len(world.areas), sc.planning.subareas
    choices = [world.meeting(a) for a in range(m)]
    return {
        "world_size": tuple(sc.world.size),
        "obstacles": [(b.centre, b.half_extents, b.height, b.yaw) for b in world.boxes],
        "cell_size": sc.world.cell_size,
        "grid_shape": grid.shape,
        "centres": grid.centres,
        "blocked": grid.blocked.reshape(-1),
        "areas": list(world.areas),
        "subareas": [grid.subareas(world.areas[a], f) if a < m - 1 else [] for a in range(m)],
        "meeting_subareas": [None if c is None else int(c.chosen) for c in choices],
        "subarea_scores": [np.zeros(0) if c is None else c.means for c in choices],
        "true_field": off.field.value(grid.centres),
        "robot_names": list(off.names),
        "attacked": list(off.attacked),
        "starts": np.asarray(sc.team.start_positions, dtype=float),
        "goals": np.asarray(sc.team.goal_positions, dtype=float),
        "true_signal": float(off.true_signal),
        "true_length": float(off.true_length),
    }


def _online(off: Offline, st: MissionState, report: Reporter, *, save_first: bool,
            resumed: bool) -> MissionResult:
    """Algorithm 1, lines 9-18: plan, drive, sense, fit and meet per area, then score.

    ``resumed``: the state is that of another rule's run of this seed just before its first
    meeting (:mod:`rmipp.sim.mission.fork`); ``save_first``: keep this run's state there.
    """
    m = len(off.world.areas)
    for area in range(m):  # line 18: repeat until the end of the environment
        if not (resumed and area == 0):
            report.step(f"area {area + 1}/{m}: planning", t=st.t)
            paths = plan_area(off, st, area, report)  # lines 13-16: MI picks and paths
            report.step(f"area {area + 1}/{m}: driving", t=st.t)
            reports, readings = drive_area(off, st, area, paths, report)  # line 17
            sense(off, st, area, reports, readings, report)
            report.step(f"area {area + 1}/{m}: GP fits", t=st.t, event=False)
            fit_team(off, st)  # line 11: every robot updates its GP
            if save_first and area == 0:
                fork.save(off, st)  # the rule is read for the first time below
        report.step(f"area {area + 1}/{m}: meeting", t=st.t, event=False)
        meet(off, st, area, report)  # line 12: retry rounds, then W-MSR on (s_k, l_k)
        send_maps(off, st, report)
    report.step("scoring the maps", t=st.t, event=False)
    result = mission_result(off, st, report)
    report.done()
    return result


def run_mission(
    scenario: Scenario,
    *,
    seed: int | None = None,
    rule: str | None = None,
    observer: MissionObserver | None = None,
    progress: ProgressCallback | None = None,
    on_step: StepCallback | None = None,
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
    report = Reporter(observer or NullObserver(), progress, on_step,
                      steps_total=3 + 4 * scenario.planning.areas)
    # Steps: comm map, meeting plan, four per area, scoring. The other rule's run of this
    # seed may have left its first area (sim.mission.fork).
    forks = fork.can_fork(scenario, report)
    resumed = fork.restore(scenario, use_seed, use_rule) if forks else None
    if resumed is None:
        off, st = prepare_mission(scenario, use_seed, use_rule, report)
        send_maps(off, st, report)  # the initial knowledge (paper Fig. 6b)
    else:
        off, st = resumed
    try:
        return _online(off, st, report, save_first=forks, resumed=resumed is not None)
    finally:
        st.close()
