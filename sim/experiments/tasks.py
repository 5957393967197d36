"""One Monte Carlo task: a mission of a scenario, seed and rule, turned into a results line.

A task is a picklable function of (scenario as plain data, seed, rule) that returns the run's
record and its stage timings (:data:`TaskFunction`; the default :func:`run_task` runs
:func:`rmipp.sim.mission.loop.run_mission`); :func:`execute` turns its outcome, or its exception,
into the deterministic results line and the wall-clock record (:mod:`rmipp.sim.experiments.runner`).
"""

from __future__ import annotations

import json
import math
import os
import time
import traceback
from collections.abc import Callable, Mapping
from typing import Any

from rmipp.sim.mission.scenario import Scenario, parse_scenario
from rmipp.sim.threads import set_single_thread_environment

__all__ = ["TaskFunction", "execute", "jsonable", "line_key", "parsed", "run_task"]

TaskFunction = Callable[[Mapping[str, Any], int, str], tuple[dict[str, Any], dict[str, float]]]


def jsonable(obj: Any) -> Any:
    """``obj`` with NaN as ``None`` and infinities as ``"inf"`` / ``"-inf"`` (strict JSON)."""
    if isinstance(obj, float) and not math.isfinite(obj):
        return None if math.isnan(obj) else ("inf" if obj > 0 else "-inf")
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [jsonable(v) for v in obj]
    return obj


#: The last scenario parsed in this process, by its canonical JSON (see :func:`parsed`).
_PARSED: dict[str, Scenario] = {}


def parsed(scenario: Mapping[str, Any]) -> Scenario:
    """The :class:`Scenario` of plain data, parsed once for the runs that share it.

    The runs of a seed (its rules), and the seeds a worker runs one after the other, carry the
    same scenario data: the last parse of this process is kept (a scenario is immutable), so
    that validation, with its reachability search, runs once rather than once per run.
    """
    key = json.dumps(scenario, sort_keys=True, default=str)
    found = _PARSED.get(key)
    if found is None:
        found = parse_scenario(scenario, source=f"<experiment {scenario.get('name', '?')}>")
        _PARSED.clear()
        _PARSED[key] = found
    return found


def run_task(
    scenario: Mapping[str, Any], seed: int, rule: str
) -> tuple[dict[str, Any], dict[str, float]]:
    """Run one mission: ``(MissionResult.numbers(), timings)``.

    The scenario arrives as plain data (picklable, identical on every executor). No observer
    listens, so no map or other observer-only product is computed.
    """
    from rmipp.sim.mission.loop import run_mission  # heavy imports stay in the worker

    result = run_mission(parsed(scenario), seed=seed, rule=rule)
    return result.numbers(), dict(result.timings)


def line_key(seed: int, rule: str) -> str:
    """The key of a (seed, rule) run in the results file."""
    return f"{int(seed)}/{rule}"


def execute(
    task: TaskFunction, scenario: Mapping[str, Any], seed: int, rule: str
) -> tuple[dict[str, Any], dict[str, Any]]:
    """Run ``task`` and turn its outcome, or its exception, into a results line.

    Returns ``(line, timing)``: the deterministic results line and the wall-clock record.
    """
    set_single_thread_environment()
    start = time.perf_counter()
    line: dict[str, Any] = {
        "key": line_key(seed, rule),
        "scenario": scenario.get("name"),
        "seed": int(seed),
        "rule": rule,
    }
    stages: dict[str, float] = {}
    try:
        record, stages = task(scenario, seed, rule)
        line |= {"status": "ok", "record": jsonable(record)}
    except Exception as exc:  # a failing run is recorded and the experiment goes on
        line |= {
            "status": "error",
            "error": f"{type(exc).__name__}: {exc}",
            "traceback": "".join(traceback.format_exception(exc)),
        }
    timing = {
        "key": line["key"],
        "seconds": time.perf_counter() - start,
        "stages": stages,
        "pid": os.getpid(),
    }
    return line, timing
