"""Checks across keys, run by :class:`~rmipp.sim.mission.scenario.schema.Scenario`'s model
validator once every key is valid on its own: the team size against F, the attackers against
the team, the faults against the team and the plan, the controller and radio limits, the grid
against the world size, memory, starts and goals against the obstacles, meeting subareas against
the team, connectivity of the free space, time and travel per area.

Every problem names the keys its check read (:class:`Findings`). When some keys of a file are
invalid the loader validates again with those keys at their defaults and tells the checks which
keys they were: a check that reads one of them is skipped, so that a problem is never reported
about a value the file does not hold (the loader reports what is wrong with the key itself).
"""

import math
from collections.abc import Collection
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rmipp.sim.mission.scenario import feasibility
from rmipp.sim.mission.scenario.occupancy import (
    blocked_cells,
    cell_centres,
    make_grid,
    points_blocked,
)
from rmipp.sim.mission.scenario.values import Point, number
from rmipp.sim.mission.scenario.world import WorldConfig


def overlaps(key: str, other: str) -> bool:
    """Whether two dotted keys name the same value or one holds the other
    (``"world"`` and ``"world.obstacles[2].centre"``)."""
    short, long = sorted((key, other), key=len)
    return long == short or long.startswith((f"{short}.", f"{short}["))


@dataclass
class Findings:
    """The problems found so far, each with the keys its check read.

    Attributes
    ----------
    invalid : collection of str
        Dotted keys whose values are not the file's (they were invalid): checks reading them
        are skipped.
    problems : list of (key, message)
    """

    invalid: Collection[str] = ()
    problems: list[tuple[str, str]] = field(default_factory=list)

    def can(self, *reads: str) -> bool:
        """Whether a check reading these keys may run (none of them is invalid)."""
        return not any(overlaps(r, bad) for r in reads for bad in self.invalid)

    def add(self, key: str, message: str, *reads: str) -> None:
        """Report a problem at ``key`` by a check that read ``key`` and ``reads``."""
        if self.can(key, *reads):
            self.problems.append((key, message))


def check_settings(sc: Any, out: Findings) -> None:
    """Checks without the grid: team size against F, attackers, faults, controller and radio
    limits."""
    n, f_total = sc.team.n, sc.consensus.F
    if n < 2 * f_total + 1:
        out.add("consensus.F", f"F = {f_total} is too large for a team of team.n = {n}: "
                f"(F+1, F+1)-robustness needs r = {f_total + 1} in-neighbours from outside any "
                f"set, which a graph on n nodes can only give when n >= 2F + 1 = "
                f"{2 * f_total + 1}", "team.n")
    _check_attackers(sc.attack, n, f_total, out)
    _check_faults(sc.faults, n, sc.planning.areas, out)
    _check_redundancy(sc.planning, n, out)
    feasibility.check_limits(sc, out)
    motion = sc.motion
    if 1.0 / motion.control_rate < motion.time_step * (1 - 1e-9):
        out.add("motion.control_rate", f"control period 1/{number(motion.control_rate)} s is "
                f"shorter than motion.time_step = {number(motion.time_step)} s; expected "
                f"control_rate <= {number(1.0 / motion.time_step)} Hz", "motion.time_step")
    radio = sc.radio
    if radio.tx_power - radio.path_loss_d0 - radio.sensitivity < 0:
        out.add("radio.sensitivity", f"no link can form even at radio.d0: tx_power - "
                f"path_loss_d0 = {number(radio.tx_power - radio.path_loss_d0)} dBm is below the "
                f"sensitivity {number(radio.sensitivity)} dBm", "radio.tx_power",
                "radio.path_loss_d0")


def _check_attackers(attack: Any, n: int, f_total: int, out: Findings) -> None:
    for i, r in enumerate(attack.robots):
        if r >= n:
            out.add(f"attack.robots[{i}]", f"robot index {r} is out of range for team.n = {n} "
                    f"(expected 0..{n - 1})", "team.n")
    if attack.count is not None and attack.count > n:
        out.add("attack.count", f"{attack.count} attackers drawn from a team of team.n = {n}",
                "team.n")
    if attack.beyond_tolerance:
        return
    for key, many in (("robots", len(attack.robots)), ("count", attack.count)):
        if many is not None and many > f_total:
            out.add(f"attack.{key}", f"{many} attackers but consensus.F = {f_total}: W-MSR "
                    f"with (F+1, F+1)-robust meetings tolerates at most F attackers; raise "
                    f"consensus.F, remove attackers or set attack.beyond_tolerance = true",
                    "consensus.F", "attack.beyond_tolerance")


def _check_redundancy(planning: Any, n: int, out: Findings) -> None:
    k = planning.redundancy
    if k > n:
        out.add("planning.redundancy",
                f"redundancy = {k} robots per region but team.n = {n} (expected <= n)", "team.n")
    if k > 1 and math.isfinite(planning.budget):
        out.add("planning.redundancy",
                f"redundancy = {k} needs an unlimited planning.budget (got "
                f"{number(planning.budget)} m): the squads' shared paths are not budgeted",
                "planning.budget")
    if k > 1 and planning.planner != "paper":
        out.add("planning.redundancy",
                f"redundancy = {k} squads the paper planner's paths; planner = "
                f"{planning.planner!r} plans its own (expected planner = 'paper' or "
                "redundancy = 1)", "planning.planner")


def _check_faults(faults: Any, n: int, areas: int, out: Findings) -> None:
    """Robots within the team, meetings and areas within the plan, no robot failing twice, no
    meeting blacked out twice."""
    for kind in ("failures", "stuck"):
        for i, entry in enumerate(getattr(faults, kind)):
            if entry.robot >= n:
                out.add(f"faults.{kind}[{i}].robot", f"robot index {entry.robot} is out of "
                        f"range for team.n = {n} (expected 0..{n - 1})", "team.n")
    for kind, attr in (("blackouts", "meeting"), ("stuck", "area")):
        for i, entry in enumerate(getattr(faults, kind)):
            if getattr(entry, attr) >= areas:
                out.add(f"faults.{kind}[{i}].{attr}", f"{attr} {getattr(entry, attr)} is out "
                        f"of range for planning.areas = {areas} (expected 0..{areas - 1})",
                        "planning.areas")
    for kind, attr in (("failures", "robot"), ("blackouts", "meeting")):
        seen: dict[int, int] = {}
        for i, entry in enumerate(getattr(faults, kind)):
            v = getattr(entry, attr)
            if v in seen:
                out.add(f"faults.{kind}[{i}].{attr}", f"{attr} {v} is already listed in "
                        f"faults.{kind}[{seen[v]}]; expected one entry per {attr}",
                        f"faults.{kind}")
            seen.setdefault(v, i)


def _whole_cells(length: float, cell: float) -> bool:
    ratio = length / cell
    return round(ratio) >= 1 and abs(ratio - round(ratio)) <= 1e-9 * max(1.0, ratio)


def check_world(sc: Any, out: Findings) -> tuple[tuple[Point, ...], tuple[Point, ...]] | None:
    """Checks of the world and of the team in it; returns the resolved start and goal
    positions, or None when they could not be resolved."""
    world = sc.world
    if not out.can("world"):
        return None
    (width, height), cell = world.size, world.cell_size
    grid_ok = True
    for axis, length in (("width", width), ("height", height)):
        if not _whole_cells(length, cell):
            out.add("world.size", f"{axis} {number(length)} m is not a whole number (>= 1) of "
                    f"cells of world.cell_size = {number(cell)} m", "world.cell_size")
            grid_ok = False
    for i, box in enumerate(world.obstacles):
        corners = box.to_box().corners()
        if (corners[:, 0].max() <= 0 or corners[:, 0].min() >= width
                or corners[:, 1].max() <= 0 or corners[:, 1].min() >= height):
            out.add(f"world.obstacles[{i}]",
                    f"lies entirely outside the {width:g} x {height:g} m world", "world.size")
    if not grid_ok or not feasibility.check_memory(sc, out):
        return None
    blocked = blocked_cells(world)
    if blocked.all():
        out.add("world.obstacles", "every cell is blocked; expected some free space", "world")
        return None
    starts = _resolve(sc, "starts", 0, blocked, out)
    goals = _resolve(sc, "goals", world.grid_size[0] - 1, blocked, out)
    _check_areas(sc, blocked, out)
    if starts is not None and goals is not None:
        grid = make_grid(world, blocked)
        _check_connected(grid, blocked, starts, goals, out)
        if sc.planning.areas <= grid.nx:
            feasibility.check_area_time(sc, grid, np.asarray(starts), np.asarray(goals), out)
    free = int((~blocked).sum())
    pilots = sc.knowledge.pilot_measurements
    if pilots > free:
        out.add("knowledge.pilot_measurements", f"{pilots} measurements at distinct cells but "
                f"only {free} cells are free", "world")
    return None if starts is None or goals is None else (starts, goals)


def _spread(free_rows: NDArray[np.intp], n: int) -> list[int]:
    """n of the free rows, one from the middle of each of n equal shares."""
    m = len(free_rows)
    return [int(free_rows[min(m - 1, int((k + 0.5) * m / n))]) for k in range(n)]


def _resolve(
    sc: Any, key: str, column: int, blocked: NDArray[np.bool_], out: Findings
) -> tuple[Point, ...] | None:
    """The n positions of ``team.starts`` (or ``team.goals``): a named column spread over its
    free cells, or the explicit positions, checked."""
    n, spec = sc.team.n, getattr(sc.team, key)
    if not out.can("team.n", f"team.{key}"):
        return None
    if not isinstance(spec, str):
        return spec if _check_positions(spec, f"team.{key}", n, sc.world, blocked, out) else None
    if spec == "robust":  # chosen by a mission from the comm map (planning.goal_placement)
        return () if _check_last_area(sc, blocked, out) else None
    free_rows = np.flatnonzero(~blocked[:, column])
    if len(free_rows) < n:
        out.add(f"team.{key}", f"{spec!r} needs team.n = {n} free cells in the {spec} column, "
                f"only {len(free_rows)} are free", "team.n", "world")
        return None
    centres = cell_centres(sc.world)
    return tuple((float(centres[j, column, 0]), float(centres[j, column, 1]))
                 for j in _spread(free_rows, n))


def _check_last_area(sc: Any, blocked: NDArray[np.bool_], out: Findings) -> bool:
    """``team.goals = "robust"`` needs team.n free cells in the last area (every free cell is
    reachable from the starts: :func:`_check_connected`)."""
    n, m, nx = sc.team.n, sc.planning.areas, sc.world.grid_size[0]
    if not out.can("planning.areas") or m > nx:
        return True  # reported by the area check
    columns = np.array_split(np.arange(nx), m)[-1]  # planning.grid.Grid.area_columns
    free = int((~blocked[:, columns]).sum())
    if free < n:
        out.add("team.goals", f"'robust' places team.n = {n} robots on distinct free cells of "
                f"the last area, which has only {free}", "team.n", "planning.areas", "world")
        return False
    return True


def _check_positions(
    points: tuple[Point, ...], key: str, n: int, world: WorldConfig,
    blocked: NDArray[np.bool_], out: Findings,
) -> bool:
    problems = len(out.problems)
    if len(points) != n:
        out.add(key, f"expected team.n = {n} positions, got {len(points)}", "team.n")
    (width, height), (nx, ny) = world.size, world.grid_size
    seen: dict[tuple[int, int], int] = {}
    for k, (x, y) in enumerate(points):
        where = f"{key}[{k}]"
        if not (0.0 <= x <= width and 0.0 <= y <= height):
            out.add(where, f"position [{number(x)}, {number(y)}] is outside the world "
                    f"[0, {number(width)}] x [0, {number(height)}]", "world")
            continue
        cell = (min(ny - 1, int(y // world.cell_size)), min(nx - 1, int(x // world.cell_size)))
        inside = points_blocked(np.asarray([(x, y)]), world.obstacles, world.clearance)[0]
        if inside or blocked[cell]:
            out.add(where, f"position [{number(x)}, {number(y)}] is inside an obstacle (or within "
                    f"world.clearance = {number(world.clearance)} m of one, or in a blocked "
                    f"cell)", "world")
        elif cell in seen:
            out.add(where, f"position shares a grid cell with {key}[{seen[cell]}]", "world")
        else:
            seen[cell] = k
    return len(out.problems) == problems


def _check_areas(sc: Any, blocked: NDArray[np.bool_], out: Findings) -> None:
    """At most one area per cell column; every meeting area (all but the last) needs a subarea
    that can hold the team (planning.meetings never chooses one with fewer than n free
    cells)."""
    m, f, n = sc.planning.areas, sc.planning.subareas, sc.team.n
    nx = sc.world.grid_size[0]
    if m > nx:
        out.add("planning.areas", f"{m} areas cannot be cut from {nx} cell columns; expected "
                f"at most {nx}", "world")
        return
    if not out.can("planning.subareas", "team.n", "world"):
        return
    grid = make_grid(sc.world, blocked)
    for area in range(m - 1):
        try:
            blocks = grid.subareas(area, f, m=m, free_only=True)
        except ValueError as exc:
            out.add("planning.subareas", f"area {area}: {exc}; expected fewer subareas",
                    "planning.areas", "world")
            return
        largest = max(len(cells) for cells in blocks)
        if largest < n:
            out.add("planning.subareas", f"no subarea of area {area} can hold team.n = {n} "
                    f"robots (the largest has {largest} free cells): the team cannot meet "
                    f"there (use fewer subareas or move the obstacles)", "team.n", "world",
                    "planning.areas")


def _check_connected(
    grid: Any, blocked: NDArray[np.bool_], starts: tuple[Point, ...],
    goals: tuple[Point, ...], out: Findings,
) -> None:
    """Every goal must be reachable from every start in the grid's motion graph, and so must
    every free cell (the candidates of every area and every meeting subarea)."""
    start_cells = grid.index_of(np.asarray(starts))
    goal_cells = grid.index_of(np.asarray(goals, dtype=float).reshape(-1, 2))
    for k, cell in enumerate(start_cells):
        reach = grid.reachable([int(cell)])
        unreachable = [g for g, goal in enumerate(goal_cells) if not reach[goal]]
        if unreachable:
            out.add("world.obstacles", f"the obstacles cut the free space into pieces: no path "
                    f"from start {k} to goal(s) {unreachable}; expected a connected grid "
                    f"(leave a gap)", "world")
            return
    feasibility.check_reachable(grid, blocked, start_cells, out)
