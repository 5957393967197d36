"""NR - R of every metric against a swept parameter: where resilience starts and stops paying.

A sweep (``rmipp sweep``) runs a paired R/NR Monte Carlo experiment at every value of a
parameter, e.g. the attackers' offset ``attack.injection`` from half a sensor-noise standard
deviation to three field standard deviations. :func:`paired_curves` turns the runs of every
point into the paired difference NR - R of each metric (a mean over the seeds both rules
completed, with the interval of a paired t-test,
:func:`~rmipp.sim.experiments.tables.paired_difference`), :func:`plot_curves` draws them, one
panel per metric, a line with its 95 % band, zero marked: where the band leaves zero, W-MSR pays
(or costs).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from rmipp.sim.experiments.tables import paired_difference, per_run_metrics

__all__ = ["CURVE_METRICS", "paired_curves", "plot_curves"]

#: Metric -> title of its panel: every error of a robot, the run's baseline and the meetings.
CURVE_METRICS: dict[str, str] = {
    "err_signal": "err(s_k)",
    "err_length": "err(l_k)",
    "err_field": "err(y) = mean |mu - f|",
    "err_mean_reference": "mean |mu - mu_ref|",
    "rmse": "RMSE(y)",
    "bias_signal": "s_k - s_ref",
    "bias_length": "l_k - l_ref",
    "err_signal_oracle": "err(s_k) vs full-field fit",
    "err_length_oracle": "err(l_k) vs full-field fit",
    "nlpd": "NLPD(y)",
    "baselines.centralised_rmse": "centralised honest GP, RMSE",
    "rounds": "rounds per meeting",
}


def paired_curves(
    points: Iterable[tuple[float, Sequence[Mapping[str, Any]]]],
    metrics: Sequence[str] = tuple(CURVE_METRICS),
    confidence: float = 0.95,
) -> list[dict[str, Any]]:
    """One row per point and metric: ``value``, ``metric``, the paired NR - R ``mean``,
    ``low``, ``high`` over ``n`` seeds, and the R and NR means.

    Parameters
    ----------
    points : (value of the swept parameter, result lines of its experiment) pairs.
    metrics : per-run metrics (:func:`~rmipp.sim.experiments.tables.per_run_metrics` keys).
    """
    rows = []
    for value, lines in points:
        by_rule: dict[str, dict[int, dict[str, float]]] = {"wmsr": {}, "linear": {}}
        for line in lines:
            if line.get("status") == "ok" and line["rule"] in by_rule:
                by_rule[line["rule"]][int(line["seed"])] = per_run_metrics(line["record"])
        for metric in metrics:
            r = {s: m.get(metric, math.nan) for s, m in by_rule["wmsr"].items()}
            nr = {s: m.get(metric, math.nan) for s, m in by_rule["linear"].items()}
            d = paired_difference(r, nr, confidence)
            rows.append({
                "value": float(value), "metric": metric, "mean": d.mean, "low": d.low,
                "high": d.high, "n": d.n,
                "R_mean": _mean(r.values()), "NR_mean": _mean(nr.values()),
            })
    return rows


def _mean(values: Iterable[float]) -> float:
    x = np.asarray(list(values), dtype=float)
    x = x[np.isfinite(x)]
    return float(x.mean()) if x.size else math.nan


def plot_curves(
    curves: Mapping[str, Sequence[Mapping[str, Any]]],
    path: str | Path,
    parameter: str,
    *,
    metrics: Mapping[str, str] = CURVE_METRICS,
    log_x: bool = True,
) -> Path:
    """Panels of NR - R against the parameter, one line (and 95 % band) per curve set.

    ``curves`` maps a label (a configuration, an attack shape) to rows of
    :func:`paired_curves`.
    """
    import matplotlib.pyplot as plt

    from rmipp.sim.experiments.figures import _save

    cols = 4
    rows_n = math.ceil(len(metrics) / cols)
    fig, axes = plt.subplots(rows_n, cols, figsize=(4.2 * cols, 3.2 * rows_n), squeeze=False)
    for ax, (metric, title) in zip(axes.ravel(), metrics.items(), strict=False):
        drawn = False
        for label, rows in curves.items():
            sel = sorted((r for r in rows if r["metric"] == metric), key=lambda r: r["value"])
            if not sel:
                continue
            xs = np.array([r["value"] for r in sel])
            mean = np.array([r["mean"] for r in sel])
            low = np.array([r["low"] for r in sel])
            high = np.array([r["high"] for r in sel])
            (line,) = ax.plot(xs, mean, "o-", ms=3, label=label)
            drawn = drawn or bool(np.isfinite(mean).any())
            ok = np.isfinite(low) & np.isfinite(high)
            if ok.any():
                ax.fill_between(xs[ok], low[ok], high[ok], color=line.get_color(), alpha=0.2)
        ax.axhline(0.0, color="k", lw=0.8)
        if log_x and drawn:
            ax.set_xscale("log")
        ax.set_title(f"{title}: NR - R", fontsize=9)
        ax.set_xlabel(parameter, fontsize=8)
        ax.grid(alpha=0.3)
    for ax in axes.ravel()[len(metrics):]:
        ax.set_visible(False)
    axes.ravel()[0].legend(fontsize=7)
    fig.tight_layout()
    return _save(fig, path)
