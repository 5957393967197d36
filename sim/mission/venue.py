"""Where the team meets, and who is compromised: the experiment switches of a mission.

The paper's robots meet at sb*, the subarea of highest probability of resilience (Algorithm 1,
line 7), at the best of the K sampled placements there. To measure what that choice buys under a
round budget (``consensus.max_rounds``), ``planning.meeting = "random"`` sends them to the
per-run random subarea sb^r of Table II instead, and ``planning.placement = "random"`` to a
random one of the K sampled placements of the subarea (a placement that the offline plan did not
single out). The paper fixes its attackers; ``attack.count`` draws that many attacker indices
per run from the seed instead of using ``attack.robots``.

The draws use their own streams (:data:`PLACEMENT_SPAWN_KEY`, :data:`ATTACKER_SPAWN_KEY`,
children of ``SeedSequence(seed)`` that the mission's named streams never reach), so that with
the defaults no other number of a run changes.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from rmipp.planning.meetings import AreaMeeting, SubareaScore
from rmipp.sim.mission.scenario import Scenario

__all__ = [
    "ATTACKER_SPAWN_KEY",
    "PLACEMENT_SPAWN_KEY",
    "attacker_indices",
    "meeting_cells",
    "placement_rng",
]

#: Spawn keys of the venue's and the attackers' streams (outside the mission's STREAMS).
PLACEMENT_SPAWN_KEY = 1001
ATTACKER_SPAWN_KEY = 1002


def attacker_indices(scenario: Scenario, seed: int) -> tuple[int, ...]:
    """The compromised robots of a run: ``attack.robots``, or ``attack.count`` of them drawn
    uniformly without replacement from the seed (sorted)."""
    count = scenario.attack.count
    if count is None:
        return tuple(scenario.attack.robots)
    n = scenario.team.n
    if not 0 <= count <= n:
        raise ValueError(f"attack.count = {count}: expected 0..team.n = {n}")
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(ATTACKER_SPAWN_KEY,)))
    return tuple(sorted(int(i) for i in rng.choice(n, size=count, replace=False)))


def placement_rng(seed: int) -> np.random.Generator:
    """The generator of the random placements of a run (used only with ``placement = random``)."""
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(PLACEMENT_SPAWN_KEY,)))


def meeting_cells(
    choice: AreaMeeting,
    random_subarea: int,
    *,
    meeting: str,
    placement: str,
    rng: np.random.Generator,
) -> tuple[SubareaScore, NDArray[np.intp]]:
    """The subarea the team meets in and the cells (n,) of its placement.

    Parameters
    ----------
    choice : the planned meeting of the area (sb* and every subarea's score).
    random_subarea : sb^r of this run for the area.
    meeting : ``"planned"`` (sb*) or ``"random"`` (sb^r).
    placement : ``"best"`` (the sampled placement of highest P_r) or ``"random"`` (one of the K
        sampled placements, uniformly).
    rng : draws the random placement.
    """
    if meeting == "planned":
        score = choice.chosen_score
    elif meeting == "random":
        score = choice.scores[random_subarea]
    else:
        raise ValueError(f"meeting must be 'planned' or 'random', got {meeting!r}")
    if placement == "best":
        index = score.best
    elif placement == "random":
        index = int(rng.integers(len(score.placements)))
    else:
        raise ValueError(f"placement must be 'best' or 'random', got {placement!r}")
    return score, np.asarray(score.placements[index], dtype=np.intp)
