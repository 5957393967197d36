"""Does the kinematic shortcut change a conclusion? Physics against kinematic, seed by seed.

The tables are computed on the kinematic backend (a unicycle twin that passes through obstacles,
:class:`rmipp.sim.physics.robot.KinematicRobot`) because it is about ten times faster than
PyBullet. Both backends draw the same field, pilot readings, injections and radio for a seed
(every stream descends from the seed), so a physics run and a kinematic run of one seed and rule
are a pair: their difference isolates what the motion model changes (tracking and localisation
error, where the readings are taken, obstacle contacts).

:func:`compare_backends` gives, per configuration, rule and metric, the mean on each backend and
the paired difference physics - kinematic with its t-interval
(:func:`rmipp.sim.experiments.tables.paired_difference`); :func:`conclusions` asks whether the
paper's comparison (NR - R, paired over seeds) has the same verdict on both backends (an interval
above zero, below zero, or containing it) and how far the backend moves that effect: the paired
difference of the two NR - R differences, seed by seed.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from rmipp.sim.experiments.tables import (
    TABLE1_METRICS,
    Estimate,
    mean_ci,
    paired_difference,
    per_run_metrics,
)

__all__ = [
    "BACKEND_METRICS",
    "BackendRow",
    "ConclusionRow",
    "compare_backends",
    "conclusions",
    "verdict",
]

#: Per-run metrics compared between the backends: the paper's three, the map RMSE, the motion.
BACKEND_METRICS: tuple[str, ...] = (
    *TABLE1_METRICS,
    "rmse",
    "tracking_error",
    "localization_error",
    "rounds",
)


@dataclass(frozen=True)
class BackendRow:
    """One configuration, rule and metric on both backends, and their paired difference."""

    configuration: str
    rule: str
    metric: str
    kinematic: Estimate
    physics: Estimate
    difference: Estimate  # physics - kinematic, paired over seeds


@dataclass(frozen=True)
class ConclusionRow:
    """The paired NR - R comparison of one metric on each backend."""

    configuration: str
    metric: str
    kinematic: Estimate
    physics: Estimate
    #: (NR - R on physics) - (NR - R on kinematic), paired over seeds: how much the motion model
    #: moves the paper's effect. An interval containing zero means no measurable change, which
    #: at few seeds says more than comparing the two verdicts (each may sit near zero).
    change: Estimate

    @property
    def same_verdict(self) -> bool:
        return verdict(self.kinematic) == verdict(self.physics)


def verdict(estimate: Estimate) -> str:
    """``"> 0"`` or ``"< 0"`` when the interval excludes zero, else ``"includes 0"``."""
    if estimate.n < 2 or math.isnan(estimate.low):
        return "no interval"
    if estimate.low > 0.0:
        return "> 0"
    if estimate.high < 0.0:
        return "< 0"
    return "includes 0"


def _runs(lines: Sequence[Mapping[str, Any]]) -> dict[tuple[str, str], dict[int, dict]]:
    """Per (configuration, rule): seed -> per-run metrics of the successful runs."""
    out: dict[tuple[str, str], dict[int, dict]] = {}
    for line in lines:
        if line.get("status") != "ok":
            continue
        key = (str(line["scenario"]), str(line["rule"]))
        out.setdefault(key, {})[int(line["seed"])] = per_run_metrics(line["record"])
    return out


def compare_backends(
    kinematic: Sequence[Mapping[str, Any]],
    physics: Sequence[Mapping[str, Any]],
    metrics: Sequence[str] = BACKEND_METRICS,
) -> list[BackendRow]:
    """Paired physics - kinematic differences for every configuration and rule both have.

    ``kinematic`` and ``physics`` are results lines (:func:`rmipp.sim.experiments.runner.
    read_results`); only seeds present, successful, on both sides enter the means and the pairs.
    """
    kin, phy = _runs(kinematic), _runs(physics)
    rows = []
    for key in sorted(set(kin) & set(phy)):
        seeds = sorted(set(kin[key]) & set(phy[key]))
        for metric in metrics:
            k = {s: kin[key][s][metric] for s in seeds}
            p = {s: phy[key][s][metric] for s in seeds}
            rows.append(BackendRow(key[0], key[1], metric, mean_ci(k.values()),
                                   mean_ci(p.values()), paired_difference(k, p)))
    return rows


def conclusions(
    kinematic: Sequence[Mapping[str, Any]],
    physics: Sequence[Mapping[str, Any]],
    metrics: Sequence[str] = tuple(TABLE1_METRICS),
) -> list[ConclusionRow]:
    """NR - R per backend on the seeds both backends ran for both rules."""
    kin, phy = _runs(kinematic), _runs(physics)
    configurations = sorted({c for c, _ in kin} & {c for c, _ in phy})
    rows = []
    for config in configurations:
        parts = [kin.get((config, "wmsr"), {}), kin.get((config, "linear"), {}),
                 phy.get((config, "wmsr"), {}), phy.get((config, "linear"), {})]
        seeds = sorted(set.intersection(*(set(p) for p in parts)))
        if not seeds:
            continue
        kr, kn, pr, pn = parts
        for metric in metrics:
            effect_kin = {s: kn[s][metric] - kr[s][metric] for s in seeds}
            effect_phy = {s: pn[s][metric] - pr[s][metric] for s in seeds}
            rows.append(ConclusionRow(
                config, metric,
                paired_difference({s: kr[s][metric] for s in seeds},
                                  {s: kn[s][metric] for s in seeds}),
                paired_difference({s: pr[s][metric] for s in seeds},
                                  {s: pn[s][metric] for s in seeds}),
                paired_difference(effect_kin, effect_phy),
            ))
    return rows
