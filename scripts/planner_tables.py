"""Tables of the planner study (docs/planners.md) from the JSON lines of compare_planners.py.

Means with 95 % t-intervals over seeds (:func:`rmipp.sim.experiments.tables.mean_ci`) and
paired differences on the same seeds (:func:`~rmipp.sim.experiments.tables.paired_difference`,
the interval of a paired t-test).

Usage::

    python scripts/planner_tables.py docs/planners/runs/paper_n4_f1.jsonl \
        --attacks docs/planners/runs/attacks-*.jsonl
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from rmipp.sim.experiments.tables import (
    TABLE1_METRICS,
    markdown_table,
    mean_ci,
    paired_difference,
    per_run_metrics,
)


def _load(path: Path) -> list[dict]:
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def _by_seed(rows, **match) -> dict[int, dict]:
    return {r["seed"]: r for r in rows if all(r.get(k) == v for k, v in match.items())}


def _fmt(estimate, digits: int = 3) -> str:
    return estimate.format(digits)


def planner_table(rows: list[dict]) -> str:
    """One line per planner and budget: team and own-map RMSE, metres, cells, planning time."""
    paper = _by_seed(rows, planner="paper", condition="paper")
    lines = []
    for condition in ("paper", "matched", "full"):
        for planner in ("paper", "budgeted", "lawnmower", "random"):
            group = _by_seed(rows, planner=planner, condition=condition)
            if not group:
                continue
            seeds = sorted(group)
            ratio = [group[s]["driven"] / paper[s]["driven"] for s in seeds if s in paper]
            lines.append([
                planner, "no budget" if condition == "paper" else condition, str(len(seeds)),
                _fmt(mean_ci(group[s]["team_rmse"] for s in seeds)),
                _fmt(mean_ci(group[s]["own_rmse"] for s in seeds)),
                f"{np.mean([group[s]['driven'] for s in seeds]):.0f}",
                f"{np.min(ratio):.3f}-{np.max(ratio):.3f}",
                f"{np.mean([group[s]['distinct_cells'] for s in seeds]):.0f}",
                f"{np.mean([group[s]['planning_s_per_area'] for s in seeds]):.3f}",
                f"{np.mean([group[s]['sim_time'] for s in seeds]):.0f}",
                str(sum(group[s]["stuck"] for s in seeds)),
            ])
    return markdown_table(
        ["planner", "budget", "seeds", "team RMSE", "own-map RMSE", "metres",
         "metres / paper's", "cells sensed", "planning s/area", "sim s", "stuck"], lines)


def difference_table(rows: list[dict]) -> str:
    """Paired differences of the team RMSE on the same seeds."""
    lines = []
    for condition in ("matched", "full"):
        ours = _by_seed(rows, planner="budgeted", condition=condition)
        for other, other_condition in (("paper", "paper"), ("lawnmower", condition),
                                       ("random", condition)):
            ref = _by_seed(rows, planner=other, condition=other_condition)
            diff = paired_difference({s: r["team_rmse"] for s, r in ref.items()},
                                     {s: r["team_rmse"] for s, r in ours.items()})
            wins = sum(ours[s]["team_rmse"] < ref[s]["team_rmse"] for s in ours if s in ref)
            lines.append([condition, f"budgeted - {other}", _fmt(diff),
                          f"{wins}/{len(set(ours) & set(ref))}"])
    return markdown_table(["budget", "team RMSE difference", "mean [95 % CI]",
                           "seeds budgeted lower"], lines)


def attack_table(rows: list[dict]) -> str:
    """Own-map RMSE of the honest robots, paper vs budgeted, R and NR, with and without
    attackers, and the paired difference budgeted - paper."""
    lines = []
    for config in sorted({r["config"] for r in rows}):
        for condition in ("no_attacks", "attacks"):
            for rule in ("wmsr", "linear"):
                base = dict(config=config, condition=condition, rule=rule)
                paper = _by_seed(rows, planner="paper", **base)
                ours = _by_seed(rows, planner="budgeted", **base)
                if not paper or not ours:
                    continue
                diff = paired_difference({s: r["own_rmse"] for s, r in paper.items()},
                                         {s: r["own_rmse"] for s, r in ours.items()})
                lines.append([
                    config, "with" if condition == "attacks" else "without",
                    "R" if rule == "wmsr" else "NR", str(len(ours)),
                    _fmt(mean_ci(r["own_rmse"] for r in paper.values())),
                    _fmt(mean_ci(r["own_rmse"] for r in ours.values())), _fmt(diff),
                    _fmt(mean_ci(r["team_rmse"] for r in paper.values())),
                    _fmt(mean_ci(r["team_rmse"] for r in ours.values())),
                ])
    return markdown_table(
        ["config", "attackers", "rule", "seeds", "own RMSE paper", "own RMSE budgeted",
         "budgeted - paper", "team RMSE paper", "team RMSE budgeted"], lines)


def resilience_table(rows: list[dict]) -> str:
    """What resilience buys with each planner: own-map RMSE NR - R on the same seeds, and
    how much more (or less) it buys with budgeted than with paper (paired over seeds)."""
    lines = []
    for config in sorted({r["config"] for r in rows}):
        gaps = {}
        for planner in ("paper", "budgeted"):
            base = dict(config=config, condition="attacks", planner=planner)
            r_runs = _by_seed(rows, rule="wmsr", **base)
            nr_runs = _by_seed(rows, rule="linear", **base)
            gaps[planner] = {s: nr_runs[s]["own_rmse"] - r_runs[s]["own_rmse"]
                             for s in r_runs if s in nr_runs}
            lines.append([config, planner, str(len(gaps[planner])),
                          _fmt(mean_ci(gaps[planner].values())), ""])
        lines[-1][-1] = _fmt(paired_difference(gaps["paper"], gaps["budgeted"]))
    return markdown_table(["config", "planner", "seeds", "own RMSE NR - R [95 % CI]",
                           "budgeted's gap - paper's"], lines)


def _experiment(path: Path) -> dict[tuple[int, str], dict[str, float]]:
    """(seed, rule) -> per-run metrics of a montecarlo/reproduce results file (.jsonl[.gz])."""
    import gzip

    opener = gzip.open if path.suffix == ".gz" else open
    with opener(path, "rt") as fh:
        lines = [json.loads(line) for line in fh if line.strip()]
    return {(int(x["seed"]), x["rule"]): per_run_metrics(x["record"])
            for x in lines if x.get("status") == "ok"}


def table_one_comparison(budgeted: Path, paper: Path) -> str:
    """Table I metrics (mean over the honest robots) for both planners on the seeds both ran
    with both rules: R, NR, the gap NR - R, and budgeted's gap - paper's (paired)."""
    ours, ref = _experiment(budgeted), _experiment(paper)
    seeds = sorted(s for s, rule in ours if rule == "wmsr" and (s, "linear") in ours
                   and (s, "wmsr") in ref and (s, "linear") in ref)
    lines = []
    for metric, label in TABLE1_METRICS.items():
        gaps = {}
        for name, runs in (("paper", ref), ("budgeted", ours)):
            r = {s: runs[s, "wmsr"][metric] for s in seeds}
            nr = {s: runs[s, "linear"][metric] for s in seeds}
            gaps[name] = {s: nr[s] - r[s] for s in seeds}
            lines.append([label, name, str(len(seeds)), _fmt(mean_ci(r.values())),
                          _fmt(mean_ci(nr.values())), _fmt(paired_difference(r, nr)), ""])
        lines[-1][-1] = _fmt(paired_difference(gaps["paper"], gaps["budgeted"]))
    return markdown_table(["metric", "planner", "seeds", "R", "NR", "NR - R",
                           "budgeted's gap - paper's"], lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("study", type=Path)
    parser.add_argument("--attacks", type=Path, nargs="*", default=[])
    parser.add_argument("--table1", type=Path, nargs=2, metavar=("BUDGETED", "PAPER"),
                        help="results.jsonl[.gz] of a budgeted and a paper Table I experiment")
    args = parser.parse_args()
    rows = _load(args.study)
    print(planner_table(rows), "", difference_table(rows), sep="\n")
    attacks = [r for path in args.attacks for r in _load(path)]
    if attacks:
        print("", attack_table(attacks), "", resilience_table(attacks), sep="\n")
    if args.table1:
        print("", table_one_comparison(*args.table1), sep="\n")


if __name__ == "__main__":
    main()
