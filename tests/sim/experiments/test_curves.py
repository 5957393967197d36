"""sim.experiments.curves: NR - R per point and metric against the paired t-test, the plot."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from rmipp.sim.experiments.curves import paired_curves, plot_curves


def _line(seed, rule, err, ok=True):
    robots = [{"attacked": True, "err_field": 50.0},
              {"attacked": False, "err_field": err, "bias_length": -err}]
    return {"seed": seed, "rule": rule, "status": "ok" if ok else "error",
            "record": {"robots": robots, "meetings": []}}


def test_the_curve_is_the_paired_difference_at_every_point():
    rng = np.random.default_rng(0)
    points = []
    for value, gap in ((0.1, 0.0), (1.0, 0.05), (3.0, 0.2)):
        r = rng.uniform(0.2, 0.3, 12)
        nr = r + gap + rng.normal(0, 0.01, 12)
        lines = [_line(s, "wmsr", r[s]) for s in range(12)]
        lines += [_line(s, "linear", nr[s]) for s in range(12)]
        lines.append(_line(99, "linear", 9.0))  # no R partner: not paired
        points.append((value, lines, r, nr))
    rows = paired_curves([(v, lines) for v, lines, _, _ in points],
                         metrics=("err_field", "bias_length"))
    assert [(r["value"], r["metric"]) for r in rows] == [
        (v, m) for v in (0.1, 1.0, 3.0) for m in ("err_field", "bias_length")]
    for (_, _, r, nr), row in zip(points, rows[::2], strict=True):
        test = stats.ttest_rel(nr, r)
        ci = test.confidence_interval(0.95)
        assert row["mean"] == pytest.approx(np.mean(nr - r))
        assert row["low"] == pytest.approx(ci.low)
        assert row["high"] == pytest.approx(ci.high)
        assert row["n"] == 12
    assert rows[1]["mean"] == pytest.approx(-rows[0]["mean"])  # bias_length = -err


def test_missing_metrics_and_failed_runs_give_empty_points(tmp_path):
    lines = [_line(0, "wmsr", 0.1), _line(0, "linear", 0.2, ok=False)]
    (row,) = paired_curves([(0.5, lines)], metrics=("err_field",))
    assert row["n"] == 0
    assert math.isnan(row["mean"])
    rows = paired_curves([(0.5, [_line(0, "wmsr", 0.1), _line(0, "linear", 0.3),
                                 _line(1, "wmsr", 0.1), _line(1, "linear", 0.2)])])
    path = plot_curves({"uniform": rows}, tmp_path / "c.png", "attack.injection")
    assert path.stat().st_size > 1000
