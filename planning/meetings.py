"""Choice of the meeting subareas (paper eq. 9 and Algorithm 1 lines 1-10).

Offline, before the mission, every area but the last is cut into f subareas. For each subarea
the team of n robots gets K random placements (distinct free cells); each placement induces a
probabilistic communication graph ``P[u, v] = link_probability(x_u, x_v)`` whose probability of
being (F+1, F+1)-robust, ``P_r`` (paper eq. 6), is computed by
:func:`resilience.probability.probability_rs_robust`. A subarea scores the mean ``P_r`` over its
placements; the meeting subarea sb* of the area is the one with the highest score (eq. 9). The
best sampled placement in sb* is where the robots actually go. The expected number of
communication rounds until the union of the realised graphs is robust (paper Sec. IV, Table II)
and a seeded random subarea sb^r are recorded for comparison.

Randomness: the placements of subarea j of area a come from their own stream
``SeedSequence(entropy, spawn_key=(0, a, j))``, and sb^r from ``spawn_key=(1, a)``; results
therefore do not depend on the order (or the machine) in which subareas are evaluated.

A subarea with fewer free cells than n robots cannot host the meeting: it is recorded with
``feasible=False`` and its reason, and never chosen. An area none of whose subareas can hold the
team raises :class:`MeetingError`.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Iterable, Mapping
from functools import partial
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rmipp.planning.grid import Grid
from rmipp.planning.meeting_plan import AreaMeeting, MeetingError, MeetingPlan, SubareaScore
from rmipp.resilience.probability import expected_rounds, probability_rs_robust

__all__ = [
    "AreaMeeting",
    "LinkProbability",
    "MeetingError",
    "MeetingPlan",
    "SubareaScore",
    "area_meeting",
    "assign_goals",
    "evaluate_subarea",
    "int_seed",
    "link_matrix",
    "prepare_subarea",
    "select_meetings",
]

logger = logging.getLogger(__name__)

LinkProbability = Callable[[NDArray[np.float64], NDArray[np.float64]], ArrayLike]
"""``link_probability(pos_a (k, 2), pos_b (l, 2)) -> (k, l)``: probability that a robot at
``pos_a[i]`` is heard by one at ``pos_b[j]`` (edge a_i -> b_j), as in the project convention."""

Mapper = Callable[[Callable[..., Any], Iterable[Any]], Iterable[Any]]


def link_matrix(link_probability: LinkProbability, positions: ArrayLike) -> NDArray[np.float64]:
    """``P[u, v] = link_probability(x_u, x_v)`` for a placement, validated, diagonal zero."""
    pos = np.asarray(positions, dtype=float)
    n = pos.shape[0]
    p = np.array(link_probability(pos, pos), dtype=float)
    if p.shape != (n, n):
        raise ValueError(f"link_probability returned shape {p.shape}, expected ({n}, {n})")
    np.fill_diagonal(p, 0.0)
    if not np.all(np.isfinite(p)) or p.min() < 0.0 or p.max() > 1.0:
        raise ValueError(
            f"link_probability returned values outside [0, 1] (min {np.nanmin(p):g}, "
            f"max {np.nanmax(p):g})"
        )
    return p


def int_seed(ss: np.random.SeedSequence) -> int:
    """The integer seed the estimators of a placement get from its stream."""
    return int(ss.generate_state(1, dtype=np.uint64)[0])


def prepare_subarea(
    grid: Grid,
    cells: ArrayLike,
    *,
    n: int,
    samples: int,
    entropy: int,
    area: int,
    subarea: int,
) -> SubareaScore | tuple[NDArray[np.intp], NDArray[np.intp], list[np.random.SeedSequence]]:
    """Free cells, the K placements and the 2K estimator streams of a subarea.

    An infeasible subarea (fewer free cells than robots) gives its :class:`SubareaScore`
    instead. Stream ``2 i`` is placement i's ``P_r`` stream, ``2 i + 1`` its rounds stream.
    """
    free = grid.free_cells(np.unique(np.asarray(cells).reshape(-1)))
    if free.size < n:
        reason = (
            f"subarea {subarea} of area {area} has {free.size} free cells, "
            f"fewer than the {n} robots"
        )
        logger.warning("%s: skipped", reason)
        return SubareaScore(area, subarea, free, feasible=False, reason=reason)
    ss = np.random.SeedSequence(entropy, spawn_key=(0, area, subarea))
    place_ss, *est_ss = ss.spawn(1 + 2 * samples)
    rng = np.random.default_rng(place_ss)
    placements = np.stack([rng.choice(free, size=n, replace=False) for _ in range(samples)])
    return free, placements, est_ss


def evaluate_subarea(
    grid: Grid,
    link_probability: LinkProbability,
    cells: ArrayLike,
    *,
    n: int,
    r: int,
    s: int,
    samples: int,
    entropy: int,
    area: int,
    subarea: int,
    method: str = "auto",
    rounds: bool = True,
    probability_options: Mapping[str, Any] | None = None,
    rounds_options: Mapping[str, Any] | None = None,
) -> SubareaScore:
    """Score one subarea: ``P_r`` of K random placements of the team (Alg. 1 lines 6-7).

    Parameters
    ----------
    grid : Grid
    link_probability : LinkProbability
    cells : array_like of int
        Cells of the subarea (blocked ones are dropped).
    n : int
        Team size.
    r, s : int
        Robustness parameters (the paper uses ``F + 1, F + 1``).
    samples : int
        K, the number of random placements.
    entropy : int
        Root entropy; the subarea's stream is ``SeedSequence(entropy, spawn_key=(0, area,
        subarea))``.
    area, subarea : int
        Indices naming the subarea (and its random stream).
    method : str
        Passed to :func:`resilience.probability.probability_rs_robust` and
        :func:`resilience.probability.expected_rounds`.
    rounds : bool
        Also compute the expected number of rounds of each placement.
    probability_options, rounds_options : mapping, optional
        Extra keyword arguments of the two functions (e.g. Monte Carlo ``samples``).

    Returns
    -------
    SubareaScore
    """
    prepared = prepare_subarea(grid, cells, n=n, samples=samples, entropy=entropy, area=area,
                               subarea=subarea)
    if isinstance(prepared, SubareaScore):
        return prepared
    free, placements, est_ss = prepared
    popts = dict(probability_options or {})
    ropts = dict(rounds_options or {})
    probs = np.empty(samples)
    errs = np.empty(samples)
    rnds = np.full(samples, math.nan)
    rnd_err = np.full(samples, math.nan)
    rnd_cut = np.zeros(samples, dtype=bool)
    methods = []
    centres = grid.centres
    for i, placement in enumerate(placements):
        p = link_matrix(link_probability, centres[placement])
        res = probability_rs_robust(p, r, s, method=method, seed=int_seed(est_ss[2 * i]), **popts)
        probs[i] = float(res.value)
        errs[i] = float(res.stderr) if res.stderr is not None else 0.0
        methods.append(str(res.method))
        if rounds:
            rr = expected_rounds(p, r, s, method=method, seed=int_seed(est_ss[2 * i + 1]), **ropts)
            rnds[i] = float(rr.value)
            rnd_err[i] = float(rr.stderr)
            rnd_cut[i] = bool(getattr(rr, "truncated", False))
    if not rounds:
        rnds, rnd_err, rnd_cut = np.empty(0), np.empty(0), np.empty(0, dtype=bool)
    score = SubareaScore(area, subarea, free, True, "", placements.astype(np.intp), probs, errs,
                         tuple(methods), rnds, rnd_err, rnd_cut)
    logger.debug("area %d subarea %d: mean P_r %.4f +- %.4f, mean rounds %.3f",
                 area, subarea, score.mean, score.stderr, score.mean_rounds)
    return score


def select_meetings(
    grid: Grid,
    link_probability: LinkProbability,
    *,
    n: int,
    F: int,
    m: int,
    f: int,
    samples: int = 10,
    seed: int | None = None,
    method: str = "auto",
    rounds: bool = True,
    r: int | None = None,
    s: int | None = None,
    probability_options: Mapping[str, Any] | None = None,
    rounds_options: Mapping[str, Any] | None = None,
    mapper: Mapper = map,
    search: str = "exhaustive",
    search_options: Any = None,
) -> MeetingPlan:
    """Pick the meeting subarea of each area but the last (paper eq. 9, Alg. 1 lines 1-10).

    Parameters
    ----------
    grid : Grid
    link_probability : LinkProbability
        Link model of the environment (from the communication GPs, paper Sec. III-B).
    n : int
        Number of robots, at least 2.
    F : int
        Number of compromised robots tolerated (F-total model); ``(r, s) = (F + 1, F + 1)``
        (LeBlanc et al. 2013, Thm. 6) unless ``r`` / ``s`` are given.
    m, f : int
        Number of areas (vertical strips, :meth:`Grid.areas`) and subareas per area
        (:meth:`Grid.subareas`).
    samples : int
        K, random placements per subarea.
    seed : int, optional
        Root seed; None draws fresh entropy (recorded in :attr:`MeetingPlan.entropy`).
    method : str
        Probability method, see :func:`resilience.probability.probability_rs_robust`.
    rounds : bool
        Also compute the expected number of communication rounds per placement.
    r, s : int, optional
        Override of the robustness parameters.
    probability_options, rounds_options : mapping, optional
        Extra keyword arguments of the resilience functions.
    mapper : callable
        ``map``-like function used to evaluate the subareas (e.g. ``executor.map``); results do
        not depend on it.
    search : {"exhaustive", "adaptive"}
        ``exhaustive`` spends the full budget on every placement (the paper's procedure);
        ``adaptive`` races the subareas of each area and samples the expected rounds to a
        tolerance (:mod:`planning.meeting_search`): the same sb* but for statistical ties, at a
        fraction of the cost; every score keeps its standard error.
    search_options : planning.meeting_search.SearchOptions, optional
        Tolerances and confidence of the adaptive search.

    Returns
    -------
    MeetingPlan

    Raises
    ------
    MeetingError
        If no subarea of some area has n free cells.
    ValueError
        On invalid sizes (see also :meth:`Grid.areas`, :meth:`Grid.subareas`).

    Notes
    -----
    Cost: ``(m - 1) f K`` evaluations of ``P_r`` (and of the expected rounds).
    """
    rr, ss_, entropy = _check_settings(n=n, F=F, m=m, f=f, samples=samples, seed=seed,
                                       search=search, r=r, s=s)
    areas = grid.areas(m)
    blocks = {a: grid.subareas(areas[a], f) for a in range(m - 1)}
    probability_options = dict(probability_options or {})
    rounds_options = dict(rounds_options or {})
    if search == "adaptive":
        from rmipp.planning.meeting_search import SearchOptions, adaptive_meetings

        return adaptive_meetings(
            grid, link_probability, blocks, n=n, r=rr, s=ss_, m=m, f=f, samples=samples,
            entropy=entropy, method=method, rounds=rounds,
            probability_options=probability_options, rounds_options=rounds_options,
            options=search_options or SearchOptions(), mapper=mapper,
        )
    logger.info("selecting meetings: %d areas x %d subareas x %d placements, n=%d, "
                "(r, s)=(%d, %d)", m - 1, f, samples, n, rr, ss_)
    evaluate = partial(
        _evaluate_job, grid, link_probability, n, rr, ss_, samples, entropy, method, rounds,
        probability_options, rounds_options,
    )
    jobs = [(a, j, cells) for a in range(m - 1) for j, cells in enumerate(blocks[a])]
    results = _scores(mapper, evaluate, jobs)
    meetings = [area_meeting(a, tuple(results[a, j] for j in range(f)), n, entropy)
                for a in range(m - 1)]
    return MeetingPlan(tuple(meetings), n, rr, ss_, m, f, samples, entropy)


def _scores(mapper: Mapper, evaluate: Callable[[Any], SubareaScore],
            jobs: list[Any]) -> dict[tuple[int, int], SubareaScore]:
    """Every job's score by (area, subarea), in the order ``mapper`` returns them (logged)."""
    results: dict[tuple[int, int], SubareaScore] = {}
    for done, score in enumerate(mapper(evaluate, jobs), start=1):
        results[score.area, score.subarea] = score
        logger.info(
            "subarea %d/%d (area %d, subarea %d): mean P_r %.4f",
            done, len(jobs), score.area, score.subarea, score.mean,
        )
    return results


def _check_settings(*, n: int, F: int, m: int, f: int, samples: int, seed: int | None,
                    search: str, r: int | None, s: int | None) -> tuple[int, int, int]:
    """``(r, s, entropy)`` of a meeting plan after checking its sizes and settings."""
    for name, value, low in (("n", n, 2), ("m", m, 1), ("f", f, 1), ("samples", samples, 1)):
        if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < low:
            raise ValueError(f"{name} must be an integer >= {low}, got {value!r}")
    if isinstance(F, bool) or not isinstance(F, int | np.integer) or F < 0:
        raise ValueError(f"F must be an integer >= 0, got {F!r}")
    entropy = np.random.SeedSequence(seed).entropy
    if not isinstance(entropy, int):
        raise ValueError(f"seed must be an int or None, got {seed!r}")
    if search not in ("exhaustive", "adaptive"):
        raise ValueError(f"search must be 'exhaustive' or 'adaptive', got {search!r}")
    return F + 1 if r is None else int(r), F + 1 if s is None else int(s), int(entropy)


def area_meeting(
    a: int, scores: tuple[SubareaScore, ...], n: int, entropy: int, chosen: int | None = None
) -> AreaMeeting:
    """The :class:`AreaMeeting` of area ``a``: sb* (highest mean unless ``chosen`` is given)
    and the seeded random sb^r (stream ``spawn_key=(1, a)``)."""
    feasible = [j for j, sc in enumerate(scores) if sc.feasible]
    if not feasible:
        largest = max(sc.cells.size for sc in scores)
        raise MeetingError(
            f"meeting area {a} cannot hold the team: no subarea has {n} free cells "
            f"(largest has {largest})"
        )
    if chosen is None:
        means = np.array([scores[j].mean for j in feasible])
        chosen = feasible[int(np.argmax(means))]
    pick = np.random.default_rng(np.random.SeedSequence(entropy, spawn_key=(1, a)))
    random_sb = feasible[int(pick.integers(len(feasible)))]
    logger.info("area %d: sb* = %d (mean P_r %.4f), sb^r = %d (mean P_r %.4f)",
                a, chosen, scores[chosen].mean, random_sb, scores[random_sb].mean)
    return AreaMeeting(a, chosen, scores, random_sb)


def _evaluate_job(
    grid: Grid,
    link_probability: LinkProbability,
    n: int,
    r: int,
    s: int,
    samples: int,
    entropy: int,
    method: str,
    rounds: bool,
    probability_options: dict[str, Any],
    rounds_options: dict[str, Any],
    job: tuple[int, int, NDArray[np.intp]],
) -> SubareaScore:
    a, j, cells = job
    return evaluate_subarea(
        grid, link_probability, cells, n=n, r=r, s=s, samples=samples, entropy=entropy,
        area=a, subarea=j, method=method, rounds=rounds,
        probability_options=probability_options, rounds_options=rounds_options,
    )


def assign_goals(grid: Grid, starts: ArrayLike, cells: ArrayLike) -> NDArray[np.intp]:
    """Give each robot one meeting cell, minimising the total straight-line distance.

    ``P_r`` does not depend on which robot takes which cell of a placement (robustness is
    invariant under relabelling), so the cells can be matched to the robots freely; this solves
    the linear assignment (Hungarian method, :func:`scipy.optimize.linear_sum_assignment`) on
    the Euclidean distances between start and meeting cell centres.

    Returns
    -------
    ndarray of int, shape (n,)
        ``goals[k]`` is the meeting cell of the robot starting at ``starts[k]``.
    """
    from scipy.optimize import linear_sum_assignment  # here: validation loads no scipy

    s_idx = grid.check_cells(np.asarray(starts).reshape(-1))
    c_idx = grid.check_cells(np.asarray(cells).reshape(-1))
    if s_idx.size != c_idx.size:
        raise ValueError(f"need as many cells as robots, got {c_idx.size} for {s_idx.size}")
    c = grid.centres
    dist = np.linalg.norm(c[s_idx][:, None, :] - c[c_idx][None, :, :], axis=2)
    rows, cols = linear_sum_assignment(dist)
    out = np.empty(s_idx.size, np.intp)
    out[rows] = c_idx[cols]
    return out
