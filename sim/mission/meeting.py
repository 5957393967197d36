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

from rmipp.planning.meetings import AreaMeeting, SubareaScore
from rmipp.resilience.consensus import (
    Attacker,
    ByzantineAttacker,
    ConsensusResult,
    PaperAttacker,
    StubbornAttacker,
    run_consensus,
)
from rmipp.resilience.robustness import is_rs_robust
from rmipp.sim.mission.results import MeetingOutcome
from rmipp.sim.mission.scenario import Scenario
from rmipp.sim.physics.comms import ObstacleCounter, RadioModel

__all__ = [
    "RetryOutcome",
    "capped_rounds",
    "hyperparameter_consensus",
    "make_attacker",
    "meeting_outcome",
    "rounds_until_robust",
]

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


def hyperparameter_consensus(
    scenario: Scenario,
    initial: NDArray[np.float64],
    attacked: list[bool],
    rule: str,
    union: NDArray[np.bool_],
    sample_graph: Callable[[], NDArray[np.bool_]],
    seed: int,
) -> tuple[ConsensusResult, str]:
    """Consensus of the team on (s_k, l_k) after the retry rounds (Algorithm 1, line 12).

    With ``[consensus] window = 0`` every iteration runs on the ``union`` of the realised
    graphs with ``rule`` (W-MSR, LeBlanc et al. 2013, or linear consensus, paper eq. 5); with a
    window, every iteration draws a fresh graph (``sample_graph``) and W-MSR becomes the
    sliding-window SW-MSR of Saldana et al. 2017. Compromised robots act as ``[attack]
    behaviour`` says, starting from their own (corrupted) estimates.

    Returns
    -------
    (ConsensusResult, str)
        The consensus run and the rule it used (``"wmsr"``, ``"sw-msr"`` or ``"linear"``).
    """
    sc = scenario
    attackers = {
        i: make_attacker(
            sc.attack.behaviour, initial[i], stubborn_value=sc.attack.stubborn_value,
            byzantine_factors=sc.attack.byzantine_factors,
        )
        for i in range(len(initial))
        if attacked[i]
    }
    window = sc.consensus.window
    graphs: NDArray[np.bool_] | Callable[[int], NDArray[np.bool_]]
    if window > 0:

        def graphs(_t: int) -> NDArray[np.bool_]:
            return sample_graph()

        used = "sw-msr" if rule == "wmsr" else "linear"
    else:
        graphs, used = union, rule
    result = run_consensus(
        initial,
        graphs,
        F=sc.consensus.F,
        rule=used,
        window=max(window, 1),
        attackers=attackers,
        max_rounds=sc.consensus.iterations,
        tol=sc.consensus.tolerance,
        seed=seed,
        beyond_tolerance=sc.attack.beyond_tolerance,
    )
    return result, used


def meeting_outcome(
    area: int,
    choice: AreaMeeting | None,
    random: SubareaScore | None,
    random_realised: int | None,
    retry: RetryOutcome,
    probability: float,
    result: ConsensusResult,
    rule: str,
    *,
    cap: float,
) -> MeetingOutcome:
    """The record of one meeting: planned and realised P_r and rounds (paper Table II).

    ``choice`` is the planned meeting (None at the final one), ``random`` the score of the
    random subarea sb^r and ``random_realised`` the rounds the retry protocol took there;
    ``probability`` is P_r at the robots' actual positions.
    """
    return MeetingOutcome(
        area=area,
        subarea=None if choice is None else int(choice.chosen),
        planned_probability=None if choice is None else choice.chosen_score.mean,
        planned_rounds=None if choice is None else capped_rounds(choice.chosen_score, cap),
        random_subarea=None if random is None else random.subarea,
        random_probability=None if random is None else random.mean,
        random_rounds=None if random is None else capped_rounds(random, cap),
        random_rounds_realised=random_realised,
        probability=float(probability),
        rounds=int(retry.rounds),
        robust=retry.robust,
        consensus_rule=rule,
        consensus_converged=bool(result.converged),
        consensus_iterations=int(result.rounds),
        consensus_value=[float(v) for v in result.consensus_value],
    )
