"""Wilson intervals (sim/experiments/intervals.py).

Oracles: the published values of Newcombe (1998), Table II, method 3 (Wilson score without
continuity correction), and an independent inversion of the score test with a root finder.
"""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy import optimize, stats

from rmipp.sim.experiments.intervals import (
    MIN_INFORMATIVE_RUNS,
    interval_note,
    wilson_interval,
    wilson_mean,
)
from rmipp.sim.experiments.tables import rule_summary, table_two


@pytest.mark.parametrize(
    ("x", "n", "low", "high"),
    [
        (81, 263, 0.2553, 0.3662),
        (15, 148, 0.0624, 0.1605),
        (0, 20, 0.0, 0.1611),
        (1, 29, 0.0061, 0.1718),
    ],
)
def test_wilson_matches_newcombe_1998(x, n, low, high) -> None:
    got = wilson_interval(x / n, n)
    assert got == pytest.approx((low, high), abs=6e-5)


@given(st.integers(1, 400), st.floats(0.0, 1.0), st.sampled_from([0.8, 0.9, 0.95, 0.99]))
def test_wilson_inverts_the_score_test_and_stays_in_unit_interval(n, p, confidence) -> None:
    low, high = wilson_interval(p, n, confidence)
    assert 0.0 <= low <= p <= high <= 1.0
    z = stats.norm.ppf(0.5 + confidence / 2)

    def score(q: float) -> float:
        return (p - q) ** 2 - z * z * q * (1 - q) / n

    if p == 0.0:
        assert low == 0.0
    if p == 1.0:
        assert high == 1.0
    # The two roots of the score equation bracket p (endpoints excluded: at p = 0 or 1 the
    # equation also vanishes at p itself).
    if 1e-6 < p < 1.0 - 1e-6:
        assert low == pytest.approx(optimize.brentq(score, 0.0, p), abs=1e-9)
        assert high == pytest.approx(optimize.brentq(score, p, 1.0), abs=1e-9)


def test_wilson_rejects_bad_input() -> None:
    with pytest.raises(ValueError, match="proportion"):
        wilson_interval(1.2, 5)
    with pytest.raises(ValueError, match="n must be"):
        wilson_interval(0.5, 0)
    with pytest.raises(ValueError, match="proportions must be"):
        wilson_mean([0.5, 1.5])


def test_two_runs_near_one_stay_below_one_and_say_so() -> None:
    # The case of the issue: a t interval over two runs gave [0.9772, 1.014].
    e = wilson_mean([0.9910, 0.9998])
    assert 0.0 <= e.low <= e.mean <= e.high <= 1.0
    assert interval_note(2).startswith("Note: 2 run(s)")
    assert interval_note(MIN_INFORMATIVE_RUNS) == ""


def _line(seed, probability, robust):
    meeting = {
        "subarea": 1, "planned_probability": probability, "planned_rounds": 1.0,
        "random_probability": probability / 2, "random_rounds": 2.0, "probability": probability,
        "rounds": 1, "robust": robust,
    }
    robot = {"attacked": False, "err_signal": 0.1, "err_length": 0.1, "err_field": 0.1,
             "rmse": 0.1, "tracking_error": 0.0, "localization_error": 0.0}
    return {"scenario": "s", "seed": seed, "rule": "wmsr", "status": "ok",
            "record": {"robots": [robot], "meetings": [meeting]}}


def test_tables_use_wilson_for_proportions() -> None:
    lines = [_line(0, 0.991, True), _line(1, 0.9998, False)]
    row = next(r for r in table_two(lines) if r.metric == "probability")
    assert row.realised.high <= 1.0
    assert row.best.high <= 1.0
    summary = rule_summary(lines, ["robust", "probability", "err_field"])["wmsr"]
    assert summary["robust"].mean == 0.5
    assert (summary["robust"].low, summary["robust"].high) == wilson_interval(0.5, 2)
    assert math.isnan(summary["err_field"].low) is False


def test_reproduce_tables_state_the_runs_and_warn_below_ten() -> None:
    from rmipp.sim.commands.reproduce import tables_markdown

    lines = [_line(0, 0.991, True), _line(1, 0.9998, True)]
    for line in lines:
        line["scenario"] = "paper_n4_f1"
    lines += [dict(line, rule="linear") for line in lines]
    big = tables_markdown(lines, 1000, "kinematic")
    assert "1000 runs per configuration" in big
    assert "not informative" not in big
    small = tables_markdown(lines, 2, "kinematic")
    assert "not informative" in small
    assert "Table I b" in small
