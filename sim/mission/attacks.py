"""The false-data injections of a run's compromised robots (paper III-A, and a stealthier one).

``[attack] shape = "uniform"`` (the default) gives every attacker its own
:class:`~rmipp.sim.physics.field.FalseDataInjection`, ``epsilon ~ U(a, b)`` per reading from its
own attack stream, exactly as before the shape existed. ``shape = "smooth"`` draws one
:class:`~rmipp.sim.physics.field.SmoothBiasInjection` per run from a stream of its own
(:data:`SMOOTH_SPAWN_KEY`, outside the mission's named streams, so no other number of the run
changes) and gives each attacker a view of it: the same bias ``c + g(x)``, each view its own
object (the fusion watches every attacker's ``corrupt`` on its own).
"""

from __future__ import annotations

import copy
from collections.abc import Sequence

import numpy as np

from rmipp.sim.mission.scenario import Scenario
from rmipp.sim.physics.field import FalseDataInjection, SmoothBiasInjection

__all__ = ["DEFAULT_SMOOTH_LENGTH", "DEFAULT_SMOOTH_SIGNAL", "SMOOTH_SPAWN_KEY",
           "attack_injections"]

#: Spawn key of the smooth bias's stream (a child of ``SeedSequence(seed)`` that the mission's
#: named streams, 0 .. 7, and the oracle's, 1000, never reach).
SMOOTH_SPAWN_KEY = 1001
#: Signal scale and length scale (m) of the smooth bias when the scenario does not set them.
DEFAULT_SMOOTH_SIGNAL = 0.5
DEFAULT_SMOOTH_LENGTH = 2.0


def attack_injections(
    scenario: Scenario,
    attacked: Sequence[bool],
    attack_rngs: Sequence[np.random.Generator],
    seed: int,
) -> dict[int, FalseDataInjection | SmoothBiasInjection]:
    """The injection of every compromised robot, by index."""
    lo, hi = scenario.attack.injection
    bad = [i for i, a in enumerate(attacked) if a]
    if scenario.attack.shape != "smooth":
        return {i: FalseDataInjection(lo, hi, attack_rngs[i]) for i in bad}
    a = scenario.attack
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(SMOOTH_SPAWN_KEY,)))
    shared = SmoothBiasInjection(
        lo, hi,
        DEFAULT_SMOOTH_SIGNAL if a.smooth_signal is None else a.smooth_signal,
        DEFAULT_SMOOTH_LENGTH if a.smooth_length is None else a.smooth_length,
        rng, n_features=scenario.field.features,
    )
    return {i: copy.copy(shared) for i in bad}
