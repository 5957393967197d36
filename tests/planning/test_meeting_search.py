"""Tests of planning.meeting_search: the adaptive race against the exhaustive search."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rmipp.planning.meeting_search import SearchOptions
from rmipp.planning.meetings import select_meetings
from rmipp.resilience.probability import probability_rs_robust
from rmipp.resilience.rounds import expected_rounds
from tests.planning.test_meetings import link_probability, small_grid

KW = dict(n=5, F=1, m=2, f=4, samples=4, seed=3)
BUDGET = 2000


def _plans(method="monte_carlo", rounds=False, **opts):
    grid = small_grid()
    common = dict(KW, method=method, rounds=rounds, probability_options={"samples": BUDGET})
    exhaustive = select_meetings(grid, link_probability, **common)
    adaptive = select_meetings(
        grid, link_probability, **common, search="adaptive", search_options=SearchOptions(**opts)
    )
    return grid, exhaustive, adaptive


def test_same_choice_and_finalist_scores_bit_for_bit():
    _, exhaustive, adaptive = _plans(winner_budget=True)
    for ex, ad in zip(exhaustive.meetings, adaptive.meetings, strict=True):
        assert ad.chosen == ex.chosen
        # The winner is sampled to the full budget from the exhaustive streams: same numbers.
        np.testing.assert_array_equal(ad.chosen_score.probabilities, ex.chosen_score.probabilities)
        np.testing.assert_array_equal(ad.placement, ex.placement)
        assert (ad.chosen_score.probability_samples == BUDGET).all()
        assert ad.random_subarea == ex.random_subarea


@pytest.mark.parametrize("tolerance", [0.01, 0.02])
def test_winner_is_sampled_to_the_tolerance(tolerance):
    _, exhaustive, adaptive = _plans(tolerance=tolerance, first_batch=100)
    _, _, full = _plans(tolerance=tolerance, first_batch=100, winner_budget=True)
    stopped_early = False
    for ex, ad, fu in zip(exhaustive.meetings, adaptive.meetings, full.meetings, strict=True):
        assert ad.chosen == fu.chosen == ex.chosen  # the race decides sb* before the last batch
        sc = ad.chosen_score
        drawn = sc.probability_samples
        assert (drawn == drawn[0]).all()
        if drawn[0] < BUDGET:
            stopped_early = True
            # below the tolerance (Agresti-Coull errors, as in the race) ...
            hits = np.round(sc.probabilities * drawn)
            p = (hits + 1.0) / (drawn + 2.0)
            se = math.sqrt(np.sum(p * (1 - p) / drawn)) / drawn.size
            assert se < tolerance
            # ... and the first N graphs of the exhaustive streams: a prefix of the same draw
            for k, value in enumerate(sc.probabilities):
                assert abs(value - ex.chosen_score.probabilities[k]) < 5 * math.sqrt(
                    0.25 / drawn[k]
                )
        assert (fu.chosen_score.probability_samples == BUDGET).all()
    assert stopped_early


def test_winner_prefix_is_the_exhaustive_stream():
    from rmipp.planning.meeting_search import Candidate

    rng = np.random.default_rng(2)
    P = rng.uniform(0.3, 1.0, (5, 5))
    np.fill_diagonal(P, 0.0)
    cand = Candidate(0, P[None], [99], [0])
    cand.sample_to(400, 2, 2)
    one = probability_rs_robust(P, 2, 2, method="monte_carlo", samples=400, seed=99)
    assert cand.values[0] == one.value


def test_dropped_subareas_cost_less_and_keep_an_error():
    _, exhaustive, adaptive = _plans(first_batch=100)
    meeting = adaptive.meetings[0]
    drawn = [int(sc.probability_samples.sum()) for sc in meeting.scores if sc.feasible]
    assert sum(drawn) < len(drawn) * KW["samples"] * BUDGET
    for sc in meeting.scores:
        if sc.feasible and sc.subarea != meeting.chosen and sc.probability_samples.max() < BUDGET:
            assert 0.0 < sc.stderr < 1.0
            # An unbiased coarse estimate of the exhaustive score (4 standard errors).
            ex = exhaustive.meetings[0].scores[sc.subarea]
            assert abs(sc.mean - ex.mean) < 4 * math.hypot(sc.stderr, ex.stderr) + 1e-9


def test_full_budget_equals_probability_rs_robust():
    """Graphs drawn in batches are the exhaustive draw: P_r equals the one-call estimate."""
    from rmipp.planning.meeting_search import Candidate

    rng = np.random.default_rng(0)
    P = rng.uniform(0.3, 1.0, (5, 5))
    np.fill_diagonal(P, 0.0)
    cand = Candidate(0, P[None], [1234], [0])
    for total in (100, 300, 1000):
        cand.sample_to(total, 2, 2)
    one = probability_rs_robust(P, 2, 2, method="monte_carlo", samples=1000, seed=1234)
    assert cand.values[0] == one.value
    assert cand.errors[0] == pytest.approx(one.stderr, rel=0.01)


def test_exact_placements_are_not_sampled():
    _, exhaustive, adaptive = _plans(method="auto")
    for ex, ad in zip(exhaustive.meetings, adaptive.meetings, strict=True):
        assert ad.chosen == ex.chosen
        for a, e in zip(ad.scores, ex.scores, strict=True):
            if a.feasible:
                assert set(a.methods) == {"exact"}
                np.testing.assert_array_equal(a.probabilities, e.probabilities)
                assert (a.probability_samples == 0).all()


@pytest.mark.parametrize("scope", ["subarea", "placement"])
def test_rounds_agree_within_their_errors(scope):
    _, exhaustive, adaptive = _plans(rounds=True, rounds_tolerance=0.05, rounds_scope=scope)
    for ex, ad in zip(exhaustive.meetings, adaptive.meetings, strict=True):
        for a, e in zip(ad.scores, ex.scores, strict=True):
            if not a.feasible:
                continue
            finite = np.isfinite(e.rounds)
            assert (np.isfinite(a.rounds) == finite).all()
            gap = np.abs(a.rounds - e.rounds)[finite]
            tol = 5 * np.hypot(a.rounds_stderr, e.rounds_stderr)[finite] + 1e-9
            assert (gap <= tol).all()
            # the subarea's mean, as the mission reports it, against the exhaustive one
            assert abs(a.mean_rounds - e.mean_rounds) <= 5 * math.hypot(
                a.mean_rounds_stderr, e.mean_rounds_stderr
            ) + 1e-9
            if scope == "placement":
                assert (a.rounds_stderr[finite] < 0.05 + 1e-12).all()
            else:
                assert a.mean_rounds_stderr < 0.05 + 1e-12


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("tolerance", 0.0),
        ("confidence", 1.0),
        ("first_batch", 0),
        ("rounds_tolerance", -1.0),
        ("rounds_scope", "area"),
    ],
)
def test_bad_options_raise(field, value):
    with pytest.raises(ValueError, match=field):
        SearchOptions(**{field: value})


def test_unknown_search_raises():
    with pytest.raises(ValueError, match="search must be"):
        select_meetings(small_grid(), link_probability, **KW, search="greedy")


def _counting_runs(monkeypatch) -> list[int]:
    from rmipp.planning import meeting_search

    runs: list[int] = []
    real = meeting_search.simulate_rounds

    def counting(P, r, s, samples, max_rounds, rng):
        runs.append(samples)
        return real(P, r, s, samples, max_rounds, rng)

    monkeypatch.setattr(meeting_search, "simulate_rounds", counting)
    return runs


def test_rounds_take_few_batches_and_meet_their_tolerance(monkeypatch):
    calls = _counting_runs(monkeypatch)
    _, exhaustive, adaptive = _plans(
        rounds=True, rounds_tolerance=0.02, rounds_scope="placement", rounds_batch=200
    )
    simulated = [
        (a.rounds_stderr[k], e.rounds[k], e.rounds_stderr[k], a.rounds[k])
        for ad, ex in zip(adaptive.meetings, exhaustive.meetings, strict=True)
        for a, e in zip(ad.scores, ex.scores, strict=True)
        if a.feasible
        for k in range(a.rounds.size)
        if a.methods[k] == "monte_carlo" and np.isfinite(a.rounds[k])
    ]
    assert simulated  # some placements were simulated
    # Two-stage sampling: a first batch, then (about) the runs its variance asks for.
    assert len(calls) <= 3 * len(simulated)
    assert max(calls) > 200  # a batch larger than the first was drawn
    for err, ex_value, ex_err, ad_value in simulated:
        assert err < 0.02 or err == pytest.approx(0.0)
        assert abs(ad_value - ex_value) <= 5 * math.hypot(err, ex_err) + 1e-9


@pytest.mark.parametrize("tolerance", [0.02, 0.05])
def test_subarea_rounds_meet_the_tolerance_with_fewer_runs(monkeypatch, tolerance):
    runs = _counting_runs(monkeypatch)
    _, exhaustive, per_placement = _plans(
        rounds=True, rounds_tolerance=tolerance, rounds_scope="placement", rounds_batch=200
    )
    placement_runs = sum(runs)
    runs.clear()
    _, _, per_subarea = _plans(rounds=True, rounds_tolerance=tolerance)
    subarea_runs = sum(runs)
    assert subarea_runs < placement_runs / 2  # K = 4 placements: the mean needs fewer runs
    checked = 0
    for ex, pl, sa in zip(exhaustive.meetings, per_placement.meetings, per_subarea.meetings,
                          strict=True):
        assert sa.chosen == pl.chosen == ex.chosen  # the rounds never decide sb*
        for e, a in zip(ex.scores, sa.scores, strict=True):
            if not a.feasible or not np.isfinite(e.rounds).all():
                continue
            checked += 1
            # the stated error of the subarea's mean: within the target ...
            assert a.mean_rounds_stderr < tolerance + 1e-12
            # ... and honest: the exhaustive mean (10,000 runs a placement) lies within it
            assert abs(a.mean_rounds - e.mean_rounds) <= 5 * math.hypot(
                a.mean_rounds_stderr, e.mean_rounds_stderr
            ) + 1e-9
    assert checked


def test_neyman_allocation_meets_its_target_and_favours_the_spread(monkeypatch):
    """A placement whose rounds vary more gets more runs; the target variance holds."""
    from rmipp.planning.meeting_search import SearchOptions, _rounds_of_subarea, _RoundsSample

    n, r, s = 5, 2, 2
    sure = np.full((n, n), 0.97)
    weak = np.full((n, n), 0.45)
    for P in (sure, weak):
        np.fill_diagonal(P, 0.0)
    options = SearchOptions(rounds_tolerance=0.03, rounds_batch=30)
    samples = [_RoundsSample(sure, 1), _RoundsSample(weak, 2)]
    _rounds_of_subarea(samples, 2, r, s, options)
    assert samples[1].runs > samples[0].runs
    assert sum(x.variance / x.runs for x in samples) <= (2 * 0.03) ** 2
    # against the exact expected rounds of the robustness diagram (n = 5)
    for x, P in ((samples[0], sure), (samples[1], weak)):
        exact = expected_rounds(P, r, s, method="exact")
        assert exact.method == "exact"
        # (+ 3 / runs: when every run took the same rounds the sample variance is 0, and the
        # rule of three bounds the chance of a different count at 95 %)
        assert abs(x.mean - exact.value) <= 5 * x.stderr + 3 / x.runs
