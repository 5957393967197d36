"""Predicting, from the scenario alone, what would make a mission fail or never finish.

Whatever :func:`~rmipp.sim.mission.scenario.load_scenario` accepts should run to the end; these
checks refuse, before any work, the settings that the first version only found out about deep
inside a mission:

- memory: the planner keeps dense ``N x N`` matrices over the N grid cells (each robot's GP
  covariance, the communication map and its GP build), and the field sample evaluates chunks of
  ``min(N, 2048) x features`` random Fourier features (Rahimi & Recht 2007);
- reachability: every free cell must be reachable from the starts in the grid's motion graph,
  or the planner picks a location no robot can drive to (paper Algorithm 1, line 5);
- controller limits: the pure-pursuit controller (Coulter 1992) slows to a fixed minimum speed
  near corners, so ``team.speed`` must not be below it; the exact (BDD) probability of
  robustness is out of reach beyond six robots (about 676,000 nodes at n = 6);
- time and travel per area: ``motion.max_area_time`` and ``planning.budget`` must allow the
  straight-line distance every robot has to cover in an area (:func:`check_area_time`).

The memory model was measured on the kinematic quickstart at 576 and 2,304 cells: about 200 MB
for the interpreter and libraries, plus ``8 (team.n + 4)`` bytes per cell pair (peak RSS 222 MB
and 541 MB; the model gives 230 MB and 573 MB).
"""

import math
import os
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rmipp.sim.mission.scenario.planning import LOCAL_ABOVE_CELLS
from rmipp.sim.mission.scenario.values import number

#: Memory (bytes) a mission may be predicted to need before it is refused; the environment
#: variable ``RMIPP_MEMORY_LIMIT_GB`` changes it.
DEFAULT_MEMORY_LIMIT = 8 * 1024**3
#: Interpreter, numpy, pybullet, rerun: measured resident size before any mission data.
BASELINE_BYTES = 200 * 1024**2
#: Dense N x N float64 matrices alive at the peak, besides one per robot.
SHARED_MATRICES = 4
#: Local gains (no N x N matrix): bytes per grid cell at the peak (the motion graph, the
#: pilot survey and its on-demand communication map, per-cell arrays), measured on the
#: kinematic world_50m and world_100m scenarios (docs/scaling.md, "World size").
LOCAL_BYTES_PER_CELL = 16 * 1024
#: Local gains: one neighbourhood's covariance blocks and factors (a 60 x 60-cell
#: neighbourhood, 4 length scales of 5 m around a 20 m tile, in float64, three copies).
LOCAL_BLOCK_BYTES = 3 * 8 * 3600**2
#: Points per chunk of the field evaluation (sim.physics.field._CHUNK).
FIELD_CHUNK = 2048
#: The controller's minimum speed near corners and at the end of a path, m/s
#: (sim.physics.control.PursuitParams.min_speed).
MIN_CONTROLLER_SPEED = 0.05
#: Largest team for probability_method = "exact" (the BDD of (F+1, F+1)-robustness).
MAX_EXACT_TEAM = 6

_GIB = 1024**3


def memory_limit() -> int:
    """The memory limit in bytes: ``RMIPP_MEMORY_LIMIT_GB`` if set (a number > 0), else
    :data:`DEFAULT_MEMORY_LIMIT`."""
    raw = os.environ.get("RMIPP_MEMORY_LIMIT_GB")
    if raw is None or not raw.strip():
        return DEFAULT_MEMORY_LIMIT
    try:
        value = float(raw)
    except ValueError:
        value = float("nan")
    if not value > 0 or value == float("inf"):
        raise ValueError(f"RMIPP_MEMORY_LIMIT_GB must be a number > 0, got {raw!r}")
    return int(value * _GIB)


def estimate_memory(
    cells: int, robots: int, features: int, *, gains: str = "auto"
) -> dict[str, int]:
    """Predicted peak memory of a mission, in bytes, by part.

    Parameters
    ----------
    cells : int
        N, the number of grid cells.
    robots : int
        team.n.
    features : int
        field.features.
    gains : {"auto", "exact", "local"}
        planning.gain_approximation. The exact gains keep ``team.n + 4`` dense N x N matrices;
        the local gains (:mod:`rmipp.planning.local_information`, chosen by ``"auto"`` above
        :data:`~rmipp.sim.mission.scenario.planning.LOCAL_ABOVE_CELLS` cells) none: their
        memory is linear in N (:data:`LOCAL_BYTES_PER_CELL`, the motion graph, the survey,
        the on-demand communication map) plus one neighbourhood block
        (:data:`LOCAL_BLOCK_BYTES`).

    Returns
    -------
    dict
        ``{"matrices": ..., "field": ..., "baseline": ..., "total": ...}``.
    """
    local = gains == "local" or (gains == "auto" and cells > LOCAL_ABOVE_CELLS)
    if local:
        matrices = LOCAL_BYTES_PER_CELL * cells + LOCAL_BLOCK_BYTES
    else:
        matrices = 8 * cells * cells * (robots + SHARED_MATRICES)
    # frequencies (D, 2), phases and weights (D each), and two (chunk, D) temporaries
    field = 8 * features * (4 + 2 * min(cells, FIELD_CHUNK))
    total = BASELINE_BYTES + matrices + field
    return {"matrices": matrices, "field": field, "baseline": BASELINE_BYTES, "total": total}


def _gib(x: float) -> str:
    return f"{x / _GIB:.3g} GiB" if x >= _GIB / 10 else f"{x / 1024**2:.3g} MiB"


def check_memory(sc: Any, out: Any) -> bool:
    """Refuse a scenario whose predicted memory (:func:`estimate_memory`) exceeds
    :func:`memory_limit`, naming the key to change. Returns False when it was refused (the
    grid is then too large to build for the other checks either), also when the problem is not
    reported because a key it reads is invalid."""
    cells = sc.world.grid_size[0] * sc.world.grid_size[1]
    n, features, gains = sc.team.n, sc.field.features, sc.planning.gain_approximation
    reads = ("world.size", "world.cell_size", "team.n", "field.features")
    limit = memory_limit()
    est = estimate_memory(cells, n, features)  # "auto" gains
    if est["total"] > limit:
        key, message = _memory_problem(cells, n, features, sc.world.cell_size, est, limit)
        out.add(key, message, *reads)
        return False
    if gains != "exact" or cells <= LOCAL_ABOVE_CELLS:
        return True
    exact = estimate_memory(cells, n, features, gains="exact")
    if exact["total"] <= limit:
        return True
    out.add("planning.gain_approximation", f"'exact' keeps {n + SHARED_MATRICES} dense {cells} "
            f"x {cells} matrices ({exact['matrices'] / _GIB:.3g} GiB) above the memory limit "
            f"{limit / _GIB:.3g} GiB; expected 'local' or 'auto' for {cells} cells", *reads)
    return False


def _memory_problem(
    cells: int, robots: int, features: int, cell_size: float, est: dict[str, int], limit: int
) -> tuple[str, str]:
    """The key and the line of a refusal on memory: the grid or the field's features."""
    advice = (f"raise world.cell_size above {number(cell_size)} m, shrink world.size, or set "
              f"RMIPP_MEMORY_LIMIT_GB")
    if est["matrices"] >= est["field"] and cells > LOCAL_ABOVE_CELLS:  # local gains
        most = max(1, int((limit - BASELINE_BYTES - LOCAL_BLOCK_BYTES - est["field"])
                          // LOCAL_BYTES_PER_CELL))
        return "world.cell_size", (
            f"{cells} cells ({_gib(est['total'])} predicted: with the local gains the grid, "
            f"its motion graph and the pilot survey take about {_gib(LOCAL_BYTES_PER_CELL)} a "
            f"cell, {_gib(est['matrices'])}) exceed the memory limit {_gib(limit)}; expected "
            f"at most about {most} cells ({advice})")
    if est["matrices"] >= est["field"]:
        side = (limit - BASELINE_BYTES - est["field"]) / (8 * (robots + SHARED_MATRICES))
        most = int(max(side, 1.0) ** 0.5)
        return "world.cell_size", (
            f"{cells} cells ({_gib(est['total'])} predicted: {robots + SHARED_MATRICES} dense "
            f"{cells} x {cells} matrices take {_gib(est['matrices'])}) exceed the memory limit "
            f"{_gib(limit)}; expected at most about {most} cells ({advice})")
    per_feature = 8 * (4 + 2 * min(cells, FIELD_CHUNK))
    most = max(1, int((limit - BASELINE_BYTES - est["matrices"]) // per_feature))
    return "field.features", (
        f"{features} features need {_gib(est['field'])} to evaluate the field "
        f"({_gib(est['total'])} in all), above the memory limit {_gib(limit)}; expected at "
        f"most about {most} (a few thousand are plenty)")


def check_limits(sc: Any, out: Any) -> None:
    """Controller and planner limits fed by scenario keys."""
    speed, n = sc.team.speed, sc.team.n
    if speed < MIN_CONTROLLER_SPEED:
        out.add(
            "team.speed",
            f"{number(speed)} m/s is below the controller's minimum speed "
            f"{number(MIN_CONTROLLER_SPEED)} m/s (it slows to that near corners); expected "
            f"team.speed >= {number(MIN_CONTROLLER_SPEED)}",
        )
    if sc.planning.probability_method == "exact" and n > MAX_EXACT_TEAM:
        out.add(
            "planning.probability_method",
            f"'exact' builds a decision diagram over all n(n-1) links, out of reach for "
            f"team.n = {n} > {MAX_EXACT_TEAM}; expected 'auto' or 'monte_carlo'",
            "team.n",
        )


def check_reachable(
    grid: Any, blocked: NDArray[np.bool_], starts: NDArray[np.intp], out: Any
) -> None:
    """Every free cell must be reachable from the starts (an enclosed pocket is named)."""
    reach = grid.reachable(starts)
    pocket = np.flatnonzero(~blocked.reshape(-1) & ~reach)
    if pocket.size == 0:
        return
    x, y = grid.centres[int(pocket[0])]
    out.add(
        "world.obstacles",
        f"{pocket.size} free cell(s) cannot be reached from the starts (the first at "
        f"[{number(float(x))}, {number(float(y))}]): the planner would send a robot where no path "
        f"leads; expected every free cell reachable (open a gap, or cover the enclosed cells "
        f"with an obstacle)",
        "world", "team.starts", "team.goals",
    )


def _meeting_cells(grid: Any, m: int, f: int, n: int) -> list[NDArray[np.intp]]:
    """Free cells of the subareas that can hold the team, per meeting area (all but the last)."""
    out = []
    for area in range(m - 1):
        blocks = grid.subareas(area, f, m=m, free_only=True)
        held = [cells for cells in blocks if len(cells) >= n]
        out.append(np.concatenate(held) if held else np.zeros(0, np.intp))
    return out


#: Point-target pairs up to which :func:`nearest` compares them all (a few MB at a time);
#: beyond, a k-d tree (scipy.spatial takes longer to import than the small cases to compute).
BRUTE_FORCE_PAIRS = 2**22


def nearest(points: NDArray[np.float64], targets: NDArray[np.float64]) -> NDArray[np.float64]:
    """Distance from every point ``(k, 2)`` to the nearest target ``(l, 2)``."""
    if len(points) == 0:
        return np.zeros(0)
    if len(points) * len(targets) > BRUTE_FORCE_PAIRS:
        from scipy.spatial import cKDTree

        dist, _ = cKDTree(targets).query(points)
        return np.asarray(dist, dtype=float)
    step = max(1, BRUTE_FORCE_PAIRS // (16 * max(len(targets), 1)))
    return np.concatenate([
        np.sqrt(((points[i:i + step, None, :] - targets[None, :, :]) ** 2).sum(-1)).min(1)
        for i in range(0, len(points), step)
    ])


def area_distances(
    grid: Any, starts: NDArray[np.float64], goals: NDArray[np.float64], m: int, f: int
) -> list[NDArray[np.float64]]:
    """A lower bound of the distance every robot drives in each area, metres.

    Area 0 runs from the starts to a subarea of area 0 that can hold the team (the meeting
    place is one of them, eq. 9), area k from such a subarea of area k - 1 to one of area k,
    the last area to the goals; a path is at least the straight line between its ends. Goals
    not chosen yet (``team.goals = "robust"``, an empty ``goals``) lie somewhere in the last
    area: its bound is 0.
    """
    n = len(starts)
    meet = [grid.centres[c] for c in _meeting_cells(grid, m, f, n)]
    if any(len(c) == 0 for c in meet):
        return []  # an area that cannot hold the team is reported by its own check
    out = []
    for area in range(m):
        ends = meet[area] if area < m - 1 else None
        if ends is None and len(goals) == 0:
            d = np.zeros(n)
        elif area == 0 and ends is None:
            d = np.linalg.norm(starts - goals, axis=1)
        elif area == 0:
            d = nearest(starts, ends)
        elif ends is None:
            d = nearest(goals, meet[area - 1])
        else:
            d = np.full(n, float(nearest(meet[area - 1], ends).min()))
        out.append(d)
    return out


def check_area_time(
    sc: Any, grid: Any, starts: NDArray[np.float64], goals: NDArray[np.float64], out: Any
) -> None:
    """Refuse a per-area time limit or travel budget that the robots cannot meet.

    ``motion.max_area_time``: a robot that needs longer than it to reach its meeting place at
    ``team.speed`` times out in every mission (:func:`rmipp.sim.physics.control.drive`);
    ``planning.budget``: a budget below the sum of the shortest start-to-goal lengths makes the
    planner refuse the area (paper eq. 10, :func:`rmipp.planning.paths.plan_team`). Both are
    checked against :func:`area_distances`, a lower bound: what is refused cannot work.
    """
    planning, motion, speed = sc.planning, sc.motion, sc.team.speed
    reads = ("world", "team.n", "team.starts", "team.goals", "planning.areas",
             "planning.subareas")
    if not out.can(*reads):
        return
    try:
        dists = area_distances(grid, starts, goals, planning.areas, planning.subareas)
    except ValueError:
        return  # the subareas do not fit: reported by the subarea check
    for area, d in enumerate(dists):
        k = int(np.argmax(d))
        need = max(float(d[k]) - motion.arrival_tolerance, 0.0)
        limit = motion.max_area_time
        if speed >= MIN_CONTROLLER_SPEED and need / speed > limit:
            out.add(
                "motion.max_area_time",
                f"{number(limit)} s per area is too short: robot {k} must drive at least "
                f"{need:.3g} m in area {area}, {need / speed:.3g} s at team.speed = "
                f"{number(speed)} m/s; expected at least {math.ceil(need / speed)} s (or a "
                f"higher team.speed)", *reads, "team.speed", "motion.arrival_tolerance",
            )
            return
        total = float(d.sum())
        if np.isfinite(planning.budget) and total > planning.budget:
            out.add(
                "planning.budget",
                f"{number(planning.budget)} m per area is below {total:.3g} m, what the {len(d)} "
                f"robots must drive at least in area {area} (straight lines to the meeting "
                f"subareas); expected at least {math.ceil(total)} m, or 0 for no budget",
                *reads,
            )
            return


def minimum_area_time(scenario: Any) -> float:
    """The shortest ``motion.max_area_time`` (seconds) that :func:`check_area_time` accepts for
    a loaded scenario: the longest straight-line drive of any robot in any area at
    ``team.speed``, less the arrival tolerance."""
    dists = area_distances(
        scenario.grid(), np.asarray(scenario.team.start_positions),
        np.asarray(scenario.team.goal_positions), scenario.planning.areas,
        scenario.planning.subareas,
    )
    tol = scenario.motion.arrival_tolerance
    need = max((max(float(d.max()) - tol, 0.0) for d in dists), default=0.0)
    return need / scenario.team.speed


def scenario_memory(scenario: Any) -> int:
    """Predicted peak memory of a mission of ``scenario``, bytes (:func:`estimate_memory` with
    its gain approximation)."""
    nx, ny = scenario.world.grid_size
    cells = nx * ny
    gains = "local" if scenario.planning.local_gains(cells) else "exact"
    return estimate_memory(cells, scenario.team.n, scenario.field.features, gains=gains)["total"]
