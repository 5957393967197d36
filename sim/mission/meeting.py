"""What happens when the team meets: retried communication rounds, then consensus (paper Sec. IV).

The robots cannot count on one round of communication being (F+1, F+1)-robust, so they retry:
every round is a graph drawn from the true radio at their positions (paper Assumption 1), and
they stop when the union of the realised graphs is robust (Saldana et al. 2017: W-MSR works on
the union of the graphs over a window) or when the round cap is reached. The paper's #_t is the
number of such rounds. Then they run consensus on their hyperparameters (s_k, l_k): W-MSR
(LeBlanc et al. 2013) for resilient MIPP, linear consensus (paper eq. 5) for the baseline, with
compromised robots acting as the scenario's attack behaviour says.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from rmipp.planning.meetings import SubareaScore
from rmipp.resilience.consensus import Attacker, ByzantineAttacker, PaperAttacker, StubbornAttacker
from rmipp.resilience.robustness import is_rs_robust
from rmipp.sim.physics.comms import ObstacleCounter, RadioModel

__all__ = ["RetryOutcome", "capped_rounds", "make_attacker", "rounds_until_robust"]

#: ``on_round(round, realised, union, robust)``, called after every round (round from 1).
RoundCallback = Callable[[int, NDArray[np.bool_], NDArray[np.bool_], bool], None]


@dataclass(frozen=True)
class RetryOutcome:
    """Rounds used (at most the cap), whether their union became robust, and the union."""

    rounds: int
    robust: bool
    union: NDArray[np.bool_]


def rounds_until_robust(
    radio: RadioModel,
    positions: NDArray[np.float64],
    count_obstacles: ObstacleCounter,
    rng: np.random.Generator,
    *,
    cap: int,
    r: int,
    s: int,
    on_round: RoundCallback | None = None,
) -> RetryOutcome:
    """Retry rounds from the true radio until their union is (r, s)-robust, or ``cap`` rounds.

    All ``cap`` graphs are drawn at once (one ray cast for the walls), so the random stream
    consumed does not depend on when the union becomes robust.
    """
    n = len(positions)
    graphs = radio.sample_graph(positions, count_obstacles, rng, rounds=cap)
    union = np.zeros((n, n), dtype=bool)
    for k in range(cap):
        union |= graphs[k]
        robust = bool(is_rs_robust(union, r, s))
        if on_round is not None:
            on_round(k + 1, graphs[k], union.copy(), robust)
        if robust:
            return RetryOutcome(k + 1, True, union)
    return RetryOutcome(cap, False, union)


def make_attacker(
    behaviour: str,
    estimate: NDArray[np.float64],
    *,
    stubborn_value: tuple[float, float] | None = None,
    byzantine_factors: tuple[float, float] = (0.25, 4.0),
) -> Attacker:
    """The consensus behaviour of a compromised robot whose own estimate is ``estimate``.

    ``"paper"``: it follows the protocol from its corrupted hyperparameters (paper III-A);
    ``"stubborn"``: it keeps ``stubborn_value`` (default: its estimate); ``"byzantine"``: it
    sends ``low * estimate`` to some neighbours and ``high * estimate`` to others.
    """
    if behaviour == "stubborn":
        value = None if stubborn_value is None else np.asarray(stubborn_value, dtype=float)
        return StubbornAttacker(value)
    if behaviour == "byzantine":
        low, high = byzantine_factors
        return ByzantineAttacker(low=low * estimate, high=high * estimate)
    if behaviour == "paper":
        return PaperAttacker()
    raise ValueError(f"attack behaviour must be paper, stubborn or byzantine, got {behaviour!r}")


def capped_rounds(score: SubareaScore, cap: float) -> float:
    """Expected rounds E[min(T, cap)] of a subarea: at the cap the robots stop retrying.

    A placement whose union can never become robust (a robot no link reaches) retries until
    the cap, so its infinite E[T] counts as ``cap``.
    """
    return float(np.minimum(np.asarray(score.rounds, dtype=float), cap).mean())
