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

import math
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
from rmipp.resilience.probability import probability_rs_robust
from rmipp.resilience.robustness import is_rs_robust
from rmipp.sim.mission.faults import Roster
from rmipp.sim.mission.report import Reporter
from rmipp.sim.mission.results import MeetingOutcome
from rmipp.sim.mission.scenario import Scenario
from rmipp.sim.mission.state import MissionState, Offline
from rmipp.sim.physics.comms import ObstacleCounter, RadioModel

__all__ = [
    "RetryOutcome",
    "capped_rounds",
    "hyperparameter_consensus",
    "make_attacker",
    "meet",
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
    dark: int = 0,
) -> RetryOutcome:
    """Retry rounds from the true radio until their union is (r, s)-robust, or ``cap`` rounds.

    All ``cap`` graphs are drawn at once (one ray cast for the walls), so the random stream
    consumed does not depend on when the union becomes robust. The first ``dark`` rounds (a
    radio blackout) carry no link.
    """
    n = len(positions)
    graphs = radio.sample_graph(positions, count_obstacles, rng, rounds=cap)
    graphs[:dark] = False
    union = np.zeros((n, n), dtype=bool)
    for k in range(cap):
        union |= graphs[k]
        robust = k >= dark and bool(is_rs_robust(union, r, s))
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
    F: int | None = None,
    exchanges: bool = False,
) -> tuple[ConsensusResult, str]:
    """Consensus of the team on (s_k, l_k) after the retry rounds (Algorithm 1, line 12).

    With ``[consensus] window = 0`` every iteration runs on the ``union`` of the realised
    graphs with ``rule`` (W-MSR, LeBlanc et al. 2013, or linear consensus, paper eq. 5); with a
    window, every iteration draws a fresh graph (``sample_graph``) and W-MSR becomes the
    sliding-window SW-MSR of Saldana et al. 2017. Compromised robots act as ``[attack]
    behaviour`` says, starting from their own (corrupted) estimates. ``F`` (default
    ``[consensus] F``) is the number of values W-MSR trims on each side; ``exchanges`` also
    records what every robot received and kept (for an observer; no number changes).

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
        F=sc.consensus.F if F is None else F,
        rule=used,
        window=max(window, 1),
        attackers=attackers,
        max_rounds=sc.consensus.iterations,
        tol=sc.consensus.tolerance,
        seed=seed,
        beyond_tolerance=sc.attack.beyond_tolerance,
        exchanges=exchanges,
    )
    return result, used


def meeting_outcome(
    area: int,
    choice: AreaMeeting | None,
    random: SubareaScore | None,
    random_realised: int | None,
    retry: RetryOutcome,
    probability: float,
    result: ConsensusResult | None,
    rule: str,
    *,
    cap: float,
) -> MeetingOutcome:
    """The record of one meeting: planned and realised P_r and rounds (paper Table II).

    ``choice`` is the planned meeting (None at the final one), ``random`` the score of the
    random subarea sb^r and ``random_realised`` the rounds the retry protocol took there;
    ``probability`` is P_r at the robots' actual positions; ``result`` is None when no
    consensus ran (fewer than two robots present, or too many attackers among them).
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
        consensus_converged=result is not None and bool(result.converged),
        consensus_iterations=0 if result is None else int(result.rounds),
        consensus_value=(
            [math.nan, math.nan] if result is None else [float(v) for v in result.consensus_value]
        ),
    )


def _expand(present: NDArray[np.intp], mat: NDArray, n: int) -> NDArray:
    """An (k, k) matrix over the present robots as (n, n), zero (False) for the absent."""
    if len(present) == n:
        return mat
    full = np.zeros((n, n), dtype=np.asarray(mat).dtype)
    full[np.ix_(present, present)] = mat
    return full


def meet(off: Offline, st: MissionState, area: int, report: Reporter) -> None:
    """Algorithm 1, line 12, at the end of ``area``: retried rounds among the robots present,
    then consensus on (s_k, l_k), recorded in ``st.meetings`` and shown to the observer.

    The faults' :meth:`~rmipp.sim.mission.faults.MissionFaults.roster` says who is present,
    how many attackers can be tolerated among them (F' <= F, with a warning when F' < F) and
    how many rounds the radio is dark; without faults that is the whole team, F and none, and
    the meeting is the paper's. Absent robots keep their estimate; a listening observer sees
    full-team arrays in which they have no links and a constant consensus history.
    """
    roster = st.faults.roster(area, report.warner(st.t))
    present = roster.present
    k, n = len(present), off.n
    rng = np.random.default_rng(st.next_seed(off.streams, "rounds"))
    positions = st.poses[present, :2].copy()
    result, rule, actual = None, off.rule, math.nan
    retry = RetryOutcome(0, False, np.zeros((k, k), dtype=bool))
    if k >= 2:
        with st.timer("communication"):
            retry, actual = _communicate(off, st, area, roster, positions, rng, report)
        with st.timer("consensus"):
            result, rule = _consensus(off, st, area, roster, positions, retry.union, rng,
                                      report)
    else:
        report.event(f"meeting {area}: {k} robot(s) present, no consensus possible", "WARN",
                     t=st.t)
    union = _expand(present, retry.union, n)
    if st.fusion is not None:  # beyond the paper: blocks of readings flood the union
        st.fusion.on_meeting(area, st.robots, union)
    if report.listening:
        report.observer.on_consensus(
            t=st.t, meeting=area, values=_history(st, present, result), rule=rule,
            converged=bool(result is not None and result.converged), probability=float(actual),
        )
    if result is not None:
        report.consensus_exchanges(t=st.t, meeting=area, rule=rule, F=roster.tolerated,
                                   exchanges=result.exchanges, present=present, n=n)
    choice = off.world.meeting(area)
    random = None if choice is None else choice.scores[off.random_subareas[area]]
    random_realised = None
    if random is not None:
        # What meeting at sb^r would have cost: the same retry protocol at its best sampled
        # placement (the counterfactual of paper Table II).
        spot = off.world.grid.centres[random.placements[random.best]]
        random_realised = _retry(off, st, spot, rng, off.F + 1).rounds
    outcome = meeting_outcome(area, choice, random, random_realised, retry, actual, result,
                              rule, cap=float(off.scenario.consensus.max_rounds))
    st.meetings.append(outcome)
    report.meeting_outcome(t=st.t, meeting=area, outcome=outcome)
    st.faults.after_meeting(area, roster, outcome)
    value = [math.nan, math.nan] if result is None else result.consensus_value
    who = f"{k} of {n} present, " if k < n else ""
    report.event(
        f"meeting {area}: {who}{retry.rounds} round(s), robust={retry.robust}, "
        f"P_r={actual:.3f}, {rule} -> s_k={value[0]:.3f} l_k={value[1]:.3f}",
        t=st.t,
    )


def _history(st: MissionState, present: NDArray[np.intp],
             result: ConsensusResult | None) -> NDArray[np.float64]:
    """Every robot's (s_k, l_k) at every consensus iteration (full team; the absent constant)."""
    history = np.array([[[r.hyper.signal, r.hyper.length] for r in st.robots]])
    if result is not None:
        history = np.repeat(history, len(result.history), axis=0)
        history[:, present] = np.asarray(result.history)
    return history


def _retry(
    off: Offline,
    st: MissionState,
    positions: NDArray[np.float64],
    rng: np.random.Generator,
    r: int,
    *,
    observe: tuple[int, Roster, NDArray[np.float64], Reporter] | None = None,
    dark: int = 0,
) -> RetryOutcome:
    """The retry protocol at ``positions``; with ``observe = (meeting, roster, true_p,
    report)``, every round goes to the observer as full-team arrays (``true_p``: the link
    probabilities among the robots present, shown with each round)."""
    on_round = None
    if observe is not None:
        meeting, roster, true_p, report = observe
        n, where = off.n, roster.present
        full_pos = st.poses[:, :2].copy() if len(where) < n else positions
        full_p = _expand(where, true_p, n)

        def on_round(k: int, realised: NDArray[np.bool_], union: NDArray[np.bool_],
                     robust: bool) -> None:
            report.observer.on_comm_round(
                t=st.t, meeting=meeting, round=k, positions=full_pos, probabilities=full_p,
                realised=_expand(where, realised, n), union=_expand(where, union, n),
                robust=robust,
            )

    return rounds_until_robust(
        off.world.radio, positions, st.world.count_obstacles, rng,
        cap=off.scenario.consensus.max_rounds, r=r, s=r, on_round=on_round, dark=dark,
    )


def _communicate(
    off: Offline, st: MissionState, area: int, roster: Roster, positions: NDArray[np.float64],
    rng: np.random.Generator, report: Reporter,
) -> tuple[RetryOutcome, float]:
    """Retried rounds among the present robots and the realised P_r there (eq. 6, true radio)."""
    pl, r = off.scenario.planning, roster.tolerated + 1
    true_p = off.world.radio.probability_matrix(positions, st.world.count_obstacles)
    observe = (area, roster, true_p, report) if report.listening else None
    retry = _retry(off, st, positions, rng, r, observe=observe, dark=roster.dark)
    actual = probability_rs_robust(
        true_p, r, r, method=pl.probability_method, samples=pl.probability_samples, seed=rng,
    ).value
    if not retry.robust:
        report.event(
            f"meeting {area}: union not ({r},{r})-robust after {retry.rounds} rounds; "
            "consensus proceeds on the union it has",
            "WARN",
            t=st.t,
        )
    return retry, float(actual)


def _consensus(
    off: Offline, st: MissionState, area: int, roster: Roster, positions: NDArray[np.float64],
    union: NDArray[np.bool_], rng: np.random.Generator, report: Reporter,
) -> tuple[ConsensusResult | None, str]:
    """W-MSR (or linear) consensus among the present robots on (s_k, l_k); each adopts its
    final value. More attackers present than F' is settled by the faults (None: skipped)."""
    sc, present, f_eff = off.scenario, roster.present, roster.tolerated
    initial = np.array([[st.robots[i].hyper.signal, st.robots[i].hyper.length]
                        for i in present])
    attacked = [off.attacked[i] for i in present]
    if sum(attacked) > f_eff and not sc.attack.beyond_tolerance:
        if not st.faults.unprotected(area, sum(attacked), f_eff, sc.attack.behaviour,
                                     report.warner(st.t)):
            return None, off.rule
        attacked = [False] * len(present)  # "paper" attackers follow the protocol
    result, rule = hyperparameter_consensus(
        sc, initial, attacked, off.rule, union,
        lambda: off.world.radio.sample_graph(positions, st.world.count_obstacles, rng),
        seed=int(st.next_seed(off.streams, "consensus").generate_state(1)[0]), F=f_eff,
        exchanges=report.wants("on_consensus_exchanges"),
    )
    for i, (signal, length) in zip(present, result.final, strict=True):
        robot = st.robots[i]
        robot.hyper = robot.hyper.replace(signal=float(max(signal, 1e-3)),
                                          length=float(max(length, 1e-3)))
    return result, rule
