"""Goal cells chosen by P_r (planning.goal_placement) against brute force.

The oracle of P_r enumerates every realisation of the n (n - 1) independent links and checks
each graph with the exact subset checker of :mod:`rmipp.resilience.robustness` (no diagram, no
sampling); the oracle of the choice enumerates every placement of the candidate cells.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rmipp.planning.goal_placement import place_goals
from rmipp.planning.grid import Grid
from rmipp.resilience.robustness import is_rs_robust
from tests.resilience.brute_force import weighted_digraphs

#: A 6 x 4 grid with a wall of blocked cells in column 3 except a door in row 0.
BLOCKED = np.zeros((4, 6), bool)
BLOCKED[1:, 3] = True
GRID = Grid(6, 4, 1.0, blocked=BLOCKED)


def links(a, b):
    """Link probability falling with distance, a tenth across x = 3 (the wall's column)."""
    a, b = np.atleast_2d(a), np.atleast_2d(b)
    d = np.linalg.norm(a[:, None, :] - b[None, :, :], axis=2)
    across = (a[:, None, 0] < 3.0) != (b[None, :, 0] < 3.0)
    return 0.97 * np.exp(-((d / 2.5) ** 2)) * np.where(across, 0.1, 1.0)


def brute_force_pr(cells, r, s):
    """P_r by enumeration of all 2**(n(n-1)) graphs, each checked exactly."""
    pos = GRID.centres[list(cells)]
    p = links(pos, pos)
    adj, weight = weighted_digraphs(p)
    return float(weight[np.asarray(is_rs_robust(adj, r, s))].sum())


def test_brute_force_oracle_agrees_with_a_hand_case():
    # two robots: (1, 1)-robust exactly when at least one link exists
    cells = (0, 1)
    p = links(GRID.centres[[0]], GRID.centres[[1]])[0, 0]
    expected = 1.0 - (1.0 - p) ** 2
    assert brute_force_pr(cells, 1, 1) == pytest.approx(expected, abs=1e-12)


@pytest.mark.parametrize(("candidates", "n", "r"), [
    ((0, 1, 2, 4, 5, 7, 8), 4, 2),    # both sides of the wall, 35 placements
    ((0, 2, 4, 6, 8, 10, 11), 3, 1),  # 35 placements
])
def test_exhaustive_choice_is_the_brute_force_maximum(candidates, n, r):
    got = place_goals(GRID, links, candidates, n=n, r=r, s=r, method="exact")
    assert got.search == "exhaustive"
    oracle = {c: brute_force_pr(c, r, r) for c in itertools.combinations(candidates, n)}
    best = max(oracle.values())
    assert got.probability == pytest.approx(best, abs=1e-9)
    assert oracle[tuple(got.cells.tolist())] == pytest.approx(best, abs=1e-9)
    assert got.evaluations == math.comb(len(candidates), n)


def _neighbours(cells, candidates, radius):
    """Every placement one move away (module doc of planning.goal_placement)."""
    cand = np.asarray(candidates)
    rows, cols = np.divmod(cand, GRID.nx)
    for i, c in enumerate(cells):
        ci, cj = divmod(int(c), GRID.nx)
        for d in cand[(np.abs(rows - ci) <= radius) & (np.abs(cols - cj) <= radius)]:
            if int(d) not in cells:
                yield tuple(sorted([*cells[:i], int(d), *cells[i + 1:]]))


@pytest.mark.parametrize("radius", [1, 2])
@pytest.mark.parametrize("seed_block", [(0, 5, 18), (0, 5, 23), (18, 5, 11)])
def test_local_search_ends_at_a_local_optimum_above_its_seeds(seed_block, radius):
    # the seed placement is the one block of three scattered cells (P_r about 1e-13): the
    # search has to walk to the optimum
    candidates = GRID.free_indices
    n, r = 3, 2
    got = place_goals(GRID, links, candidates, n=n, r=r, s=r, method="exact",
                      exhaustive_limit=0, samples=1, radius=radius, entropy=7, area=1,
                      blocks=[seed_block])
    assert got.search == "local"
    assert got.seed_probability == pytest.approx(brute_force_pr(seed_block, r, r), abs=1e-12)
    assert got.seed_probability < 1e-12 < got.probability
    cells = tuple(got.cells.tolist())
    value = brute_force_pr(cells, r, r)
    assert got.probability == pytest.approx(value, abs=1e-9)
    assert got.probability >= got.seed_probability - 1e-12
    # no single move within the radius improves (brute force over the neighbourhood)
    for other in _neighbours(list(cells), candidates, radius):
        assert brute_force_pr(other, r, r) <= value + 1e-9
    # and on these instances it is the global optimum of all C(21, 3) placements
    best = max(brute_force_pr(c, r, r) for c in itertools.combinations(candidates.tolist(), n))
    assert value == pytest.approx(best, abs=1e-9)


@settings(max_examples=25, deadline=None)
@given(st.sets(st.sampled_from(GRID.free_indices.tolist()), min_size=4, max_size=10),
       st.integers(0, 2**32 - 1), st.integers(0, 1))
def test_cells_are_distinct_candidates_and_depend_only_on_the_inputs(cands, entropy, limit):
    candidates = sorted(cands)
    kwargs = dict(n=3, r=2, s=2, method="exact", entropy=entropy,
                  exhaustive_limit=500 * limit, samples=2)
    got = place_goals(GRID, links, candidates, **kwargs)
    cells = got.cells.tolist()
    assert len(set(cells)) == 3
    assert set(cells) <= set(candidates)
    assert GRID.free[got.cells].all()
    again = place_goals(GRID, links, candidates, **kwargs)
    assert again.cells.tolist() == cells
    assert again.probability == got.probability


def test_monte_carlo_choice_is_seeded():
    kwargs = dict(n=4, r=2, s=2, method="monte_carlo", probability_options={"samples": 400},
                  exhaustive_limit=0, entropy=3, samples=2)
    a = place_goals(GRID, links, GRID.free_indices, **kwargs)
    b = place_goals(GRID, links, GRID.free_indices, **kwargs)
    assert a.method == "monte_carlo"
    assert a.stderr >= 0.0
    assert a.cells.tolist() == b.cells.tolist()
    assert a.probability == b.probability


def test_blocked_cells_are_never_goals():
    blocked = GRID.blocked.reshape(-1).nonzero()[0]
    got = place_goals(GRID, links, np.r_[blocked, 0, 1, 2], n=3, r=1, s=1)
    assert sorted(got.cells.tolist()) == [0, 1, 2]


def test_bad_input_names_the_value():
    with pytest.raises(ValueError, match="needs n = 4 free candidate cells, got 3"):
        place_goals(GRID, links, [0, 1, 2], n=4, r=2, s=2)
    with pytest.raises(ValueError, match="radius must be an integer >= 1, got 0"):
        place_goals(GRID, links, GRID.free_indices, n=3, r=2, s=2, radius=0)
    with pytest.raises(ValueError, match="n must be an integer >= 2"):
        place_goals(GRID, links, GRID.free_indices, n=1, r=1, s=1)
