from __future__ import annotations

import functools
import itertools

import numpy as np
import pytest

from rmipp.planning.grid import Grid
from rmipp.planning.meetings import (
    MeetingError,
    assign_goals,
    evaluate_subarea,
    link_matrix,
    select_meetings,
)
from rmipp.resilience.probability import probability_rs_robust

HOT = np.array([1.0, 4.5])  # inside subarea 2 (upper-left block) of area 0 below


def link_probability(a, b):
    """Distance-decaying links, strongest near HOT: one subarea is clearly best."""
    a = np.asarray(a, float)
    b = np.asarray(b, float)
    qa = 0.55 + 0.44 * np.exp(-np.sum((a - HOT) ** 2, axis=1) / 4.0)
    qb = 0.55 + 0.44 * np.exp(-np.sum((b - HOT) ** 2, axis=1) / 4.0)
    d = np.linalg.norm(a[:, None, :] - b[None, :, :], axis=2)
    return qa[:, None] * qb[None, :] * np.exp(-d / 8.0)


def small_grid(blocked=None) -> Grid:
    # 8 x 6 cells of 1 m; m = 2 -> area 0 is columns 0-3; f = 4 -> 2 x 2 blocks of 3 x 2 cells
    return Grid(8, 6, 1.0, (0.0, 0.0), blocked)


# ---------------------------------------------------------------- independent brute force


def robust_by_definition(adj: np.ndarray, r: int, s: int) -> bool:
    """(r, s)-robustness straight from LeBlanc et al. 2013, Def. 5 (adj[u, v]: u -> v)."""
    n = len(adj)
    nodes = range(n)
    for assign in itertools.product((0, 1, 2), repeat=n):
        s1 = [i for i in nodes if assign[i] == 1]
        s2 = [i for i in nodes if assign[i] == 2]
        if not s1 or not s2:
            continue

        def x(sub):
            return sum(1 for i in sub if sum(adj[j, i] for j in nodes if j not in sub) >= r)

        x1, x2 = x(s1), x(s2)
        if not (x1 == len(s1) or x2 == len(s2) or x1 + x2 >= s):
            return False
    return True


@functools.lru_cache(maxsize=8)
def all_graphs(n: int, r: int, s: int):
    edges = [(u, v) for u in range(n) for v in range(n) if u != v]
    bits = np.array(list(itertools.product((0, 1), repeat=len(edges))), dtype=bool)
    robust = np.empty(len(bits), dtype=bool)
    for g, row in enumerate(bits):
        adj = np.zeros((n, n), dtype=bool)
        for (u, v), b in zip(edges, row, strict=True):
            adj[u, v] = b
        robust[g] = robust_by_definition(adj, r, s)
    return edges, bits, robust


def brute_force_pr(p: np.ndarray, r: int, s: int) -> float:
    edges, bits, robust = all_graphs(len(p), r, s)
    q = np.array([p[u, v] for u, v in edges])
    weights = np.prod(np.where(bits, q, 1.0 - q), axis=1)
    return float(weights[robust].sum())


def brute_force_rounds(p: np.ndarray, r: int, s: int) -> float:
    """E[T] = sum_t P(union of t realised graphs is not robust); union link prob 1-(1-p)^t."""
    total, t = 1.0, 1
    while True:
        term = 1.0 - brute_force_pr(1.0 - (1.0 - p) ** t, r, s)
        total += term
        t += 1
        if term < 1e-13 or t > 10_000:
            return total


def placements_pr(grid, cells, n):
    return [brute_force_pr(link_matrix(link_probability, grid.centres[list(c)]), 2, 2)
            for c in itertools.combinations(cells.tolist(), n)]


# ---------------------------------------------------------------- tests


def test_brute_force_checker_agrees_with_known_graphs():
    complete = ~np.eye(4, dtype=bool)
    assert robust_by_definition(complete, 2, 2)
    ring = np.roll(np.eye(4, dtype=bool), 1, axis=1)
    assert not robust_by_definition(ring, 2, 2)
    assert robust_by_definition(ring, 1, 1)


@pytest.mark.parametrize("n", [3, 4])
def test_chosen_subarea_is_brute_force_argmax(n):
    grid = small_grid()
    plan = select_meetings(grid, link_probability, n=n, F=1, m=2, f=4, samples=6, seed=3,
                           method="exact")
    assert len(plan.meetings) == 1  # the last area has no meeting
    meeting = plan.meetings[0]
    blocks = grid.subareas(0, 4, m=2)
    # every recorded P_r equals the hand-written brute force for the recorded placement
    for j, score in enumerate(meeting.scores):
        np.testing.assert_array_equal(score.cells, blocks[j])
        assert score.placements.shape == (6, n)
        for cells, value in zip(score.placements, score.probabilities, strict=True):
            assert len(set(cells.tolist())) == n
            assert set(cells.tolist()) <= set(blocks[j].tolist())
            p = link_matrix(link_probability, grid.centres[cells])
            assert value == pytest.approx(brute_force_pr(p, 2, 2), abs=1e-12)
        assert score.mean == pytest.approx(np.mean(score.probabilities))
        assert score.stderr == pytest.approx(np.std(score.probabilities, ddof=1) / np.sqrt(6))
        assert score.spread == pytest.approx(np.std(score.probabilities))
    # the choice is the argmax of the exact expected P_r over *all* placements of each subarea
    exact_means = [np.mean(placements_pr(grid, b, n)) for b in blocks]
    assert meeting.chosen == int(np.argmax(exact_means))
    # ... and the same with the library's exact (BDD) probability, subarea by subarea
    bdd_means = [
        np.mean([probability_rs_robust(link_matrix(link_probability, grid.centres[list(c)]), 2, 2,
                                       method="exact").value
                 for c in itertools.combinations(b.tolist(), n)])
        for b in blocks
    ]
    np.testing.assert_allclose(bdd_means, exact_means, atol=1e-12)
    assert meeting.chosen == int(np.nanargmax(meeting.means))
    assert meeting.chosen == 2
    best = meeting.chosen_score
    np.testing.assert_array_equal(meeting.placement, best.placements[np.argmax(best.probabilities)])
    assert meeting.probability == best.probabilities.max()
    np.testing.assert_array_equal(plan.goal_cells(0), meeting.placement)
    with pytest.raises(ValueError, match="area 1 has no meeting"):
        plan.goal_cells(1)


def test_expected_rounds_match_series_oracle():
    grid = small_grid()
    plan = select_meetings(grid, link_probability, n=3, F=1, m=2, f=4, samples=3, seed=5,
                           method="exact")
    for score in plan.meetings[0].scores:
        for cells, rounds in zip(score.placements, score.rounds, strict=True):
            p = link_matrix(link_probability, grid.centres[cells])
            assert rounds == pytest.approx(brute_force_rounds(p, 2, 2), rel=1e-6)
        assert score.mean_rounds == pytest.approx(np.mean(score.rounds))
    means = plan.meetings[0].means
    rounds = np.array([s.mean_rounds for s in plan.meetings[0].scores])
    assert rounds[np.argmax(means)] < rounds[np.argmin(means)]


def scores_of(plan):
    return [(s.area, s.subarea, s.placements.tobytes(), s.probabilities.tobytes(),
             s.probability_stderr.tobytes(), s.rounds.tobytes(), s.rounds_stderr.tobytes())
            for meeting in plan.meetings for s in meeting.scores]


@pytest.mark.parametrize("method", ["exact", "auto", "monte_carlo"])
def test_reproducible_and_independent_of_evaluation_order(method):
    grid = Grid(12, 6, 1.0)
    kw = {"n": 3, "F": 1, "m": 3, "f": 4, "samples": 4, "seed": 11, "method": method,
          "probability_options": {"samples": 500}, "rounds_options": {"samples": 200}}
    a = select_meetings(grid, link_probability, **kw)
    b = select_meetings(grid, link_probability, **kw)
    assert scores_of(a) == scores_of(b)

    def backwards(fn, jobs):
        return [fn(job) for job in reversed(list(jobs))]

    c = select_meetings(grid, link_probability, mapper=backwards, **kw)
    assert scores_of(c) == scores_of(a)
    # one subarea evaluated alone, out of context, gives the same numbers
    block = grid.subareas(1, 4, m=3)[3]
    alone = evaluate_subarea(grid, link_probability, block, n=3, r=2, s=2, samples=4,
                             entropy=a.entropy, area=1, subarea=3, method=method,
                             probability_options={"samples": 500},
                             rounds_options={"samples": 200})
    ref = a.meetings[1].scores[3]
    np.testing.assert_array_equal(alone.placements, ref.placements)
    np.testing.assert_array_equal(alone.probabilities, ref.probabilities)
    np.testing.assert_array_equal(alone.rounds, ref.rounds)
    if method == "monte_carlo":
        assert set(ref.methods) == {"monte_carlo"}
        p = ref.probabilities
        np.testing.assert_allclose(ref.probability_stderr, np.sqrt(p * (1 - p) / 500))
    assert [m.random_subarea for m in a.meetings] == [m.random_subarea for m in c.meetings]
    # a different seed draws different placements
    d = select_meetings(grid, link_probability, **{**kw, "seed": 12})
    assert scores_of(d) != scores_of(a)
    # seed=None records its entropy, which reproduces the plan
    e = select_meetings(grid, link_probability, **{**kw, "seed": None})
    f = select_meetings(grid, link_probability, **{**kw, "seed": e.entropy})
    assert scores_of(e) == scores_of(f)


def test_subarea_too_small_is_recorded_and_never_chosen():
    blocked = np.zeros((6, 8), dtype=bool)
    blocked[3:6, 0:2] = True  # subarea 2 (upper-left, the best one) fully blocked but 0 cells
    blocked[3, 0] = False  # ... one free cell left
    grid = small_grid(blocked)
    plan = select_meetings(grid, link_probability, n=3, F=1, m=2, f=4, samples=3, seed=0,
                           method="exact")
    meeting = plan.meetings[0]
    small = meeting.scores[2]
    assert not small.feasible
    assert "subarea 2 of area 0 has 1 free cells" in small.reason
    assert np.isnan(small.mean)
    assert meeting.chosen != 2
    assert meeting.random_subarea != 2
    assert meeting.scores[meeting.chosen].feasible


def test_area_that_cannot_hold_the_team_raises():
    blocked = np.zeros((6, 8), dtype=bool)
    blocked[:, 0:4] = True
    blocked[0, 0] = blocked[5, 3] = False
    with pytest.raises(MeetingError, match="meeting area 0 cannot hold the team"):
        select_meetings(small_grid(blocked), link_probability, n=3, F=1, m=2, f=4, samples=2,
                        seed=0, method="exact")


def test_random_subarea_is_seeded_and_uniform():
    grid = Grid(42, 6, 1.0)
    kw = {"n": 2, "F": 0, "m": 21, "f": 4, "samples": 1, "seed": 7, "rounds": False,
          "method": "exact"}
    plan = select_meetings(grid, link_probability, **kw)
    chosen = [m.random_subarea for m in plan.meetings]
    again = select_meetings(grid, link_probability, **kw)
    assert chosen == [m.random_subarea for m in again.meetings]
    assert set(chosen) == {0, 1, 2, 3}  # 20 areas: every subarea drawn at least once
    assert all(s.rounds.size == 0 for s in plan.meetings[0].scores)


def test_link_matrix_validation():
    pos = np.zeros((3, 2))
    with pytest.raises(ValueError, match=r"shape \(2, 2\), expected \(3, 3\)"):
        link_matrix(lambda a, b: np.zeros((2, 2)), pos)
    with pytest.raises(ValueError, match="outside"):
        link_matrix(lambda a, b: np.full((3, 3), 1.5), pos)
    p = link_matrix(lambda a, b: np.full((3, 3), 0.5), pos)
    assert np.all(np.diag(p) == 0)


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"n": 1}, "n must be an integer >= 2"),
    ({"F": -1}, "F must be"),
    ({"samples": 0}, "samples must be"),
    ({"m": 9}, "m = 9 areas do not fit"),
    ({"f": 7}, "do not fit"),
])
def test_select_meetings_validation(kwargs, match):
    kw = {"n": 3, "F": 1, "m": 2, "f": 4, "samples": 2, "seed": 0, **kwargs}
    with pytest.raises(ValueError, match=match):
        select_meetings(small_grid(), link_probability, **kw)


def test_assign_goals_minimises_total_distance():
    grid = Grid(10, 10, 1.0)
    rng = np.random.default_rng(2)
    for _ in range(5):
        starts = rng.choice(100, 4, replace=False)
        cells = rng.choice(100, 4, replace=False)
        goals = assign_goals(grid, starts, cells)
        assert sorted(goals.tolist()) == sorted(cells.tolist())
        c = grid.centres

        def total(g, c=c, starts=starts):
            return sum(np.linalg.norm(c[s] - c[t]) for s, t in zip(starts, g, strict=True))

        best = min(total(p) for p in itertools.permutations(cells.tolist()))
        assert total(goals) == pytest.approx(best)
    with pytest.raises(ValueError, match="as many cells as robots"):
        assign_goals(grid, [0, 1], [2])


def test_link_matrix_accepts_certain_links_and_zeroes_the_diagonal():
    """Probabilities 0 and 1 are valid (e.g. a link the survey always saw)."""
    pos = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]])
    p = link_matrix(lambda a, b: np.ones((len(a), len(b))), pos)
    np.testing.assert_array_equal(p, 1.0 - np.eye(3))
    q = link_matrix(lambda a, b: np.zeros((len(a), len(b))), pos)
    np.testing.assert_array_equal(q, np.zeros((3, 3)))
    with pytest.raises(ValueError, match="outside"):
        link_matrix(lambda a, b: np.full((len(a), len(b)), 1.0 + 1e-9), pos)
