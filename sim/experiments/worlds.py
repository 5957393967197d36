"""Tables I and II over many generated worlds: mean over worlds, spread, two-level intervals.

``rmipp reproduce --worlds K`` runs every paper configuration in K worlds drawn by
:mod:`rmipp.sim.physics.worldgen` (each with its own radio, communication map and meeting plan)
and S seeds in each. A run's scenario is named ``<configuration>+w<k>`` (:func:`world_name`).
For every configuration and metric this module reports

* the **mean over worlds** of the per-world means (every world weighs the same);
* the **between-world spread**: the standard deviation of the per-world means;
* a **two-level interval** from a two-stage cluster bootstrap (Davison & Hinkley, *Bootstrap
  Methods and their Application*, 1997, section 3.8): draw K worlds with replacement, in each
  drawn world draw its seeds with replacement, take the mean of the world means; the 2.5 and
  97.5 % quantiles of :data:`BOOTSTRAP_RESAMPLES` such means. It carries both the variation
  between worlds and the noise of the seeds within them;
* in how many worlds each **verdict** holds: R beats NR on an error when NR - R > 0 on average
  over the world's seeds (and, counted apart, when the world's paired 95 % t interval lies above
  zero); sb* beats sb^r when its P_r is higher and its expected rounds are fewer.

Paired quantities (NR - R, sb^r - sb*) are resampled as per-seed differences, so the pairing
within a seed is kept.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from rmipp.sim.experiments.table_files import _fmt, markdown_table
from rmipp.sim.experiments.tables import _paper, mean_ci, per_run_metrics

__all__ = [
    "BOOTSTRAP_RESAMPLES",
    "WORLD_METRICS",
    "WorldRow",
    "cluster_bootstrap",
    "markdown_worlds",
    "split_world",
    "world_name",
    "world_rows",
    "worlds_csv",
]

#: Resamples of :func:`cluster_bootstrap` (the Monte Carlo error of a 95 % quantile is then
#: about 1 % of the interval's width).
BOOTSTRAP_RESAMPLES = 4000

#: Metric -> (label, kind, first key, second key, paper table, paper key, verdict sign).
#: ``kind`` "rule": first = R, second = NR, the difference NR - R (R beats NR when > 0);
#: "subarea": first = sb*, second = sb^r, the difference sb^r - sb* (sb* beats sb^r when the
#: sign times it is > 0: -1 for P_r, where higher is better, +1 for rounds).
WORLD_METRICS: dict[str, tuple[str, str, str, str, str, str, int]] = {
    "err_signal": ("err(s_k)", "rule", "wmsr", "linear", "table1", "err_signal", 1),
    "err_length": ("err(l_k)", "rule", "wmsr", "linear", "table1", "err_length", 1),
    "err_field": ("err(y)", "rule", "wmsr", "linear", "table1", "err_field", 1),
    "err_mean_reference": ("mean |mu - mu_ref|", "rule", "wmsr", "linear", "table1",
                           "err_field", 1),
    "probability": ("P_r", "subarea", "planned_probability", "random_probability", "table2",
                    "probability", -1),
    "rounds": ("#_t", "subarea", "planned_rounds", "random_rounds", "table2", "rounds", 1),
}

_SEPARATOR = "+w"
_NAME = re.compile(r"^(?P<config>.+)\+w(?P<world>\d+)$")


def world_name(configuration: str, world: int) -> str:
    """The scenario name of ``configuration`` in generated world ``world``."""
    return f"{configuration}{_SEPARATOR}{int(world)}"


def split_world(name: str) -> tuple[str, int | None]:
    """``(configuration, world)`` of a scenario name; ``world`` is None for a plain name."""
    m = _NAME.match(name)
    return (m["config"], int(m["world"])) if m else (name, None)


def cluster_bootstrap(
    groups: Sequence[Sequence[float]],
    *,
    resamples: int = BOOTSTRAP_RESAMPLES,
    confidence: float = 0.95,
    seed: int = 0,
) -> tuple[float, float]:
    """Two-stage cluster-bootstrap interval of the mean of group means (see the module notes).

    Each group's within-group resample means are drawn once (``resamples`` of them), and every
    drawn group takes an independent one of them. Groups with no finite value are dropped;
    fewer than two groups give ``(nan, nan)``. Deterministic for a given ``seed``.
    """
    clean = [np.asarray(g, dtype=float) for g in groups]
    clean = [g[np.isfinite(g)] for g in clean]
    clean = [g for g in clean if g.size]
    k = len(clean)
    if k < 2:
        return math.nan, math.nan
    rng = np.random.default_rng(seed)
    inner = np.empty((k, resamples))
    for j, g in enumerate(clean):
        picks = rng.integers(0, g.size, (resamples, g.size))
        inner[j] = g[picks].mean(axis=1)
    worlds = rng.integers(0, k, (resamples, k))
    draws = rng.integers(0, resamples, (resamples, k))
    means = inner[worlds, draws].mean(axis=1)
    tail = (1.0 - confidence) / 2.0
    low, high = np.quantile(means, [tail, 1.0 - tail])
    return float(low), float(high)


@dataclass(frozen=True)
class WorldRow:
    """One quantity (R, NR, NR - R, or sb*, sb^r, sb^r - sb*) of one metric of one
    configuration over its worlds."""

    configuration: str
    metric: str
    quantity: str
    mean: float
    low: float
    high: float
    spread: float
    worlds: int
    seeds: int
    holds: int | None = None
    holds_significant: int | None = None
    paper: float = math.nan


def _per_world(lines: Sequence[Mapping[str, Any]]) -> dict[str, dict[int, dict[str, dict]]]:
    """``{configuration: {world: {rule: {seed: per-run metrics}}}}`` of the ok lines."""
    out: dict[str, dict[int, dict[str, dict]]] = {}
    for line in lines:
        if line.get("status") != "ok":
            continue
        config, world = split_world(line["scenario"])
        rules = out.setdefault(config, {}).setdefault(-1 if world is None else world, {})
        rules.setdefault(line["rule"], {})[int(line["seed"])] = per_run_metrics(line["record"])
    return out


def _values(world_runs: Mapping[str, Mapping[int, Mapping[str, float]]], metric: str
            ) -> tuple[np.ndarray, np.ndarray]:
    """Per-seed first and second values of ``metric`` in one world, paired by seed."""
    _, kind, a, b = WORLD_METRICS[metric][:4]
    if kind == "rule":
        first, second = world_runs.get(a, {}), world_runs.get(b, {})
        seeds = sorted(set(first) & set(second))
        x = [first[s].get(metric, math.nan) for s in seeds]
        y = [second[s].get(metric, math.nan) for s in seeds]
    else:  # the offline choice does not depend on the rule: the resilient runs
        runs = world_runs.get("wmsr", {})
        seeds = sorted(runs)
        x = [runs[s].get(a, math.nan) for s in seeds]
        y = [runs[s].get(b, math.nan) for s in seeds]
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    ok = np.isfinite(x) & np.isfinite(y)
    return x[ok], y[ok]


def world_rows(
    lines: Iterable[Mapping[str, Any]],
    paper: Mapping[str, Any] | None = None,
    metrics: Sequence[str] = tuple(WORLD_METRICS),
    *,
    resamples: int = BOOTSTRAP_RESAMPLES,
) -> list[WorldRow]:
    """Three rows per configuration and metric (first, second, difference), configurations in
    first-seen order."""
    table = _per_world(list(lines))
    rows = []
    for config, worlds in table.items():
        ref = _paper(paper, config)
        for metric in metrics:
            _, kind, _, _, paper_table, paper_key, sign = WORLD_METRICS[metric]
            per = [_values(worlds[w], metric) for w in sorted(worlds)]
            per = [(x, y) for x, y in per if x.size]
            names = ("R", "NR", "NR - R") if kind == "rule" else ("sb*", "sb^r", "sb^r - sb*")
            values = {names[0]: [x for x, _ in per], names[1]: [y for _, y in per],
                      names[2]: [y - x for x, y in per]}
            pv = ref.get(paper_table, {}).get(paper_key, {})
            paper_of = {names[0]: pv.get("R" if kind == "rule" else "sb_star", math.nan),
                        names[1]: pv.get("NR" if kind == "rule" else "sb_random", math.nan)}
            for q, groups in values.items():
                means = np.array([g.mean() for g in groups]) if groups else np.zeros(0)
                low, high = cluster_bootstrap(groups, resamples=resamples)
                holds = significant = None
                if q == names[2]:
                    holds = int(np.sum(sign * means > 0))
                    cis = [mean_ci(g) for g in groups]
                    # the world's paired 95 % t interval on the right side of zero
                    significant = int(sum((c.low > 0) if sign > 0 else (c.high < 0)
                                          for c in cis if math.isfinite(c.low)))
                rows.append(WorldRow(
                    configuration=config, metric=metric, quantity=q,
                    mean=float(means.mean()) if means.size else math.nan,
                    low=low, high=high,
                    spread=float(means.std(ddof=1)) if means.size > 1 else math.nan,
                    worlds=int(means.size), seeds=int(sum(g.size for g in groups)),
                    holds=holds, holds_significant=significant,
                    paper=float(paper_of.get(q, math.nan)),
                ))
    return rows


def worlds_csv(rows: Sequence[WorldRow]) -> list[dict[str, Any]]:
    """The rows as flat dicts for :func:`~rmipp.sim.experiments.tables.write_csv`."""
    return [{
        "configuration": r.configuration, "metric": r.metric, "quantity": r.quantity,
        "mean": r.mean, "low": r.low, "high": r.high, "between_world_sd": r.spread,
        "worlds": r.worlds, "seeds": r.seeds,
        "verdict_holds": math.nan if r.holds is None else r.holds,
        "verdict_significant": math.nan if r.holds_significant is None else r.holds_significant,
        "paper": r.paper,
    } for r in rows]


def markdown_worlds(rows: Sequence[WorldRow]) -> str:
    """One line per configuration, metric and quantity; the verdict counts on the difference
    lines."""
    header = ["configuration", "metric", "quantity", "mean over worlds [two-level 95 %]",
              "between-world sd", "paper", "worlds", "seeds", "verdict holds in",
              "... significantly in"]
    body = []
    for r in rows:
        interval = "-" if not math.isfinite(r.mean) else (
            f"{r.mean:.4g}" if not math.isfinite(r.low) else
            f"{r.mean:.4g} [{r.low:.4g}, {r.high:.4g}]")
        body.append([
            r.configuration, WORLD_METRICS[r.metric][0], r.quantity, interval,
            _fmt(r.spread), _fmt(r.paper), str(r.worlds), str(r.seeds),
            "" if r.holds is None else f"{r.holds}/{r.worlds}",
            "" if r.holds_significant is None else f"{r.holds_significant}/{r.worlds}",
        ])
    return markdown_table(header, body)
