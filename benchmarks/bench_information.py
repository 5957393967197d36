"""Greedy mutual-information picks on the paper's 625-cell grid (25 x 25 cells of 1 m).

Targets: one greedy pick (``greedy_mi(..., 1)`` including the O(N^3) set-up, as the team
planner calls it for each robot) under 20 ms; the marginal cost of a further pick (rank-one
updates) far below that; and the speed-up over the naive loop (direct solves per candidate)
measured in the same run. The naive pick is timed on a subset of candidates and scaled to all
625, since its cost is the same for every candidate.

Run: ``.venv/bin/python -m pytest benchmarks/bench_information.py --benchmark-enable
-p no:cacheprovider -s``.
"""

from __future__ import annotations

import time

import numpy as np
import pytest

from rmipp.planning.gp import se_kernel
from rmipp.planning.information import greedy_mi, lazy_greedy_mi
from rmipp.planning.information_reference import naive_greedy_mi

SIDE = 25
NAIVE_CANDIDATES = 12


@pytest.fixture(scope="module")
def setting():
    xs = np.arange(SIDE) + 0.5
    gx, gy = np.meshgrid(xs, xs)
    cells = np.column_stack([gx.ravel(), gy.ravel()])
    cov = se_kernel(cells, None, 1.0, 3.0) + 0.1**2 * np.eye(len(cells))
    rng = np.random.default_rng(0)
    sensed = rng.choice(len(cells), size=40, replace=False)  # earlier measurements and paths
    area = cells[:, 0] < SIDE / 3  # first of three areas
    return cov, area, sensed


def _naive_seconds_per_pick(cov, area, sensed):
    """Naive pick time on NAIVE_CANDIDATES candidates, scaled to every candidate of the area."""
    subset = np.flatnonzero(area & ~np.isin(np.arange(len(cov)), sensed))
    best = np.inf
    for _ in range(2):
        start = time.perf_counter()
        naive_greedy_mi(cov, 1, candidates=subset[:NAIVE_CANDIDATES], sensed=sensed)
        best = min(best, time.perf_counter() - start)
    return best / NAIVE_CANDIDATES * subset.size, subset.size


def test_one_greedy_pick_625(benchmark, setting):
    cov, area, sensed = setting
    sel = benchmark(greedy_mi, cov, 1, candidates=area, sensed=sensed)
    assert sel.indices.size == 1
    naive_s, n_cand = _naive_seconds_per_pick(cov, area, sensed)
    fast_s = benchmark.stats.stats.min
    benchmark.extra_info.update(
        target_ms=20, naive_ms_per_pick=round(naive_s * 1e3, 1), candidates=n_cand,
        speedup=round(naive_s / fast_s, 1),
    )
    print(
        f"\none greedy pick on {len(cov)} cells ({n_cand} candidates): fast {fast_s * 1e3:.1f} ms,"
        f" naive {naive_s * 1e3:.0f} ms (scaled from {NAIVE_CANDIDATES} candidates),"
        f" speed-up {naive_s / fast_s:.0f}x"
    )


def test_one_greedy_pick_625_all_candidates(benchmark, setting):
    cov, _, _ = setting
    sel = benchmark(greedy_mi, cov, 1)
    assert sel.indices.size == 1


@pytest.mark.parametrize("method", [greedy_mi, lazy_greedy_mi], ids=["greedy", "lazy"])
def test_fifty_picks_625(benchmark, setting, method):
    cov, _, sensed = setting
    sel = benchmark.pedantic(method, args=(cov, 50), kwargs={"sensed": sensed}, rounds=3)
    assert sel.indices.size == 50
    one = greedy_mi(cov, 1, sensed=sensed)
    assert one.indices[0] == sel.indices[0]
    per_pick = benchmark.stats.stats.min / 50
    benchmark.extra_info["ms_per_pick_amortised"] = round(per_pick * 1e3, 2)
    print(f"\n50 picks ({method.__name__}): {per_pick * 1e3:.2f} ms per pick amortised")


def _gains_whole_inverse(cov, candidates, sensed):
    """The information gains as computed before the candidates-last factorisation (6f077e7):
    the Cholesky factor of S_UU in index order and the inverse of all of it."""
    from scipy.linalg import lapack, solve_triangular

    n = len(cov)
    sens = np.zeros(n, bool)
    sens[sensed] = True
    cand = np.flatnonzero(candidates & ~sens)
    u = np.flatnonzero(~sens)
    chol, _ = lapack.dpotrf(cov[np.ix_(u, u)].T, lower=1, clean=1)
    inv_l, _ = lapack.dtrtri(chol, lower=1)
    prec = np.einsum("ij,ij->j", inv_l, inv_l)
    upos = np.full(n, -1)
    upos[u] = np.arange(u.size)
    a = np.flatnonzero(sens)
    chol_a, _ = lapack.dpotrf(cov[np.ix_(a, a)].T, lower=1, clean=1)
    w = solve_triangular(chol_a, cov[np.ix_(cand, a)].T, lower=True)
    cond = np.diag(cov)[cand] - np.einsum("ij,ij->j", w, w)
    out = np.full(n, -np.inf)
    out[cand] = 0.5 * (np.log(cond) + np.log(prec[upos[cand]]))
    return out


def test_gains_candidates_last_against_the_whole_inverse(setting):
    """information_gains (the candidates' block of the factor inverted) against the previous
    computation (the whole factor inverted), same run, min of 20 calls each; same gains to
    1e-10 and the same argmax."""
    from rmipp.planning.information import information_gains

    cov, area, sensed = setting
    times = {}
    for name, fn in (("previous", lambda: _gains_whole_inverse(cov, area, sensed)),
                     ("now", lambda: information_gains(cov, candidates=area, sensed=sensed,
                                                       check=False))):
        best = np.inf
        for _ in range(20):
            start = time.process_time()
            out = fn()
            best = min(best, time.process_time() - start)
        times[name] = (best, out)
    (old_s, old), (new_s, new) = times["previous"], times["now"]
    finite = np.isfinite(old)
    np.testing.assert_allclose(new[finite], old[finite], rtol=1e-10, atol=1e-12)
    assert int(np.argmax(new)) == int(np.argmax(old))
    print(f"gains: previous {old_s * 1e3:.2f} ms, now {new_s * 1e3:.2f} ms CPU, "
          f"{old_s / new_s:.2f}x")
