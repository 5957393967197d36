"""Final goal cells chosen by the probability of resilience (beyond the paper).

The paper's robots end the mission at fixed goals ("the robots will meet at the end location of
the environment", Sec. III-D) and hold a last consensus there. Nothing makes that last meeting
robust: on an office floor the goals of one column may sit in different rooms. Here the goal
cells are chosen offline, as the meeting subareas are (Algorithm 1, lines 5-7): from the
communication GPs' predicted link probabilities ``P[u, v]`` (paper eq. 7) the team's placement
of highest probability of (r, s)-robustness ``P_r`` (eq. 6,
:func:`rmipp.resilience.probability.probability_rs_robust`) among the candidate cells.

Search (:func:`place_goals`):

1. **exhaustive** when the candidates admit at most ``exhaustive_limit`` placements
   (``C(|candidates|, n)``): every placement is scored and the best kept; the result is the
   maximum by construction (for exact ``P_r``; a Monte Carlo ``P_r`` is the maximum of the
   estimates);
2. otherwise **seeded local search**: the K random placements of every block (the subareas of
   the final area, drawn as :func:`rmipp.planning.meetings.prepare_subarea` draws a meeting
   subarea's) are scored and the best one starts a best-improvement search whose move replaces
   one cell by a free candidate cell within ``radius`` grid steps (Chebyshev distance) of it.
   It stops at a placement that no move improves by more than the estimates' noise (a local
   optimum of that neighbourhood: no approximation bound is claimed, only that the result is
   at least the best sampled placement and a local optimum; the tests check both against
   brute force).

Every placement holds distinct cells; the candidates are the caller's (the scenario's final
area, free and reachable from the starts). Randomness: the seed placements of block j use
``SeedSequence(entropy, spawn_key=(0, area, j))`` (the meeting plan's streams, with ``area`` the
final area, which the plan never samples) and every Monte Carlo ``P_r`` the one seed
``SeedSequence(entropy, spawn_key=(3, area))`` (common random numbers, so that two placements
are compared on the same sampled edge draws); the result depends only on the inputs.
"""

from __future__ import annotations

import itertools
import logging
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rmipp.planning.grid import Grid
from rmipp.planning.meeting_plan import SubareaScore
from rmipp.planning.meetings import LinkProbability, int_seed, link_matrix, prepare_subarea
from rmipp.resilience.probability import probability_rs_robust

__all__ = ["DEFAULT_EXHAUSTIVE_LIMIT", "GoalPlacement", "place_goals"]

logger = logging.getLogger(__name__)

#: Largest number of placements scored one by one instead of searched.
DEFAULT_EXHAUSTIVE_LIMIT = 500


@dataclass(frozen=True)
class GoalPlacement:
    """The chosen goal cells and how they were found.

    Attributes
    ----------
    cells : (n,) distinct cell indices, increasing (which robot takes which is free: P_r is
        invariant under relabelling, :func:`rmipp.planning.meetings.assign_goals`).
    probability, stderr : P_r of the placement and its standard error (0 when exact).
    method : ``"exact"`` or ``"monte_carlo"`` (of the chosen placement's P_r).
    search : ``"exhaustive"`` or ``"local"``.
    seed_probability : best P_r among the seed placements (local search; equal to
        ``probability`` for the exhaustive search).
    evaluations : number of distinct placements scored.
    """

    cells: NDArray[np.intp]
    probability: float
    stderr: float
    method: str
    search: str
    seed_probability: float
    evaluations: int


class _Scorer:
    """P_r of placements (memoised by their cell set), common random numbers throughout."""

    def __init__(self, grid: Grid, link_probability: LinkProbability, r: int, s: int,
                 method: str, seed: int, options: Mapping[str, Any]) -> None:
        self.grid, self.link, self.r, self.s = grid, link_probability, r, s
        self.method, self.seed, self.options = method, seed, dict(options)
        self.memo: dict[tuple[int, ...], tuple[float, float, str]] = {}

    def __call__(self, cells: Sequence[int]) -> tuple[float, float, str]:
        key = tuple(sorted(int(c) for c in cells))
        if key not in self.memo:
            p = link_matrix(self.link, self.grid.centres[list(key)])
            res = probability_rs_robust(p, self.r, self.s, method=self.method, seed=self.seed,
                                        **self.options)
            self.memo[key] = (float(res.value), float(res.stderr), str(res.method))
        return self.memo[key]


def place_goals(
    grid: Grid,
    link_probability: LinkProbability,
    candidates: ArrayLike,
    *,
    n: int,
    r: int,
    s: int,
    blocks: Sequence[ArrayLike] = (),
    samples: int = 10,
    entropy: int = 0,
    area: int = 0,
    method: str = "auto",
    probability_options: Mapping[str, Any] | None = None,
    exhaustive_limit: int = DEFAULT_EXHAUSTIVE_LIMIT,
    radius: int = 2,
    max_moves: int = 200,
) -> GoalPlacement:
    """The n distinct candidate cells of highest ``P_r`` (module doc: exhaustive or local).

    Parameters
    ----------
    grid : Grid
    link_probability : LinkProbability
        Link model (the communication GPs, paper eq. 7).
    candidates : array_like of int
        Cells the goals may take (blocked ones are dropped); at least n.
    n : int
        Team size.
    r, s : int
        Robustness target (the paper's ``(F + 1, F + 1)``).
    blocks : sequence of array_like of int
        Regions whose random placements seed the local search (the final area's subareas);
        empty: the candidates as one block. Cells outside the candidates are ignored.
    samples : int
        K, random placements per block.
    entropy, area : int
        Root entropy and the area index that name the streams (module doc).
    method, probability_options
        Of :func:`rmipp.resilience.probability.probability_rs_robust`.
    exhaustive_limit : int
        Score every placement when there are at most this many.
    radius : int
        Chebyshev radius (cells) of a local move.
    max_moves : int
        Cap on improving moves of the local search.

    Returns
    -------
    GoalPlacement

    Raises
    ------
    ValueError
        Fewer than n free candidate cells, or bad sizes.
    """
    if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 2:
        raise ValueError(f"n must be an integer >= 2, got {n!r}")
    for name, value, low in (("samples", samples, 1), ("radius", radius, 1),
                             ("exhaustive_limit", exhaustive_limit, 0),
                             ("max_moves", max_moves, 0)):
        if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < low:
            raise ValueError(f"{name} must be an integer >= {low}, got {value!r}")
    cand = grid.free_cells(np.unique(grid.check_cells(np.asarray(candidates).reshape(-1))))
    if cand.size < n:
        raise ValueError(f"goal placement needs n = {n} free candidate cells, got {cand.size}")
    crn = int_seed(np.random.SeedSequence(entropy, spawn_key=(3, area)))
    score = _Scorer(grid, link_probability, r, s, method, crn, probability_options or {})
    if math.comb(int(cand.size), n) <= exhaustive_limit:
        best = max(itertools.combinations(cand.tolist(), n), key=lambda c: score(c)[0])
        value, err, used = score(best)
        return GoalPlacement(np.array(best, np.intp), value, err, used, "exhaustive", value,
                             len(score.memo))
    start = _seed_placement(grid, cand, blocks, score, n=n, samples=samples, entropy=entropy,
                            area=area)
    seed_value = score(start)[0]
    cells = _climb(grid, cand, start, score, radius=radius, max_moves=max_moves)
    value, err, used = score(cells)
    logger.info("goal placement: P_r %.4g (seed placement %.4g) after %d evaluations",
                value, seed_value, len(score.memo))
    return GoalPlacement(np.array(sorted(cells), np.intp), value, err, used, "local", seed_value,
                         len(score.memo))


def _seed_placement(grid: Grid, cand: NDArray[np.intp], blocks: Sequence[ArrayLike],
                    score: _Scorer, *, n: int, samples: int, entropy: int,
                    area: int) -> list[int]:
    """The best of the K random placements of every block that holds n candidate cells."""
    regions = [np.intersect1d(np.asarray(b, dtype=np.intp).reshape(-1), cand) for b in blocks]
    regions = [b for b in regions if b.size >= n] or [cand]
    best: list[int] | None = None
    best_value = -math.inf
    for j, cells in enumerate(regions):
        prepared = prepare_subarea(grid, cells, n=n, samples=samples, entropy=entropy,
                                   area=area, subarea=j)
        if isinstance(prepared, SubareaScore):  # pragma: no cover - regions hold n cells
            continue
        for placement in prepared[1]:
            value = score(placement)[0]
            if value > best_value:
                best, best_value = [int(c) for c in placement], value
    assert best is not None
    return best


def _climb(grid: Grid, cand: NDArray[np.intp], start: list[int], score: _Scorer, *,
           radius: int, max_moves: int) -> list[int]:
    """Best-improvement local search: replace one cell by a nearby free candidate cell."""
    nx = grid.nx
    rows, cols = np.divmod(cand, nx)
    cells = list(start)
    for _ in range(max_moves):
        value, err, _ = score(cells)
        if value >= 1.0:
            return cells  # nothing improves on certainty
        taken = set(cells)
        best_move: list[int] | None = None
        best_value = value
        for i, c in enumerate(cells):
            ci, cj = divmod(int(c), nx)
            near = cand[(np.abs(rows - ci) <= radius) & (np.abs(cols - cj) <= radius)]
            for d in near.tolist():
                if d in taken:
                    continue
                trial = [*cells[:i], d, *cells[i + 1:]]
                v, e, _ = score(trial)
                if v > best_value and v - value > 2.0 * math.hypot(err, e):
                    best_move, best_value = trial, v
        if best_move is None:
            return cells
        cells = best_move
    return cells
