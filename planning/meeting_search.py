"""Adaptive choice of the meeting subarea: racing the subareas of an area (paper eq. 9).

The exhaustive search (:func:`planning.meetings.evaluate_subarea`) spends the full Monte Carlo
budget on every placement of every subarea, and simulates the expected rounds with 10,000 runs
each, although only the best subarea needs a precise score. Here the subareas of one area race:

1. every placement of every feasible subarea gets a first batch of sampled graphs;
2. a subarea is dropped when the leader's mean ``P_r`` exceeds its own by more than
   ``z * sqrt(se_leader^2 + se_j^2)``, ``z`` the normal quantile of a one-sided error
   ``(1 - confidence) / (f * stages)`` (Bonferroni over the subareas and the stages of the race;
   Maron and Moore, "Hoeffding races", NIPS 1993, with a normal instead of a Hoeffding bound);
3. the survivors get twice the samples per placement, until one is left whose standard error is
   below ``tolerance``, or all survivors have the full budget;
4. the winner sb* keeps the samples of the stage that settled it: its mean ``P_r`` has a
   standard error below ``tolerance`` (or the full budget). With ``winner_budget`` it is
   sampled on to the full budget, as before, and its scores are the exhaustive ones bit for
   bit. Sampling to the stated tolerance (the usual sequential stopping rule of Monte Carlo,
   e.g. Asmussen and Glynn, "Stochastic Simulation", Springer 2007, Sec. III.1) matters for big
   teams: at n = 20 one graph that no certificate settles costs about 0.1 s, and the full
   budget of sb* alone cost about 7,100 s CPU.

The standard error of a subarea's mean is ``sqrt(sum_i v_i) / K`` over its K placements, with
``v_i = p~ (1 - p~) / N_i`` and the Agresti-Coull ``p~ = (hits + 1) / (N_i + 2)``, so that a
placement with no robust graph yet is not taken as certain.

The graphs of placement i are drawn from the same stream as the exhaustive search's, in
consecutive batches (common random numbers): a placement's first N graphs are the first N of
the exhaustive search, so at the full budget its ``P_r`` is the exhaustive value bit for bit.
A choice differs from the exhaustive one only when the exhaustive winner was dropped (an error
of at most ``1 - confidence`` under the normal approximation) or two finalists tie. Placements
whose exact diagram :func:`rmipp.resilience.diagram.select_diagram` affords (``method="auto"``
or ``"exact"``) are exact and never sampled.

Expected rounds (paper Sec. IV, ``#_t``) are computed exactly from the diagram where it exists
and simulated otherwise, until the standard error of a subarea's mean rounds over its
placements (the number the mission reports) is below ``rounds_tolerance``: a first batch of
``rounds_batch`` runs per placement, then the runs of the Neyman allocation over the
placements, re-estimated until the target holds (or ``rounds_samples`` runs). Before, every
placement was sampled to the tolerance on its own (``rounds_scope="placement"``): K = 10
placements then drew about K times the runs that the subarea's mean needs. Every estimate keeps
its standard error.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, replace
from functools import partial
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.stats import norm

from rmipp.planning.grid import Grid
from rmipp.planning.meetings import (
    MeetingPlan,
    SubareaScore,
    area_meeting,
    int_seed,
    link_matrix,
    prepare_subarea,
)
from rmipp.resilience.diagram import RobustnessDiagram, select_diagram
from rmipp.resilience.montecarlo import simulate_rounds
from rmipp.resilience.robustness import is_rs_robust
from rmipp.resilience.rounds import expected_rounds

__all__ = ["Candidate", "SearchOptions", "adaptive_meetings", "race", "rounds_of"]

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class SearchOptions:
    """Parameters of the adaptive search.

    Attributes
    ----------
    tolerance : float
        Target standard error of a finalist's mean ``P_r``. Default 0.0025 (about what 4,000
        graphs per placement give 10 placements).
    confidence : float
        Probability of keeping the best subarea in the race (Bonferroni over subareas and
        stages). Default 0.999.
    first_batch : int
        Graphs per placement in the first stage. Default 250.
    rounds_tolerance : float
        Target standard error of the expected rounds (of the estimate ``rounds_scope`` names).
        Default 0.05.
    rounds_scope : {"subarea", "placement"}
        ``"subarea"`` (default): the mean rounds of a subarea over its placements, the paper's
        ``#_t`` as the mission reports it, meets the tolerance (Neyman allocation of the runs
        over the placements); ``"placement"``: every placement's own estimate does (with
        ``rounds_batch = 200`` the search before the subarea scope, bit for bit).
    rounds_batch : int
        Simulated runs of the first batch of the expected rounds (per placement). Default 50.
    rounds_samples : int
        Cap on simulated runs per placement. Default 10,000 (the exhaustive count).
    max_rounds : int
        Cap on rounds per run. Default 1000.
    winner_budget : bool
        Sample sb* on to the full budget after the race (the exhaustive scores of sb* bit for
        bit) instead of stopping at ``tolerance``. Default False.
    """

    tolerance: float = 0.0025
    confidence: float = 0.999
    first_batch: int = 250
    rounds_tolerance: float = 0.05
    rounds_scope: str = "subarea"
    rounds_batch: int = 50
    rounds_samples: int = 10_000
    max_rounds: int = 1000
    winner_budget: bool = False

    def __post_init__(self) -> None:
        for name in ("tolerance", "rounds_tolerance"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive number, got {value!r}")
        if not 0.5 < self.confidence < 1.0:
            raise ValueError(f"confidence must lie in (0.5, 1), got {self.confidence!r}")
        if self.rounds_scope not in ("subarea", "placement"):
            raise ValueError(
                f"rounds_scope must be 'subarea' or 'placement', got {self.rounds_scope!r}"
            )
        if not isinstance(self.winner_budget, bool):
            raise ValueError(f"winner_budget must be a bool, got {self.winner_budget!r}")
        for name in ("first_batch", "rounds_batch", "rounds_samples", "max_rounds"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"{name} must be a positive integer, got {value!r}")


@dataclass
class Candidate:
    """One feasible subarea in the race: its placements' link matrices and random streams."""

    subarea: int
    matrices: NDArray[np.float64]  # (K, n, n)
    probability_seeds: list[int]
    rounds_seeds: list[int]

    def __post_init__(self) -> None:
        k = len(self.matrices)
        self.rngs = [np.random.default_rng(seed) for seed in self.probability_seeds]
        self.hits = np.zeros(k, dtype=np.int64)
        self.drawn = np.zeros(k, dtype=np.int64)
        self.exact = np.full(k, np.nan)
        self.diagrams: list[RobustnessDiagram | None] = [None] * k

    @property
    def values(self) -> NDArray[np.float64]:
        mc = self.hits / np.maximum(self.drawn, 1)
        return np.where(np.isnan(self.exact), mc, self.exact)

    @property
    def errors(self) -> NDArray[np.float64]:
        """Standard error of each placement's estimate, Agresti-Coull (0 when exact).

        ``sqrt(p~ (1 - p~) / N)`` with ``p~ = (hits + 1) / (N + 2)``: positive even when no
        (or every) sampled graph was robust, as after a short first batch.
        """
        p = (self.hits + 1.0) / (self.drawn + 2.0)
        err = np.sqrt(p * (1.0 - p) / np.maximum(self.drawn, 1))
        return np.where(np.isnan(self.exact), err, 0.0)

    @property
    def mean(self) -> float:
        return float(self.values.mean())

    @property
    def stderr(self) -> float:
        """Monte Carlo standard error of :attr:`mean` (Agresti-Coull per placement)."""
        return float(math.sqrt(np.square(self.errors).sum()) / len(self.exact))

    def sample_to(self, total: int, r: int, s: int) -> None:
        """Draw graphs until every sampled placement has ``total`` of them."""
        n = self.matrices.shape[1]
        for i, (P, rng) in enumerate(zip(self.matrices, self.rngs, strict=True)):
            need = total - int(self.drawn[i])
            if need <= 0 or not np.isnan(self.exact[i]):
                continue
            graphs = rng.random((need, n, n)) < P
            self.hits[i] += int(np.count_nonzero(is_rs_robust(graphs, r, s)))
            self.drawn[i] += need


def _z(confidence: float, comparisons: int) -> float:
    return float(norm.isf((1.0 - confidence) / max(comparisons, 1)))


def race(
    candidates: list[Candidate],
    r: int,
    s: int,
    *,
    samples: int,
    method: str,
    options: SearchOptions,
) -> int:
    """Race the candidates of one area; returns the index (in ``candidates``) of sb*.

    ``samples`` is the full Monte Carlo budget per placement (the exhaustive search's).
    """
    for cand in candidates:
        for i, P in enumerate(cand.matrices):
            diagram = select_diagram(P, r, s, method, None, "auto")
            if diagram is not None:
                cand.diagrams[i] = diagram
                cand.exact[i] = float(diagram.probability(P))
    batches = [min(samples, options.first_batch)]
    while batches[-1] < samples:
        batches.append(min(samples, 2 * batches[-1]))
    z = _z(options.confidence, len(candidates) * len(batches))
    alive = list(range(len(candidates)))
    for stage, total in enumerate(batches):
        for k in alive:
            candidates[k].sample_to(total, r, s)
        means = {k: candidates[k].mean for k in alive}
        errs = {k: candidates[k].stderr for k in alive}
        lead = max(alive, key=lambda k: (means[k], -k))
        alive = [
            k
            for k in alive
            if k == lead or means[lead] - means[k] <= z * math.hypot(errs[lead], errs[k])
        ]
        logger.debug(
            "stage %d (%d graphs per placement): %d left, leader %d at %.4f +- %.4f",
            stage,
            total,
            len(alive),
            candidates[lead].subarea,
            means[lead],
            errs[lead],
        )
        if len(alive) == 1 and errs[lead] < options.tolerance:
            break
    means = {k: candidates[k].mean for k in alive}
    winner = max(alive, key=lambda k: (means[k], -k))
    if options.winner_budget:
        candidates[winner].sample_to(samples, r, s)
    return winner


class _RoundsSample:
    """Running sums of the simulated rounds of one placement (its own random stream)."""

    def __init__(self, P: NDArray[np.float64], seed: int) -> None:
        self.P = P
        self.rng = np.random.default_rng(seed)
        self.total = self.total_sq = 0.0
        self.runs = self.unfinished = 0

    def draw(self, runs: int, r: int, s: int, max_rounds: int) -> None:
        rounds, left = simulate_rounds(self.P, r, s, runs, max_rounds, self.rng)
        self.total += float(rounds.sum())
        self.total_sq += float(np.square(rounds, dtype=np.float64).sum())
        self.runs += runs
        self.unfinished += left

    @property
    def mean(self) -> float:
        return self.total / self.runs

    @property
    def variance(self) -> float:
        """Sample variance of the rounds of one run."""
        mean = self.mean
        return max(self.total_sq / self.runs - mean * mean, 0.0) * self.runs / max(self.runs - 1, 1)

    @property
    def stderr(self) -> float:
        return math.sqrt(self.variance / self.runs)


def _rounds_per_placement(sample: _RoundsSample, r: int, s: int, options: SearchOptions) -> None:
    """Two-stage sampling of one placement to ``rounds_tolerance`` (Stein 1945)."""
    batch = options.rounds_batch
    while True:
        batch = min(batch, options.rounds_samples - sample.runs)
        sample.draw(batch, r, s, options.max_rounds)
        if sample.stderr < options.rounds_tolerance or sample.runs >= options.rounds_samples:
            return
        # The runs the variance so far asks for, drawn as one batch (at least ``rounds_batch``),
        # since one simulation of many runs costs about as many robustness calls as one of few.
        batch = max(
            options.rounds_batch,
            math.ceil(sample.variance / options.rounds_tolerance**2) - sample.runs,
        )


def _rounds_of_subarea(
    samples: list[_RoundsSample], placements: int, r: int, s: int, options: SearchOptions
) -> None:
    """Sample the placements until the subarea's mean rounds meets ``rounds_tolerance``.

    The mean over the K placements has the variance ``sum_i v_i / n_i / K^2`` (exact and
    impossible placements add nothing), so the target is ``sum_i v_i / n_i <= (K tol)^2``. After a
    first batch of ``rounds_batch`` runs each, every placement gets the runs of the Neyman
    allocation (Neyman, "On the two different aspects of the representative method", JRSS 97,
    1934: for a fixed total, ``n_i`` proportional to the standard deviation ``sigma_i`` minimises
    the variance of the mean), ``n_i = sigma_i sum_j sigma_j / (K tol)^2``, with the variances
    re-estimated after every stage. When every ``n_i`` is at least its allocation the target
    holds, so each stage that does not stop draws at least one run (or every placement is at
    ``rounds_samples``).
    """
    for sample in samples:
        sample.draw(min(options.rounds_batch, options.rounds_samples), r, s, options.max_rounds)
    target = (placements * options.rounds_tolerance) ** 2
    while samples:
        if sum(x.variance / x.runs for x in samples) <= target:
            return
        sigma = [math.sqrt(x.variance) for x in samples]
        scale = sum(sigma) / target
        more = [
            min(max(math.ceil(sd * scale) - x.runs, 0), options.rounds_samples - x.runs)
            for sd, x in zip(sigma, samples, strict=True)
        ]
        if not any(more):
            return
        for extra, sample in zip(more, samples, strict=True):
            if extra:
                sample.draw(extra, r, s, options.max_rounds)


def rounds_of(
    cand: Candidate, r: int, s: int, method: str, options: SearchOptions
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]]:
    """Expected rounds of every placement of ``cand``: values, standard errors, truncated.

    ``options.rounds_scope`` says which estimate meets ``rounds_tolerance``: the subarea's mean
    over its placements (what the mission reports, :func:`_rounds_of_subarea`) or each
    placement's own (:func:`_rounds_per_placement`).
    """
    k = len(cand.matrices)
    values, errors = np.empty(k), np.empty(k)
    truncated = np.zeros(k, dtype=bool)
    sampled: dict[int, _RoundsSample] = {}
    for i, P in enumerate(cand.matrices):
        if cand.diagrams[i] is not None or not is_rs_robust(P > 0, r, s):
            res = expected_rounds(
                P,
                r,
                s,
                method="exact" if cand.diagrams[i] else method,
                max_rounds=options.max_rounds,
                seed=cand.rounds_seeds[i],
            )
            values[i], errors[i], truncated[i] = res.value, res.stderr, res.truncated
            continue
        sampled[i] = _RoundsSample(P, cand.rounds_seeds[i])
    if options.rounds_scope == "placement":
        for sample in sampled.values():
            _rounds_per_placement(sample, r, s, options)
    else:
        _rounds_of_subarea(list(sampled.values()), k, r, s, options)
    for i, sample in sampled.items():
        values[i], errors[i], truncated[i] = sample.mean, sample.stderr, sample.unfinished > 0
    return values, errors, truncated


def _adaptive_area(
    grid: Grid,
    link_probability: Any,
    n: int,
    r: int,
    s: int,
    samples: int,
    entropy: int,
    method: str,
    rounds: bool,
    budget: int,
    options: SearchOptions,
    job: tuple[int, list[NDArray[np.intp]]],
) -> tuple[int, tuple[SubareaScore, ...], int | None]:
    a, cells_of = job
    prepared: dict[int, tuple] = {}
    scores: dict[int, SubareaScore] = {}
    candidates: list[Candidate] = []
    for j, cells in enumerate(cells_of):
        prep = prepare_subarea(
            grid, cells, n=n, samples=samples, entropy=entropy, area=a, subarea=j
        )
        if isinstance(prep, SubareaScore):
            scores[j] = prep
            continue
        free, placements, est_ss = prep
        mats = np.stack([link_matrix(link_probability, grid.centres[pl]) for pl in placements])
        prepared[j] = (free, placements)
        candidates.append(
            Candidate(
                j,
                mats,
                [int_seed(est_ss[2 * i]) for i in range(samples)],
                [int_seed(est_ss[2 * i + 1]) for i in range(samples)],
            )
        )
    winner = None
    if candidates:
        winner = candidates[
            race(candidates, r, s, samples=budget, method=method, options=options)
        ].subarea
    for cand in candidates:
        free, placements = prepared[cand.subarea]
        if rounds:
            rnds, rnd_err, rnd_cut = rounds_of(cand, r, s, method, options)
        else:
            rnds, rnd_err, rnd_cut = np.empty(0), np.empty(0), np.empty(0, dtype=bool)
        methods = tuple("exact" if d is not None else "monte_carlo" for d in cand.diagrams)
        scores[cand.subarea] = SubareaScore(
            a,
            cand.subarea,
            free,
            True,
            "",
            placements.astype(np.intp),
            cand.values,
            cand.errors,
            methods,
            rnds,
            rnd_err,
            rnd_cut,
            np.where(np.isnan(cand.exact), cand.drawn, 0).astype(np.int64),
        )
    return a, tuple(scores[j] for j in range(len(cells_of))), winner


def adaptive_meetings(
    grid: Grid,
    link_probability: Any,
    blocks: dict[int, list[NDArray[np.intp]]],
    *,
    n: int,
    r: int,
    s: int,
    m: int,
    f: int,
    samples: int,
    entropy: int,
    method: str,
    rounds: bool,
    probability_options: dict[str, Any],
    rounds_options: dict[str, Any],
    options: SearchOptions,
    mapper: Any = map,
) -> MeetingPlan:
    """:func:`planning.meetings.select_meetings` with ``search="adaptive"`` (see module notes).

    ``probability_options["samples"]`` is the full budget per placement (default 100,000 as in
    :func:`resilience.probability.probability_rs_robust`); ``rounds_options`` may set
    ``samples`` and ``max_rounds`` (caps of the rounds simulation).
    """
    budget = int(probability_options.get("samples", 100_000))
    if "samples" in rounds_options or "max_rounds" in rounds_options:
        options = replace(
            options,
            rounds_samples=int(rounds_options.get("samples", options.rounds_samples)),
            max_rounds=int(rounds_options.get("max_rounds", options.max_rounds)),
        )
    evaluate = partial(
        _adaptive_area,
        grid,
        link_probability,
        n,
        r,
        s,
        samples,
        entropy,
        method,
        rounds,
        budget,
        options,
    )
    results = {}
    for done, (a, scores, winner) in enumerate(
        mapper(evaluate, [(a, blocks[a]) for a in range(m - 1)]), start=1
    ):
        results[a] = (scores, winner)
        drawn = sum(int(sc.probability_samples.sum()) for sc in scores if sc.feasible)
        logger.info("area %d/%d raced: sb* = %s, %d graphs sampled", done, m - 1, winner, drawn)
    meetings = tuple(
        area_meeting(a, results[a][0], n, entropy, chosen=results[a][1]) for a in range(m - 1)
    )
    return MeetingPlan(meetings, n, r, s, m, f, samples, entropy)
