"""Checks across keys: team size against F, attackers against the team, the grid against the
world size, starts and goals against the obstacles, meeting subareas against the team,
connectivity of the free space."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rmipp.sim.mission.scenario.checks import (
    Point,
    Report,
    _num,
)
from rmipp.sim.mission.scenario.faults import check_faults
from rmipp.sim.mission.scenario.feasibility import (
    check_area_time,
    check_limits,
    check_reachable,
    check_resources,
    estimate_memory,
    memory_limit,
)
from rmipp.sim.mission.scenario.planning import LOCAL_ABOVE_CELLS
from rmipp.sim.mission.scenario.workload import check_work
from rmipp.sim.mission.scenario.world import (
    WorldConfig,
    _blocked,
    _cell_centres,
    _grid,
    _points_blocked,
)


def _spread(free_rows: NDArray[np.intp], n: int) -> list[int]:
    """n of the free rows, one from the middle of each of n equal shares."""
    m = len(free_rows)
    return [int(free_rows[min(m - 1, int((k + 0.5) * m / n))]) for k in range(n)]


def _whole_cells(length: float, cell: float) -> bool:
    ratio = length / cell
    return round(ratio) >= 1 and abs(ratio - round(ratio)) <= 1e-9 * max(1.0, ratio)


def _check_exact_gains(
    cells: int, n: int | None, features: int | None, gains: str | None, report: Report
) -> bool:
    """``gain_approximation = "exact"`` above the "auto" limit keeps N x N priors: refuse it
    when they would not fit (the resource check counted the local gains there)."""
    if gains != "exact" or cells <= LOCAL_ABOVE_CELLS:
        return True
    est = estimate_memory(cells, n or 2, features or 1, gains="exact")
    limit = memory_limit()
    if est["total"] <= limit:
        return True
    report(
        "planning.gain_approximation",
        f"'exact' keeps {(n or 2) + 4} dense {cells} x {cells} matrices "
        f"({est['matrices'] / 1024**3:.3g} GiB) above the memory limit "
        f"{limit / 1024**3:.3g} GiB; expected 'local' or 'auto' for {cells} cells",
    )
    return False


def _cross_check(tables: dict[str, dict[str, Any]], report: Report) -> dict[str, Any]:
    """Checks that involve several keys; returns the derived team fields."""
    world, team, attack = tables["world"], tables["team"], tables["attack"]
    planning, consensus = tables["planning"], tables["consensus"]
    derived: dict[str, Any] = {}

    n = team.get("n")
    f_total = consensus.get("F")
    if n is not None and f_total is not None and n < 2 * f_total + 1:
        report(
            "consensus.F",
            f"F = {f_total} is too large for a team of team.n = {n}: (F+1, F+1)-robustness "
            f"needs r = {f_total + 1} in-neighbours from outside any set, which a graph on n "
            f"nodes can only give when n >= 2F + 1 = {2 * f_total + 1}",
        )
    if "robots" in attack and n is not None:
        for i, r in enumerate(attack["robots"]):
            if r >= n:
                report(
                    f"attack.robots[{i}]",
                    f"robot index {r} is out of range for team.n = {n} (expected 0..{n - 1})",
                )
    beyond = attack.get("beyond_tolerance", False) is True
    count = attack.get("count")
    if count is not None and n is not None and count > n:
        report("attack.count", f"{count} attackers drawn from a team of team.n = {n}")
    for key, many in (("robots", len(attack.get("robots", ()))), ("count", count)):
        if key in attack and many is not None and f_total is not None and many > f_total:
            if beyond:
                continue
            report(
                f"attack.{key}",
                f"{many} attackers but consensus.F = {f_total}: W-MSR with "
                f"(F+1, F+1)-robust meetings tolerates at most F attackers; raise consensus.F, "
                f"remove attackers or set attack.beyond_tolerance = true",
            )

    redundancy = planning.get("redundancy", 1)
    if n is not None and redundancy > n:
        report("planning.redundancy",
               f"redundancy = {redundancy} robots per region but team.n = {n} (expected <= n)")
    if redundancy > 1 and math.isfinite(planning.get("budget", math.inf)):
        report("planning.redundancy",
               f"redundancy = {redundancy} needs an unlimited planning.budget (got "
               f"{_num(planning['budget'])} m): the squads' shared paths are not budgeted")

    check_limits(tables, report)
    check_faults(tables["faults"], n, planning.get("areas"), report)
    motion = tables["motion"]
    if (
        "control_rate" in motion
        and "time_step" in motion
        and 1.0 / motion["control_rate"] < motion["time_step"] * (1 - 1e-9)
    ):
        report(
            "motion.control_rate",
            f"control period 1/{_num(motion['control_rate'])} s is shorter than "
            f"motion.time_step = {_num(motion['time_step'])} s; expected control_rate <= "
            f"{_num(1.0 / motion['time_step'])} Hz",
        )
    radio = tables["radio"]
    if all(k in radio for k in ("tx_power", "path_loss_d0", "sensitivity")):
        margin = radio["tx_power"] - radio["path_loss_d0"] - radio["sensitivity"]
        if margin < 0:
            report(
                "radio.sensitivity",
                f"no link can form even at radio.d0: tx_power - path_loss_d0 = "
                f"{_num(radio['tx_power'] - radio['path_loss_d0'])} dBm is below the "
                f"sensitivity {_num(radio['sensitivity'])} dBm",
            )

    if not all(k in world for k in ("size", "cell_size", "clearance", "obstacles")):
        return derived
    width, height = world["size"]
    cell = world["cell_size"]
    grid_ok = True
    for axis, length in (("width", width), ("height", height)):
        if not _whole_cells(length, cell):
            report(
                "world.size",
                f"{axis} {_num(length)} m is not a whole number (>= 1) of cells of "
                f"world.cell_size = {_num(cell)} m",
            )
            grid_ok = False
    for i, box in enumerate(world["obstacles"]):
        corners = box.to_box().corners()
        if (
            corners[:, 0].max() <= 0
            or corners[:, 0].min() >= width
            or corners[:, 1].max() <= 0
            or corners[:, 1].min() >= height
        ):
            report(
                f"world.obstacles[{i}]", f"lies entirely outside the {width:g} x {height:g} m world"
            )
    if not grid_ok:
        return derived
    cells = round(width / cell) * round(height / cell)
    if not check_resources(cells, n, tables["field"].get("features"), cell, report):
        return derived
    if not _check_exact_gains(cells, n, tables["field"].get("features"),
                              planning.get("gain_approximation"), report):
        return derived
    if not check_work(cells, tables, report):
        return derived
    wc = WorldConfig(**world)
    blocked = _blocked(wc)
    nx = wc.grid_size[0]
    if blocked.all():
        report("world.obstacles", "every cell is blocked; expected some free space")
        return derived

    if n is not None:
        for key, column, name in (("starts", 0, "left"), ("goals", nx - 1, "right")):
            if key not in team:
                continue
            spec = team[key]
            if isinstance(spec, str):
                free_rows = np.flatnonzero(~blocked[:, column])
                if len(free_rows) < n:
                    report(
                        f"team.{key}",
                        f"{spec!r} needs team.n = {n} free cells in the {name} column, only "
                        f"{len(free_rows)} are free",
                    )
                    continue
                centres = _cell_centres(wc)
                rows = _spread(free_rows, n)
                derived[f"{key[:-1]}_positions"] = tuple(
                    (float(centres[j, column, 0]), float(centres[j, column, 1])) for j in rows
                )
            elif _check_positions(spec, f"team.{key}", n, wc, blocked, report):
                derived[f"{key[:-1]}_positions"] = tuple(spec)

    if "areas" in planning and planning["areas"] > nx:
        report(
            "planning.areas",
            f"{planning['areas']} areas cannot be cut from {nx} cell columns; expected at most "
            f"{nx}",
        )
    elif n is not None and "areas" in planning and "subareas" in planning:
        _check_subareas(wc, blocked, planning["areas"], planning["subareas"], n, report)

    if {"start_positions", "goal_positions"} <= derived.keys():
        _check_connected(wc, blocked, derived, report)
        if "areas" in planning and planning["areas"] <= nx:
            check_area_time(_grid(wc, blocked), np.asarray(derived["start_positions"]),
                            np.asarray(derived["goal_positions"]), tables, report)

    knowledge = tables["knowledge"]
    free = int((~blocked).sum())
    if "pilot_measurements" in knowledge and knowledge["pilot_measurements"] > free:
        report(
            "knowledge.pilot_measurements",
            f"{knowledge['pilot_measurements']} measurements at distinct cells but only {free} "
            "cells are free",
        )
    return derived


def _cell_of(point: Point, world: WorldConfig) -> tuple[int, int]:
    nx, ny = world.grid_size
    i = min(nx - 1, int(point[0] // world.cell_size))
    j = min(ny - 1, int(point[1] // world.cell_size))
    return (j, i)


def _check_positions(
    points: tuple[Point, ...],
    key: str,
    n: int,
    world: WorldConfig,
    blocked: NDArray[np.bool_],
    report: Report,
) -> bool:
    ok = True
    if len(points) != n:
        report(key, f"expected team.n = {n} positions, got {len(points)}")
        ok = False
    width, height = world.size
    seen: dict[tuple[int, int], int] = {}
    for k, p in enumerate(points):
        where = f"{key}[{k}]"
        if not (0.0 <= p[0] <= width and 0.0 <= p[1] <= height):
            report(
                where,
                f"position [{_num(p[0])}, {_num(p[1])}] is outside the world "
                f"[0, {_num(width)}] x [0, {_num(height)}]",
            )
            ok = False
            continue
        inside = _points_blocked(np.asarray([p]), world.obstacles, world.clearance)[0]
        cell = _cell_of(p, world)
        if inside or blocked[cell]:
            report(
                where,
                f"position [{_num(p[0])}, {_num(p[1])}] is inside an obstacle (or within "
                f"world.clearance = {_num(world.clearance)} m of one, or in a blocked cell)",
            )
            ok = False
        elif cell in seen:
            report(where, f"position shares a grid cell with {key}[{seen[cell]}]")
            ok = False
        else:
            seen[cell] = k
    return ok


def _area_columns(nx: int, m: int) -> list[range]:
    """Columns of each of m near-equal areas, left to right."""
    edges = [round(k * nx / m) for k in range(m + 1)]
    return [range(edges[k], edges[k + 1]) for k in range(m)]


def _check_subareas(
    world: WorldConfig,
    blocked: NDArray[np.bool_],
    m: int,
    f: int,
    n: int,
    report: Report,
) -> None:
    """Every meeting area (all areas but the last) needs a subarea that can hold n robots.

    A subarea with fewer than n free cells is never chosen for a meeting (planning.meetings
    marks it infeasible); an area none of whose subareas can hold the team cannot meet at all.
    """
    grid = _grid(world, blocked)
    for area in range(m - 1):
        try:
            blocks = grid.subareas(area, f, m=m, free_only=True)
        except ValueError as exc:
            report("planning.subareas", f"area {area}: {exc}; expected fewer subareas")
            return
        largest = max(len(cells) for cells in blocks)
        if largest < n:
            report(
                "planning.subareas",
                f"no subarea of area {area} can hold team.n = {n} robots (the largest has "
                f"{largest} free cells): the team cannot meet there (use fewer subareas or "
                f"move the obstacles)",
            )


def _check_connected(
    world: WorldConfig,
    blocked: NDArray[np.bool_],
    derived: dict[str, Any],
    report: Report,
) -> None:
    """Every goal must be reachable from every start in the grid's motion graph, and so must
    every free cell (the candidates of every area and every meeting subarea)."""
    grid = _grid(world, blocked)
    starts = grid.index_of(np.asarray(derived["start_positions"]))
    goals = grid.index_of(np.asarray(derived["goal_positions"]))
    for k, cell in enumerate(starts):
        reach = grid.reachable([int(cell)])
        unreachable = [g for g, goal in enumerate(goals) if not reach[goal]]
        if unreachable:
            report(
                "world.obstacles",
                f"the obstacles cut the free space into pieces: no path from start {k} to "
                f"goal(s) {unreachable}; expected a connected grid (leave a gap)",
            )
            return
    check_reachable(grid, blocked, starts, report)
