"""The first area of a mission, shared by the runs of one seed that differ only in the rule.

Resilient (R) and non-resilient (NR) runs of one seed (paper Table I) are the same mission until
the first meeting: the consensus rule is read for the first time there (Algorithm 1, line 12),
so the field, the pilot readings, the first area's plans, drives, readings and GP fits (lines
13-17 and 11) are identical, draw for draw. A Monte Carlo worker runs the rules of a seed one
after the other (:func:`rmipp.sim.experiments.runner.execute_seed`): the first run keeps a deep
copy of its state just before the first meeting (:func:`save`) and the next one continues from a
copy of it (:func:`restore`) instead of recomputing it, about a third of the online work of a
three-area mission. The numbers are those of a run from the start, bit for bit
(``tests/sim/mission/test_fork.py`` compares them); the resumed run's ``timings`` repeat the
shared stages as the first run measured them.

Only unobserved kinematic missions fork (no observer, progress or step callback, which would
miss the shared stages; a PyBullet world with robots in it cannot be copied). The read-only
offline products (grid, distances, communication map, meeting plan, scenario) are shared, not
copied; the kinematic robots move into a new :class:`~rmipp.sim.physics.world.World` (its own
PyBullet client, for the radio's ray casts) whose clock is set to the saved one. One state is
kept per process (the last saved), keyed by the whole scenario except ``consensus.rule`` and by
the seed.
"""

from __future__ import annotations

import copy
import dataclasses
import json
from typing import Any

from rmipp.sim.mission.observer import NullObserver
from rmipp.sim.mission.scenario import scenario_to_dict
from rmipp.sim.physics.world import World

__all__ = ["can_fork", "clear", "fork_key", "restore", "save"]

#: (key, state, world placeholder) of the last saved first area, or empty.
_SLOT: list[tuple[str, dict[str, Any], _WorldSlot]] = []

#: Mission attributes shared between the runs (read-only offline products and the run's own
#: connections to the outside), never copied.
_SHARED = ("sc", "grid", "cell_sqdist", "comm", "plan", "areas", "free", "boxes", "field",
           "obs", "progress", "on_step")
#: The resumed run's own: its rule, scenario (the same but for the rule), observer, callbacks.
_OWN = ("rule", "sc", "obs", "progress", "on_step")
#: Memos rebuilt on demand rather than copied.
_DROPPED = ("_covariances",)


class _WorldSlot:
    """Stands in the saved state for the mission's World (which holds a PyBullet client)."""

    def __init__(self, steps: int) -> None:
        self.steps = steps


def fork_key(scenario: Any, seed: int) -> str:
    """The scenario without its consensus rule, and the seed."""
    neutral = dataclasses.replace(
        scenario, consensus=dataclasses.replace(scenario.consensus, rule="wmsr")
    )
    return json.dumps([scenario_to_dict(neutral), int(seed)], sort_keys=True, default=str)


def can_fork(mission: Any) -> bool:
    """Whether ``mission`` may save or resume a first area (module doc)."""
    return (
        mission.sc.motion.backend == "kinematic"
        and type(mission.obs) is NullObserver
        and mission.quiet
        and mission.on_step is None
        and mission.sc.planning.areas > 1
    )


def _shared_memo(state: dict[str, Any]) -> dict[int, Any]:
    """A deepcopy memo that maps the shared attributes of ``state`` to themselves."""
    return {id(state[name]): state[name] for name in _SHARED if name in state}


def save(mission: Any) -> None:
    """Keep a copy of ``mission``'s state (just before its first meeting) for the next rule."""
    state = {k: v for k, v in vars(mission).items() if k not in _DROPPED}
    slot = _WorldSlot(mission.world.steps)
    memo = _shared_memo(state)
    memo[id(mission.world)] = slot
    _SLOT[:] = [(fork_key(mission.sc, mission.seed), copy.deepcopy(state, memo), slot)]


def restore(mission: Any) -> bool:
    """Put the saved first area of ``mission``'s scenario and seed into ``mission``.

    Returns False (and changes nothing) when none is saved. The mission's rule, scenario,
    observer and callbacks stay its own.
    """
    if not _SLOT or _SLOT[0][0] != fork_key(mission.sc, mission.seed):
        return False
    _, saved, slot = _SLOT[0]
    sc = mission.sc
    boxes = [o.to_box() for o in sc.world.obstacles]
    world = World(boxes, size=tuple(sc.world.size), time_step=sc.motion.time_step)
    world.step(slot.steps)  # no robot attached yet: only the clock moves
    memo = _shared_memo(saved)
    memo[id(slot)] = world
    state = copy.deepcopy(saved, memo)
    own = {name: getattr(mission, name) for name in _OWN}
    vars(mission).update(state)
    vars(mission).update(own)
    mission._covariances = {}
    for driver in mission.drivers:
        world.attach(driver)
    return True


def clear() -> None:
    """Forget the saved first area."""
    _SLOT.clear()
