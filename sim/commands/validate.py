"""``rmipp validate SCENARIO...``: check scenario files and list every problem in each.

Each file is loaded with :func:`sim.scenario.load_scenario`. A good file gets an ``ok`` line on
standard output (with a one-line summary of the scenario, the predicted computing time of its
dominant parts, :mod:`rmipp.sim.mission.scenario.workload`, and its predicted peak memory,
:mod:`rmipp.sim.mission.scenario.feasibility`); a bad one gets every problem found in it on
standard error, one per line, as ``FILE: KEY: PROBLEM``. A file is bad when it is invalid or
cannot fit in memory; a long one only beyond a limit asked for (``--max-hours``, or
``RMIPP_WORK_LIMIT_HOURS``). All files are checked even when an early one is bad; the exit code
is 2 when any file is bad (or missing), 0 otherwise. A directory argument stands for the
``*.toml`` files in it.

A good file may also get ``warning FILE: ...`` lines on standard output, which do not make it
bad: one per meeting whose probability of (F+1, F+1)-robust communication is near zero (at most
:data:`rmipp.sim.mission.outlook.WARN_BELOW`, 0.05) for its best candidate placement, or at the
fixed goals for the final meeting (:mod:`rmipp.sim.mission.outlook`: the true radio with the
walls counted in numpy and an exact upper bound of P_r from the in-degrees, so that validation
stays free of the physics engine and of the communication GPs' survey).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from rmipp import scenarios as shipped

if TYPE_CHECKING:  # the scenario stack loads when a command runs, not with the parser
    from rmipp.sim.mission.scenario import Scenario

__all__ = ["HELP", "NAME", "add_arguments", "add_work_limit", "check_file", "refuse_work", "run",
           "summary", "warnings"]

NAME = "validate"
HELP = "check scenario files and print every problem found in each"

#: Exit code when any file is bad (the CLI's usage-error code).
EXIT_BAD = 2


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "scenarios",
        nargs="+",
        type=Path,
        metavar="SCENARIO",
        help="scenario .toml files (a directory means every .toml file in it) or shipped names",
    )
    add_work_limit(parser)


def add_work_limit(parser: argparse.ArgumentParser) -> None:
    """``--max-hours``: refuse a scenario predicted to take longer (``validate`` and ``run``)."""
    parser.add_argument(
        "--max-hours", type=float, default=None, metavar="H",
        help="refuse a scenario whose predicted computing time is above H hours (default: "
        "RMIPP_WORK_LIMIT_HOURS if set, else no limit)",
    )


def refuse_work(scenario: Scenario, max_hours: float | None) -> None:
    """Raise :class:`~rmipp.sim.mission.scenario.ScenarioError` when ``scenario`` is predicted
    above the work limit asked for (:func:`~rmipp.sim.mission.scenario.workload.check_work`)."""
    from rmipp.sim.mission.scenario import ScenarioError
    from rmipp.sim.mission.scenario.workload import check_work

    line = check_work(scenario, max_hours)
    if line is not None:
        raise ScenarioError([line], scenario.source)


def summary(scenario: Scenario) -> str:
    """One line describing a scenario: world, team, attackers, areas and consensus."""
    width, height = scenario.world.size
    nx, ny = scenario.world.grid_size
    return (
        f"{scenario.name}: {width:g} x {height:g} m ({nx * ny} cells, "
        f"{len(scenario.world.obstacles)} obstacles), n = {scenario.team.n}, "
        f"F = {scenario.consensus.F}, attackers {list(scenario.attack.robots)}, "
        f"{scenario.planning.areas} areas x {scenario.planning.subareas} subareas, "
        f"{scenario.consensus.rule}, {scenario.motion.backend}"
    )


def check_file(path: Path, max_hours: float | None = None) -> tuple[Scenario | None, list[str]]:
    """Load ``path``; return the scenario (or None) and the problem lines (``FILE: ...``)."""
    from rmipp.sim.mission.scenario import ScenarioError, load_scenario

    try:
        scenario = load_scenario(path)
        refuse_work(scenario, max_hours)
        return scenario, []
    except ScenarioError as exc:
        return None, [f"{path}: {problem}" for problem in exc.problems]
    except (FileNotFoundError, IsADirectoryError, PermissionError) as exc:
        return None, [f"{path}: cannot read: {exc.strerror or exc}"]


def _expand(paths: list[Path]) -> list[Path]:
    from rmipp.sim.mission.scenario import list_scenarios

    out: list[Path] = []
    for path in paths:
        if path.is_dir():
            found = list_scenarios(path)
            out.extend(found if found else [path])
        elif not path.exists() and path.name in shipped.names():
            out.append(shipped.path(path.name))
        else:
            out.append(path)
    return out


def _predicted(scenario: Scenario) -> str:
    """``predicted work: comm map 1.2 s, ...; predicted memory: 230 MiB``."""
    from rmipp.sim.mission.scenario.feasibility import scenario_memory
    from rmipp.sim.mission.scenario.workload import estimate_work

    memory = scenario_memory(scenario) / 1024**2
    shown = f"{memory / 1024:.3g} GiB" if memory >= 1024 else f"{memory:.3g} MiB"
    return f"predicted work: {estimate_work(scenario).describe()}; predicted memory: {shown}"


def warnings(scenario: Scenario) -> list[str]:
    """The warning texts of a good scenario: meetings that can hardly be robust."""
    from rmipp.sim.mission.outlook import outlook_warnings

    return outlook_warnings(scenario)


def run(args: argparse.Namespace) -> int:
    from rmipp.sim.mission.scenario.workload import work_limit

    work_limit(args.max_hours)  # a bad limit is a usage error, before any file
    bad = 0
    for path in _expand(list(args.scenarios)):
        if path.is_dir():
            print(f"{path}: no .toml scenario files in this directory", file=sys.stderr)
            bad += 1
            continue
        scenario, problems = check_file(path, args.max_hours)
        if scenario is not None:
            print(f"ok {path}: {summary(scenario)}; {_predicted(scenario)}")
            for line in warnings(scenario):
                print(f"warning {path}: {line}")
            continue
        bad += 1
        for line in problems:
            print(line, file=sys.stderr)
    if bad:
        print(f"{bad} bad scenario file{'s' if bad != 1 else ''}", file=sys.stderr)
        return EXIT_BAD
    return 0
