"""The records of the offline meeting plan (paper eq. 9, Algorithm 1 lines 1-10).

A :class:`SubareaScore` holds what the K random placements of one subarea gave (their P_r,
paper eq. 6, and expected rounds); an :class:`AreaMeeting` the scores of an area's subareas, the
chosen sb* and the random sb^r; a :class:`MeetingPlan` the meetings of every area but the last.
They are computed by :func:`rmipp.planning.meetings.select_meetings` (which re-exports them)
and stored by :mod:`rmipp.planning.meeting_io`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

__all__ = ["AreaMeeting", "MeetingError", "MeetingPlan", "SubareaScore"]


class MeetingError(ValueError):
    """A meeting area cannot hold the team (no subarea has n free cells)."""


@dataclass(frozen=True, eq=False)
class SubareaScore:
    """Evaluation of one candidate meeting subarea.

    Attributes
    ----------
    area, subarea : int
        Area index and subarea index within the area.
    cells : ndarray of int
        Free cells of the subarea.
    feasible : bool
        False when the subarea has fewer free cells than robots (then ``reason`` says so and
        the arrays below are empty, the statistics nan).
    reason : str
    placements : ndarray of int, shape (K, n)
        Sampled placements: ``placements[i, u]`` is the cell of robot u in placement i.
    probabilities, probability_stderr : ndarray, shape (K,)
        ``P_r`` of each placement and the standard error of its estimate (0 when exact).
    methods : tuple of str
        Method used by the probability computation for each placement.
    rounds, rounds_stderr : ndarray, shape (K,)
        Expected number of rounds of each placement and its standard error (empty when not
        computed; ``inf`` where robustness is impossible).
    rounds_truncated : ndarray of bool, shape (K,)
        True where the rounds count hit the cap of
        :func:`resilience.probability.expected_rounds` (the value is then a lower bound).
    probability_samples : ndarray of int, shape (K,)
        Graphs sampled per placement by the adaptive search (0 where exact; empty for the
        exhaustive search, which samples the full budget everywhere).
    """

    area: int
    subarea: int
    cells: NDArray[np.intp]
    feasible: bool
    reason: str = ""
    placements: NDArray[np.intp] = field(default_factory=lambda: np.empty((0, 0), np.intp))
    probabilities: NDArray[np.float64] = field(default_factory=lambda: np.empty(0))
    probability_stderr: NDArray[np.float64] = field(default_factory=lambda: np.empty(0))
    methods: tuple[str, ...] = ()
    rounds: NDArray[np.float64] = field(default_factory=lambda: np.empty(0))
    rounds_stderr: NDArray[np.float64] = field(default_factory=lambda: np.empty(0))
    rounds_truncated: NDArray[np.bool_] = field(default_factory=lambda: np.empty(0, bool))
    probability_samples: NDArray[np.int64] = field(default_factory=lambda: np.empty(0, np.int64))

    @property
    def mean(self) -> float:
        """Score of the subarea: mean ``P_r`` over the placements (nan if infeasible)."""
        return float(np.mean(self.probabilities)) if self.probabilities.size else math.nan

    @property
    def spread(self) -> float:
        """Standard deviation of ``P_r`` over the placements."""
        return float(np.std(self.probabilities)) if self.probabilities.size else math.nan

    @property
    def stderr(self) -> float:
        """Standard error of :attr:`mean` as an estimate of the subarea's expected ``P_r``.

        Combines the spread over placements (sample std / sqrt(K)) with the estimators' own
        errors (root mean square of ``probability_stderr`` / sqrt(K)).
        """
        k = self.probabilities.size
        if k == 0:
            return math.nan
        between = float(np.var(self.probabilities, ddof=1)) if k > 1 else 0.0
        within = float(np.mean(self.probability_stderr**2))
        return math.sqrt((between + within) / k)

    @property
    def mean_rounds(self) -> float:
        """Mean expected number of communication rounds over the placements."""
        return float(np.mean(self.rounds)) if self.rounds.size else math.nan

    @property
    def mean_rounds_stderr(self) -> float:
        """Standard error of :attr:`mean_rounds` from the estimators' own errors:
        ``sqrt(sum_i stderr_i^2) / K`` (the adaptive search's target, see
        :mod:`planning.meeting_search`)."""
        if not self.rounds_stderr.size:
            return math.nan
        return float(np.sqrt(np.sum(self.rounds_stderr**2)) / self.rounds_stderr.size)

    @property
    def best(self) -> int:
        """Index of the placement with the highest ``P_r`` (first one on ties)."""
        if not self.probabilities.size:
            raise ValueError(f"subarea {self.subarea} of area {self.area} is not feasible")
        return int(np.argmax(self.probabilities))


@dataclass(frozen=True, eq=False)
class AreaMeeting:
    """Meeting chosen for one area.

    Attributes
    ----------
    area : int
    chosen : int
        sb*, the subarea with the highest mean ``P_r``.
    scores : tuple of SubareaScore
        Every subarea of the area, by subarea index.
    random_subarea : int
        sb^r, a seeded uniformly random feasible subarea, for comparison (paper Table II).
    """

    area: int
    chosen: int
    scores: tuple[SubareaScore, ...]
    random_subarea: int

    @property
    def chosen_score(self) -> SubareaScore:
        return self.scores[self.chosen]

    @property
    def random_score(self) -> SubareaScore:
        return self.scores[self.random_subarea]

    @property
    def means(self) -> NDArray[np.float64]:
        """Mean ``P_r`` of every subarea (nan where infeasible)."""
        return np.array([s.mean for s in self.scores])

    @property
    def placement(self) -> NDArray[np.intp]:
        """Cells (n,) of the best sampled placement in sb*: where the robots meet."""
        sc = self.chosen_score
        return sc.placements[sc.best]

    @property
    def probability(self) -> float:
        """``P_r`` of :attr:`placement`."""
        sc = self.chosen_score
        return float(sc.probabilities[sc.best])


@dataclass(frozen=True, eq=False)
class MeetingPlan:
    """Result of :func:`select_meetings`: one :class:`AreaMeeting` per area but the last."""

    meetings: tuple[AreaMeeting, ...]
    n: int
    r: int
    s: int
    m: int
    f: int
    samples: int
    entropy: int
    """Root entropy of the seed sequence: passing it back as ``seed`` reproduces the plan."""

    def goal_cells(self, area: int) -> NDArray[np.intp]:
        """Meeting cells at the end of ``area`` (valid for ``0 <= area < m - 1``)."""
        if not 0 <= area < len(self.meetings):
            raise ValueError(
                f"area {area} has no meeting; meetings exist for areas 0..{len(self.meetings) - 1}"
            )
        return self.meetings[area].placement
