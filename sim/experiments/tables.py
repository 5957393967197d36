"""Aggregate Monte Carlo records into the paper's Tables I and II.

Pure functions on lists of result lines, as :mod:`sim.experiments` writes them: dicts with keys
``scenario``, ``seed``, ``rule``, ``status`` (``"ok"`` or ``"error"``) and, when ok, ``record``
(:meth:`sim.results.MissionResult.numbers`, with non-finite numbers written as ``null`` or
``"inf"``).

Table I (Wehbe & Williams, Section IV): err(s_k), err(l_k) and err(y) of the well-behaving robots,
resilient (R, W-MSR) against non-resilient (NR, linear consensus, paper eq. 5). Each run gives one
number per metric, the average over its normal robots; the table shows the mean over runs with a
95 % confidence interval from the t-distribution, and the paired difference NR - R over the seeds
that both rules completed (the runs share field, initial knowledge and injections), with its own
t interval (the interval of a paired t-test, as :func:`scipy.stats.ttest_rel` gives it).

Table II: the probability of resilience P_r (eq. 6) and the expected number of communication
rounds #_t at the chosen subarea sb* (eq. 9) and at a random subarea sb^r, averaged over the
meetings that have a subarea within a run, then over runs (resilient runs; the offline choice does
not depend on the rule). The realised P_r and rounds at sb* (under the true radio at the robots'
actual positions) are reported next to them. Proportions (:data:`PROPORTIONS`: P_r and the
fraction of robust meetings) get Wilson intervals (:mod:`rmipp.sim.experiments.intervals`),
which stay inside [0, 1]; every other metric a t interval.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from importlib import resources
from typing import Any

import numpy as np

from rmipp.sim.experiments.table_files import (
    markdown_table,
    markdown_table_one,
    markdown_table_two,
    parse_markdown_tables,
    read_csv,
    table_one_csv,
    table_two_csv,
    write_csv,
)

__all__ = [
    "EXTRA_METRICS",
    "PROPORTIONS",
    "ROBOT_METRICS",
    "RULE_LABELS",
    "TABLE1_METRICS",
    "TABLE2_METRICS",
    "Estimate",
    "TableOneRow",
    "TableTwoRow",
    "load_paper_values",
    "markdown_table",
    "markdown_table_one",
    "markdown_table_two",
    "mean_ci",
    "paired_difference",
    "parse_markdown_tables",
    "per_run_metrics",
    "read_csv",
    "rule_summary",
    "table_one",
    "table_one_csv",
    "table_two",
    "table_two_csv",
    "write_csv",
]

#: The paper's names of the two algorithms.
RULE_LABELS: dict[str, str] = {"wmsr": "R", "linear": "NR"}

#: Table I metrics: record attribute -> the paper's label.
TABLE1_METRICS: dict[str, str] = {
    "err_signal": "err(s_k)",
    "err_length": "err(l_k)",
    "err_field": "err(y)",
}

#: Per-robot record fields that :func:`per_run_metrics` averages over the normal robots.
ROBOT_METRICS: tuple[str, ...] = (
    "err_signal",
    "err_length",
    "err_field",
    "rmse",
    "tracking_error",
    "localization_error",
    "err_signal_oracle",
    "err_length_oracle",
    "rel_err_signal",
    "rel_err_length",
    "smse",
    "nlpd",
    "err_mean_reference",
    "bias_signal",
    "bias_length",
)

#: The metrics beside the paper's (Table I b): record attribute -> label.
EXTRA_METRICS: dict[str, str] = {
    "err_signal_oracle": "err(s_k) vs full-field fit",
    "err_length_oracle": "err(l_k) vs full-field fit",
    "rel_err_signal": "err(s_k) / s_k",
    "rel_err_length": "err(l_k) / l_k",
    "rmse": "RMSE(y)",
    "smse": "SMSE(y)",
    "nlpd": "NLPD(y)",
}

#: Per-run metrics that are proportions in [0, 1]: summarised with Wilson intervals
#: (:mod:`rmipp.sim.experiments.intervals`), never outside [0, 1].
PROPORTIONS = frozenset(
    {"probability", "planned_probability", "random_probability", "robust"}
)

#: Table II metrics: name -> (label, key at sb*, key at sb^r, realised key at sb*).
TABLE2_METRICS: dict[str, tuple[str, str, str, str]] = {
    "probability": ("P_r", "planned_probability", "random_probability", "probability"),
    "rounds": ("#_t", "planned_rounds", "random_rounds", "rounds"),
}


# ------------------------------------------------------------------------------ statistics
@dataclass(frozen=True)
class Estimate:
    """A sample mean with its two-sided confidence interval.

    ``low`` and ``high`` are NaN when fewer than two values are available; ``mean`` is NaN when
    there are none.
    """

    mean: float
    low: float
    high: float
    n: int
    std: float
    confidence: float = 0.95

    @property
    def half_width(self) -> float:
        return (self.high - self.low) / 2.0

    def format(self, digits: int = 4) -> str:
        """``mean [low, high]`` with ``digits`` significant digits (``-`` when empty)."""
        if self.n == 0 or math.isnan(self.mean):
            return "-"
        if math.isnan(self.low):
            return f"{self.mean:.{digits}g}"
        return f"{self.mean:.{digits}g} [{self.low:.{digits}g}, {self.high:.{digits}g}]"


def mean_ci(values: Iterable[float], confidence: float = 0.95) -> Estimate:
    """Mean and t-distribution confidence interval of ``values`` (NaNs dropped).

    ``mean +/- t_{(1+c)/2, k-1} s / sqrt(k)`` with ``s`` the sample standard deviation (ddof 1)
    over the ``k`` finite values.
    """
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must be in (0, 1), got {confidence}")
    x = np.asarray([float(v) for v in values], dtype=float)
    x = x[np.isfinite(x)]
    k = int(x.size)
    if k == 0:
        return Estimate(math.nan, math.nan, math.nan, 0, math.nan, confidence)
    mean = float(x.mean())
    if k == 1:
        return Estimate(mean, math.nan, math.nan, 1, math.nan, confidence)
    std = float(x.std(ddof=1))
    from scipy import stats  # about a second to import: only when an interval is computed

    half = float(stats.t.ppf(0.5 + confidence / 2.0, k - 1)) * std / math.sqrt(k)
    return Estimate(mean, mean - half, mean + half, k, std, confidence)


def paired_difference(
    first: Mapping[int, float], second: Mapping[int, float], confidence: float = 0.95
) -> Estimate:
    """``second - first`` over the keys (seeds) both have with finite values, with its CI.

    The interval equals the one of a paired t-test
    (``scipy.stats.ttest_rel(second, first).confidence_interval``).
    """
    common = sorted(set(first) & set(second))
    diffs = [
        float(second[k]) - float(first[k])
        for k in common
        if _finite(first[k]) and _finite(second[k])
    ]
    return mean_ci(diffs, confidence)


def _finite(value: Any) -> bool:
    return isinstance(value, int | float) and math.isfinite(float(value))


def _number(value: Any) -> float:
    """A record number back to float: ``null`` -> NaN, ``"inf"`` -> inf."""
    if value is None:
        return math.nan
    if isinstance(value, str):
        return float(value)
    return float(value)


# ------------------------------------------------------------------------------ per run
def per_run_metrics(record: Mapping[str, Any]) -> dict[str, float]:
    """One run's numbers: averages over its normal robots and over its meetings.

    Robot metrics (:data:`ROBOT_METRICS`) are means over the robots with ``attacked`` false
    (NaN where a record predates a metric); run-level ``baselines`` numbers, when a record has
    them, come as ``baselines.<name>``. Meeting metrics
    (``planned_probability``, ``planned_rounds``, ``random_probability``, ``random_rounds``, and
    the realised ``probability`` and ``rounds``, and ``robust``, the fraction of them whose union
    became robust within the round cap) are means over the meetings held at a subarea
    (``subarea`` not null); the final meeting at the goals has no sb*/sb^r and is left out.
    """
    normal = [r for r in record["robots"] if not r["attacked"]]
    out: dict[str, float] = {}
    for key in ROBOT_METRICS:
        values = [_number(r.get(key)) for r in normal]
        out[key] = float(np.mean(values)) if values else math.nan
    for key, value in (record.get("baselines") or {}).items():
        out[f"baselines.{key}"] = _number(value)
    held = [m for m in record["meetings"] if m.get("subarea") is not None]
    for key in (
        "planned_probability",
        "planned_rounds",
        "random_probability",
        "random_rounds",
        "probability",
        "rounds",
        "robust",
    ):
        values = [_number(m.get(key)) for m in held]
        out[key] = float(np.mean(values)) if values else math.nan
    return out


def _ok(lines: Iterable[Mapping[str, Any]]) -> list[Mapping[str, Any]]:
    return [line for line in lines if line.get("status") == "ok"]


def _configurations(lines: Sequence[Mapping[str, Any]]) -> list[str]:
    seen: list[str] = []
    for line in lines:
        if line["scenario"] not in seen:
            seen.append(line["scenario"])
    return seen


def _by_seed(
    lines: Sequence[Mapping[str, Any]], configuration: str, rule: str
) -> dict[int, dict[str, float]]:
    return {
        int(line["seed"]): per_run_metrics(line["record"])
        for line in lines
        if line["scenario"] == configuration and line["rule"] == rule
    }


# ------------------------------------------------------------------------------ Table I
@dataclass(frozen=True)
class TableOneRow:
    """One metric of one configuration: R, NR and the paired difference NR - R."""

    configuration: str
    metric: str
    resilient: Estimate
    non_resilient: Estimate
    difference: Estimate
    paper_resilient: float = math.nan
    paper_non_resilient: float = math.nan

    @property
    def label(self) -> str:
        return TABLE1_METRICS.get(self.metric, EXTRA_METRICS.get(self.metric, self.metric))

    @property
    def ratio_resilient(self) -> float:
        return _ratio(self.resilient.mean, self.paper_resilient)

    @property
    def ratio_non_resilient(self) -> float:
        return _ratio(self.non_resilient.mean, self.paper_non_resilient)


def _ratio(ours: float, paper: float) -> float:
    if not (math.isfinite(ours) and math.isfinite(paper)) or paper == 0.0:
        return math.nan
    return ours / paper


def _paper(paper: Mapping[str, Any] | None, configuration: str) -> Mapping[str, Any]:
    if not paper:
        return {}
    return paper.get("configurations", {}).get(configuration, {})


def table_one(
    lines: Iterable[Mapping[str, Any]],
    paper: Mapping[str, Any] | None = None,
    confidence: float = 0.95,
    metrics: Sequence[str] = tuple(TABLE1_METRICS),
) -> list[TableOneRow]:
    """Table I rows, per configuration (scenario name, in first-seen order) and metric."""
    ok = _ok(lines)
    rows = []
    for config in _configurations(ok):
        r = _by_seed(ok, config, "wmsr")
        nr = _by_seed(ok, config, "linear")
        ref = _paper(paper, config).get("table1", {})
        for metric in metrics:
            a = {s: v.get(metric, math.nan) for s, v in r.items()}
            b = {s: v.get(metric, math.nan) for s, v in nr.items()}
            rows.append(
                TableOneRow(
                    configuration=config,
                    metric=metric,
                    resilient=mean_ci(a.values(), confidence),
                    non_resilient=mean_ci(b.values(), confidence),
                    difference=paired_difference(a, b, confidence),
                    paper_resilient=float(ref.get(metric, {}).get("R", math.nan)),
                    paper_non_resilient=float(ref.get(metric, {}).get("NR", math.nan)),
                )
            )
    return rows


# ------------------------------------------------------------------------------ Table II
@dataclass(frozen=True)
class TableTwoRow:
    """One communication metric of one configuration: sb* against sb^r."""

    configuration: str
    metric: str
    best: Estimate
    random: Estimate
    difference: Estimate
    realised: Estimate
    paper_best: float = math.nan
    paper_random: float = math.nan

    @property
    def label(self) -> str:
        return TABLE2_METRICS[self.metric][0]

    @property
    def ratio_best(self) -> float:
        return _ratio(self.best.mean, self.paper_best)

    @property
    def ratio_random(self) -> float:
        return _ratio(self.random.mean, self.paper_random)


def table_two(
    lines: Iterable[Mapping[str, Any]],
    paper: Mapping[str, Any] | None = None,
    confidence: float = 0.95,
    rule: str = "wmsr",
) -> list[TableTwoRow]:
    """Table II rows (``difference`` is the paired sb^r - sb* over runs)."""
    ok = _ok(lines)
    rows = []
    for config in _configurations(ok):
        runs = _by_seed(ok, config, rule)
        if not runs:
            continue
        ref = _paper(paper, config).get("table2", {})
        for metric, (_label, star, rand, real) in TABLE2_METRICS.items():
            a = {s: v[star] for s, v in runs.items()}
            b = {s: v[rand] for s, v in runs.items()}
            estimate = _estimator(metric)
            rows.append(
                TableTwoRow(
                    configuration=config,
                    metric=metric,
                    best=estimate(a.values(), confidence),
                    random=estimate(b.values(), confidence),
                    difference=paired_difference(a, b, confidence),
                    realised=estimate([v[real] for v in runs.values()], confidence),
                    paper_best=float(ref.get(metric, {}).get("sb_star", math.nan)),
                    paper_random=float(ref.get(metric, {}).get("sb_random", math.nan)),
                )
            )
    return rows


# ------------------------------------------------------------------------------ summaries
def rule_summary(
    lines: Iterable[Mapping[str, Any]],
    metrics: Sequence[str],
    confidence: float = 0.95,
) -> dict[str, dict[str, Estimate]]:
    """``{rule: {metric: Estimate}}`` over the ok runs of ``lines`` (one configuration)."""
    ok = _ok(lines)
    out: dict[str, dict[str, Estimate]] = {}
    for rule in sorted({line["rule"] for line in ok}):
        runs = [per_run_metrics(line["record"]) for line in ok if line["rule"] == rule]
        out[rule] = {m: _estimator(m)([r[m] for r in runs], confidence) for m in metrics}
    return out


def _estimator(metric: str):
    """Wilson intervals for the :data:`PROPORTIONS`, t intervals for the other metrics."""
    if metric in PROPORTIONS:
        from rmipp.sim.experiments.intervals import wilson_mean

        return wilson_mean
    return mean_ci


def load_paper_values() -> dict[str, Any]:
    """The paper's Tables I and II (``sim/data/paper_values.json``, with its citation)."""
    text = resources.files("rmipp.sim.experiments").joinpath("data/paper_values.json").read_text()
    return json.loads(text)
