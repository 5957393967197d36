"""Tables I and II: statistics against scipy, aggregation against hand computation, writers."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import stats

from rmipp.sim.experiments.tables import (
    Estimate,
    load_paper_values,
    markdown_table,
    markdown_table_one,
    markdown_table_two,
    mean_ci,
    paired_difference,
    parse_markdown_tables,
    per_run_metrics,
    read_csv,
    rule_summary,
    table_one,
    table_one_csv,
    table_two,
    table_two_csv,
    write_csv,
)

PAPER_TEXT = Path(__file__).resolve().parents[4] / "shared" / "seed" / "000_0aa1ac0918b06d0a.txt"


def robot(attacked: bool, err_signal: float, err_length: float, err_field: float) -> dict:
    return {
        "name": "r",
        "attacked": attacked,
        "err_signal": err_signal,
        "err_length": err_length,
        "err_field": err_field,
        "rmse": err_field,
        "tracking_error": 0.1,
        "localization_error": 0.2,
    }


def meeting(subarea, p_star, n_star, p_rand, n_rand, p_real, rounds) -> dict:
    return {
        "subarea": subarea,
        "planned_probability": p_star,
        "planned_rounds": n_star,
        "random_probability": p_rand,
        "random_rounds": n_rand,
        "probability": p_real,
        "rounds": rounds,
    }


def line(config: str, seed: int, rule: str, robots, meetings, status: str = "ok") -> dict:
    out = {"scenario": config, "seed": seed, "rule": rule, "status": status}
    if status == "ok":
        out["record"] = {"robots": robots, "meetings": meetings}
    else:
        out["error"] = "RuntimeError: boom"
    return out


def synthetic(config: str, seeds, r_errs, nr_errs) -> list[dict]:
    """Three robots (robot 0 attacked with huge errors that must be ignored)."""
    out = []
    for seed, (a, b) in zip(seeds, zip(r_errs, nr_errs, strict=True), strict=True):
        for rule, e in (("wmsr", a), ("linear", b)):
            robots = [robot(True, 99.0, 99.0, 99.0), robot(False, e, 2 * e, 3 * e)]
            robots.append(robot(False, e + 0.5, 2 * e + 0.5, 3 * e + 0.5))
            meetings = [
                meeting(1, 0.5 + e, 2.0, 0.2, 4.0, 0.6, 1),
                meeting(3, 0.7 + e, 1.0, 0.1, 6.0, 0.8, 3),
                meeting(None, None, None, None, None, 0.9, 7),  # final meeting at the goals
            ]
            out.append(line(config, seed, rule, robots, meetings))
    return out


# ------------------------------------------------------------------------------ statistics
@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.floats(-1e3, 1e3, allow_nan=False), min_size=2, max_size=40),
    st.sampled_from([0.8, 0.9, 0.95, 0.99]),
)
def test_mean_ci_matches_scipy_t_interval(values, confidence):
    e = mean_ci(values, confidence)
    x = np.asarray(values)
    assert e.n == len(values)
    assert e.mean == pytest.approx(x.mean(), abs=1e-9)
    sem = stats.sem(x)
    if sem == 0.0:
        assert e.low == pytest.approx(e.mean)
        assert e.high == pytest.approx(e.mean)
        return
    low, high = stats.t.interval(confidence, len(x) - 1, loc=x.mean(), scale=sem)
    assert e.low == pytest.approx(low, rel=1e-9, abs=1e-9)
    assert e.high == pytest.approx(high, rel=1e-9, abs=1e-9)


def test_mean_ci_hand_computed():
    # mean 2, sample sd 1, n = 3: half width t_{0.975, 2} / sqrt(3) = 4.302653 / 1.732051.
    e = mean_ci([1.0, 2.0, 3.0])
    assert e.mean == 2.0
    assert e.std == 1.0
    assert e.half_width == pytest.approx(4.302652729749464 / math.sqrt(3.0), rel=1e-12)


def test_mean_ci_small_and_nan():
    assert mean_ci([]).n == 0
    assert math.isnan(mean_ci([]).mean)
    one = mean_ci([4.0, math.nan])
    assert one.n == 1
    assert one.mean == 4.0
    assert math.isnan(one.low)
    assert one.format() == "4"
    assert mean_ci([]).format() == "-"
    with pytest.raises(ValueError, match="confidence must be in"):
        mean_ci([1.0, 2.0], confidence=1.5)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.tuples(st.floats(-50, 50), st.floats(-50, 50)), min_size=3, max_size=30))
def test_paired_difference_matches_ttest_rel(pairs):
    a = {seed: p[0] for seed, p in enumerate(pairs)}
    b = {seed: p[1] for seed, p in enumerate(pairs)}
    e = paired_difference(a, b)
    d = np.array([y - x for x, y in pairs])
    assert e.mean == pytest.approx(d.mean(), abs=1e-9)
    if np.ptp(d) < 1e-6:  # degenerate: ttest_rel gives NaN
        return
    ci = stats.ttest_rel([y for _, y in pairs], [x for x, _ in pairs]).confidence_interval(0.95)
    assert e.low == pytest.approx(ci.low, rel=1e-7, abs=1e-7)
    assert e.high == pytest.approx(ci.high, rel=1e-7, abs=1e-7)


def test_paired_difference_uses_common_seeds_only():
    e = paired_difference({0: 1.0, 1: 2.0, 2: 5.0}, {1: 4.0, 2: 6.0, 3: 100.0})
    assert e.n == 2
    assert e.mean == pytest.approx(1.5)


# ------------------------------------------------------------------------------ aggregation
def test_per_run_metrics_ignores_attackers_and_goal_meeting():
    rec = synthetic("c", [0], [0.1], [1.0])[0]["record"]
    m = per_run_metrics(rec)
    assert m["err_signal"] == pytest.approx((0.1 + 0.6) / 2)
    assert m["err_length"] == pytest.approx((0.2 + 0.7) / 2)
    assert m["err_field"] == pytest.approx((0.3 + 0.8) / 2)
    assert m["planned_probability"] == pytest.approx((0.6 + 0.8) / 2)
    assert m["random_rounds"] == pytest.approx(5.0)
    assert m["rounds"] == pytest.approx(2.0)  # the goal meeting's 7 rounds are not sb* rounds


def test_table_one_known_answer():
    r = [0.1, 0.2, 0.3, 0.6]
    nr = [1.0, 1.5, 1.1, 2.0]
    lines = synthetic("cfg", [3, 4, 5, 6], r, nr)
    lines.append(line("cfg", 7, "wmsr", None, None, status="error"))  # failed runs are skipped
    paper = {"configurations": {"cfg": {"table1": {"err_signal": {"R": 0.5, "NR": 2.0}}}}}
    rows = table_one(lines, paper)
    assert [row.metric for row in rows] == ["err_signal", "err_length", "err_field"]
    sig = rows[0]
    per_run_r = [e + 0.25 for e in r]
    per_run_nr = [e + 0.25 for e in nr]
    assert sig.resilient.n == 4
    assert sig.resilient.mean == pytest.approx(np.mean(per_run_r))
    assert sig.non_resilient.mean == pytest.approx(np.mean(per_run_nr))
    ci = stats.ttest_rel(per_run_nr, per_run_r).confidence_interval()
    assert (sig.difference.low, sig.difference.high) == pytest.approx((ci.low, ci.high))
    assert sig.ratio_resilient == pytest.approx(np.mean(per_run_r) / 0.5)
    assert sig.ratio_non_resilient == pytest.approx(np.mean(per_run_nr) / 2.0)
    assert math.isnan(rows[1].paper_resilient)
    assert math.isnan(rows[1].ratio_resilient)
    assert rows[2].resilient.mean == pytest.approx(np.mean([3 * e + 0.25 for e in r]))


def test_table_two_known_answer():
    r = [0.0, 0.1, 0.2]
    lines = synthetic("a", [0, 1, 2], r, [1.0, 1.0, 1.0]) + synthetic("b", [0], [0.0], [0.0])
    rows = table_two(lines, load_paper_values())
    assert [(row.configuration, row.metric) for row in rows] == [
        ("a", "probability"),
        ("a", "rounds"),
        ("b", "probability"),
        ("b", "rounds"),
    ]
    p = rows[0]
    assert p.best.mean == pytest.approx(np.mean([0.6 + e for e in r]))
    assert p.random.mean == pytest.approx(0.15)
    assert p.difference.mean == pytest.approx(0.15 - np.mean([0.6 + e for e in r]))
    assert p.realised.mean == pytest.approx(0.7)
    assert rows[1].best.mean == pytest.approx(1.5)
    assert rows[1].random.mean == pytest.approx(5.0)
    assert rows[1].realised.mean == pytest.approx(2.0)
    assert rows[2].best.n == 1
    assert math.isnan(rows[2].best.low)


def test_tables_attach_paper_values_by_configuration_name():
    lines = synthetic("paper_n6_f2", [0, 1], [0.1, 0.2], [1.0, 1.1])
    paper = load_paper_values()
    one = table_one(lines, paper)
    assert one[0].paper_resilient == 0.0151
    assert one[2].paper_non_resilient == 7.9577
    two = table_two(lines, paper)
    assert two[0].paper_best == 0.223
    assert two[1].paper_random == 5.259


def test_rule_summary():
    lines = synthetic("c", [0, 1], [0.1, 0.3], [1.0, 2.0])
    out = rule_summary(lines, ["err_signal", "tracking_error"])
    assert set(out) == {"linear", "wmsr"}
    assert out["wmsr"]["err_signal"].mean == pytest.approx(0.45)
    assert out["linear"]["tracking_error"].mean == pytest.approx(0.1)


# ------------------------------------------------------------------------------ writers
def test_markdown_round_trip_both_tables():
    lines = synthetic("paper_n4_f1", [0, 1, 2], [0.1, 0.2, 0.4], [1.0, 2.0, 1.5])
    paper = load_paper_values()
    one, two = table_one(lines, paper), table_two(lines, paper)
    text = "# Table I\n\n" + markdown_table_one(one) + "\n# Table II\n\n" + markdown_table_two(two)
    tables = parse_markdown_tables(text)
    assert len(tables) == 2
    assert tables[0][0][:3] == ["configuration", "metric", "R (ours)"]
    assert len(tables[0]) == 1 + 3
    assert len(tables[1]) == 1 + 2
    assert tables[0][1][0] == "paper_n4_f1"
    assert tables[0][1][1] == "err(s_k)"
    assert tables[0][1][2] == one[0].resilient.format()
    assert float(tables[0][1][3]) == 0.072
    assert tables[1][2][1] == "#_t"
    assert float(tables[1][2][6]) == 3.842


def test_markdown_escapes_pipes():
    text = markdown_table(["a|b", "c"], [["x|y", "z"]])
    assert parse_markdown_tables(text) == [[["a|b", "c"], ["x|y", "z"]]]


def test_csv_round_trip(tmp_path):
    lines = synthetic("paper_n5_f1", [0, 1], [0.1, 0.2], [1.0, 2.0])
    lines += synthetic("other", [0], [0.1], [1.0])  # one run: NaN interval, no paper value
    paper = load_paper_values()
    for rows in (table_one_csv(table_one(lines, paper)), table_two_csv(table_two(lines, paper))):
        path = write_csv(tmp_path / "t.csv", rows)
        back = read_csv(path)
        assert len(back) == len(rows)
        for got, want in zip(back, rows, strict=True):
            assert list(got) == list(want)
            for key, value in want.items():
                if isinstance(value, float) and math.isnan(value):
                    assert math.isnan(got[key]), key
                else:
                    assert got[key] == value, key


def test_estimate_format():
    assert Estimate(1.23456, 1.0, 1.5, 3, 0.1).format(3) == "1.23 [1, 1.5]"


def _paper_rows(text: str, label: str) -> list[float]:
    pattern = re.escape(label) + r"\s*(&.*?)\\\\"
    body = re.search(pattern, text).group(1)
    return [float(x) for x in re.findall(r"\$([0-9.]+)\$", body)]


@pytest.mark.skipif(not PAPER_TEXT.is_file(), reason="paper text not available")
def test_paper_values_match_the_paper_text():
    text = PAPER_TEXT.read_text()
    paper = load_paper_values()
    configs = list(paper["configurations"].values())
    assert "Wehbe" in paper["citation"]
    assert len(configs) == 5
    for label, metric in (("$err(s_k)$", "err_signal"), ("$err(l_k)$", "err_length")):
        numbers = _paper_rows(text, label)
        want = [v for c in configs for v in (c["table1"][metric]["R"], c["table1"][metric]["NR"])]
        assert numbers == want
    numbers = _paper_rows(text, "$err(y)$")
    assert numbers == [v for c in configs for v in c["table1"]["err_field"].values()]
    for label, metric in (("$P_r$", "probability"), ("$\\#_{t}$", "rounds")):
        numbers = _paper_rows(text, label)
        want = [v for c in configs for v in c["table2"][metric].values()]
        assert numbers == want
