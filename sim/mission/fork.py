"""The first area of a mission, shared by the runs of one seed that differ only in the rule.

Resilient (R) and non-resilient (NR) runs of one seed (paper Table I) are the same mission until
the first meeting: the consensus rule is read for the first time there (Algorithm 1, line 12),
so the field, the pilot readings, the first area's plans, drives, readings and GP fits (lines
13-17 and 11) are identical, draw for draw. A Monte Carlo worker runs the rules of a seed one
after the other (:func:`rmipp.sim.experiments.runner.execute_seed`): the first run keeps a deep
copy of its :class:`~rmipp.sim.mission.state.MissionState` just before the first meeting
(:func:`save`) and the next one continues from a copy of it (:func:`restore`) instead of
recomputing it, about a third of the online work of a three-area mission. The numbers are those
of a run from the start, bit for bit (``tests/sim/mission/test_fork.py`` compares them); the
resumed run's ``timings`` repeat the shared stages as the first run measured them.

Only unobserved kinematic missions fork (no listening observer, progress or step callback, which
would miss the shared stages; a PyBullet world with robots in it cannot be copied). The frozen
:class:`~rmipp.sim.mission.state.Offline` record (world products, field, truth, seeds) is shared,
not copied: the resumed run takes it with its own scenario and rule. The kinematic robots move
into a new :class:`~rmipp.sim.physics.world.World` (its own PyBullet client, for the radio's ray
casts) whose clock is set to the saved one. One state is kept per process (the last saved),
keyed by the whole scenario except ``consensus.rule`` and by the seed.
"""

from __future__ import annotations

import copy
import dataclasses
import json
from dataclasses import dataclass
from typing import Any

from rmipp.sim.mission.report import Reporter
from rmipp.sim.mission.scenario import Scenario, scenario_to_dict
from rmipp.sim.mission.setup import new_world
from rmipp.sim.mission.state import MissionState, Offline

__all__ = ["Saved", "can_fork", "clear", "fork_key", "restore", "save", "saved"]


class _WorldSlot:
    """Stands in the saved state for the mission's World (which holds a PyBullet client)."""


@dataclass(frozen=True)
class Saved:
    """A saved first area: its key, the run's offline record, a copy of its state (whose
    ``world`` is a placeholder) and the world's clock (steps)."""

    key: str
    offline: Offline
    state: MissionState
    steps: int


#: The last saved first area, or empty.
_SLOT: list[Saved] = []


def fork_key(scenario: Scenario, seed: int) -> str:
    """The scenario without its consensus rule, and the seed."""
    data = scenario_to_dict(scenario)
    data["consensus"] = {**data["consensus"], "rule": "wmsr"}
    return json.dumps([data, int(seed)], sort_keys=True, default=str)


def can_fork(scenario: Scenario, report: Reporter) -> bool:
    """Whether a run of ``scenario`` reporting to ``report`` may save or resume a first area
    (module doc)."""
    return (
        scenario.motion.backend == "kinematic"
        and report.silent
        and scenario.planning.areas > 1
    )


def _shared(offline: Offline) -> dict[int, Any]:
    """A deepcopy memo that maps the offline record and everything it holds to themselves."""
    memo: dict[int, Any] = {id(offline): offline, id(offline.world): offline.world}
    for record in (offline, offline.world):
        for f in dataclasses.fields(record):
            value = getattr(record, f.name)
            memo[id(value)] = value
    return memo


def save(offline: Offline, state: MissionState) -> None:
    """Keep a copy of ``state`` (just before its first meeting) for the next rule."""
    memo = _shared(offline)
    memo[id(state.world)] = _WorldSlot()
    kept = copy.deepcopy(state, memo)
    _SLOT[:] = [Saved(fork_key(offline.scenario, offline.seed), offline, kept, state.world.steps)]


def restore(scenario: Scenario, seed: int, rule: str) -> tuple[Offline, MissionState] | None:
    """The saved first area of ``scenario`` and ``seed``, for a run with ``rule``.

    Returns the saved offline record with the caller's scenario and rule, and a copy of the
    saved state in a new world (its robots attached, its clock that of the saved world); None
    when no first area of this scenario and seed is saved.
    """
    if not _SLOT or _SLOT[0].key != fork_key(scenario, seed):
        return None
    slot = _SLOT[0]
    world = new_world(scenario)
    world.step(slot.steps)  # no robot attached yet: only the clock moves
    memo = _shared(slot.offline)
    memo[id(slot.state.world)] = world
    state = copy.deepcopy(slot.state, memo)
    for driver in state.drivers:
        world.attach(driver)
    return dataclasses.replace(slot.offline, scenario=scenario, rule=rule), state


def saved() -> Saved | None:
    """The saved first area, if any (for tests and diagnostics)."""
    return _SLOT[0] if _SLOT else None


def clear() -> None:
    """Forget the saved first area."""
    _SLOT.clear()
