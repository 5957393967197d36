"""Planners side by side: team-map RMSE per metre driven (docs/planners.md).

For every seed, the paper world without attackers and with F = 0 (so only the planner differs;
kinematic backend): the ``"paper"`` planner first, then every other planner twice, at the
metres "paper" drove on that seed (``planning.budget`` = paper's driven metres per area; one
correction of the budget if the driven metres miss by more than ``TOLERANCE``) and at the full
budget (no ``planning.budget``: only the time to the meeting, ``motion.max_area_time`` at
``team.speed``). Each mission's readings of all robots are pooled into one GP with the true
hyperparameters (the pilot readings left out: they are the same for every planner), and its
RMSE over the free cells is the team map's; each robot's own map (its own readings and its
learned hyperparameters, paper Section IV) is scored too.

``--attacks`` runs the own-map study instead: paper vs budgeted (full budget), with the
scenario's attackers and without (``attack.robots = []``, F unchanged), under W-MSR (R) and
linear consensus (NR).

One JSON line per mission is appended to ``<out>/<label>.jsonl`` (seeds already there are
skipped, so a run can be resumed).

Usage::

    OPENBLAS_NUM_THREADS=1 python scripts/compare_planners.py paper_n4_f1 --seeds 20
    OPENBLAS_NUM_THREADS=1 python scripts/compare_planners.py paper_n4_f1 --attacks --seeds 10
    OPENBLAS_NUM_THREADS=1 python scripts/compare_planners.py paper_n7_f2 --seeds 20 \
        --planners budgeted lawnmower --matched-only
"""

from __future__ import annotations

import argparse
import json
import logging
import time
from pathlib import Path

import numpy as np

from rmipp.planning.gp import Hyperparameters, condition
from rmipp.scenarios import resolve
from rmipp.sim.mission.loop import run_mission
from rmipp.sim.mission.observer import NullObserver
from rmipp.sim.mission.scenario import load_scenario, with_overrides

ROOT = Path(__file__).resolve().parents[1]
log = logging.getLogger("compare_planners")

PLANNERS = ("paper", "budgeted", "lawnmower", "random")
#: Matched metres: the driven metres of a planner within this fraction of paper's.
TOLERANCE = 0.05


class Readings(NullObserver):
    """Keeps every robot's readings (estimated positions, values) and the true field."""

    def __init__(self) -> None:
        self.positions: list[np.ndarray] = []
        self.values: list[np.ndarray] = []
        self.planned = 0.0

    def on_setup(self, **kw) -> None:
        self.truth = np.asarray(kw["true_field"], dtype=float)
        self.free = ~np.asarray(kw["blocked"], dtype=bool)
        self.centres = np.asarray(kw["centres"], dtype=float)
        self.hyper = (float(kw["true_signal"]), float(kw["true_length"]))

    def on_plan(self, *, t, area, robot, path, q, gain) -> None:
        path = np.asarray(path, dtype=float)
        if len(path) > 1:
            self.planned += float(np.hypot(*np.diff(path, axis=0).T).sum())

    def on_measurements(self, *, t, robot, positions, values, attacked, times=None) -> None:
        self.positions.append(np.asarray(positions, dtype=float).reshape(-1, 2))
        self.values.append(np.asarray(values, dtype=float).reshape(-1))

    def team_rmse(self, noise: float) -> tuple[float, int]:
        """RMSE over the free cells of one GP on every reading, true hyperparameters."""
        x, y = np.concatenate(self.positions), np.concatenate(self.values)
        post = condition(x, y, Hyperparameters(self.hyper[0], self.hyper[1], noise))
        cells = self.centres[self.free]
        err = post.predict(cells, return_var=False) - self.truth[self.free]
        distinct = len(np.unique(np.floor(x).astype(int), axis=0))  # 1 m cells
        return float(np.sqrt(np.mean(err**2))), distinct


def base_scenario(name: str, *, attackers: bool = False):
    sc = load_scenario(resolve(name))
    overrides = {"motion.backend": "kinematic"}
    if not attackers:
        overrides.update({"attack.robots": [], "consensus.F": 0})
    return with_overrides(sc, overrides)


def mission(sc, seed: int, planner: str, budget: float, rule: str | None = None) -> dict:
    """One mission's row: team and own-map RMSE, metres, planning seconds per area."""
    sc = with_overrides(sc, {"planning.planner": planner, "planning.budget": budget})
    obs = Readings()
    start = time.process_time()
    result = run_mission(sc, seed=seed, rule=rule, observer=obs)
    cpu = time.process_time() - start
    team, distinct = obs.team_rmse(sc.field.noise)
    honest = [r for r in result.robots if not r.attacked]
    return {
        "planner": planner, "seed": seed, "rule": result.rule, "budget": budget,
        "attackers": list(result.attackers), "team_rmse": team, "distinct_cells": distinct,
        "own_rmse": float(np.mean([r.rmse for r in honest])),
        "own_rmse_robots": [r.rmse for r in result.robots],
        "driven": float(sum(r.path_length for r in result.robots)), "planned": obs.planned,
        "readings": int(sum(len(v) for v in obs.values)),
        "planning_s_per_area": result.timings.get("planning", 0.0) / sc.planning.areas,
        "sim_time": result.sim_time, "stuck": int(sum(r.stuck for r in result.robots)),
        "cpu_s": cpu,
    }


def matched(sc, seed: int, planner: str, target: float) -> dict:
    """``planner`` at ``target`` driven metres (budget per area; one correction)."""
    areas = sc.planning.areas
    budget = target / areas
    row = mission(sc, seed, planner, budget)
    if abs(row["driven"] / target - 1.0) > TOLERANCE:
        budget *= target / max(row["driven"], 1e-9)
        row = mission(sc, seed, planner, budget)
    row["condition"] = "matched"
    row["paper_driven"] = target
    return row


def planner_rows(sc, seed: int, planners=PLANNERS, full_budget: bool = True) -> list[dict]:
    paper = mission(sc, seed, "paper", 0.0)
    paper["condition"] = "paper"
    rows = [paper]
    for planner in planners:
        if planner == "paper":
            continue
        rows.append(matched(sc, seed, planner, paper["driven"]))
        if full_budget:
            full = mission(sc, seed, planner, 0.0)
            full["condition"] = "full"
            rows.append(full)
    return rows


def attack_rows(name: str, seed: int) -> list[dict]:
    rows = []
    for attackers in (True, False):
        sc = load_scenario(resolve(name))
        over = {"motion.backend": "kinematic"}
        if not attackers:
            over["attack.robots"] = []
        sc = with_overrides(sc, over)
        for planner in ("paper", "budgeted"):
            for rule in ("wmsr", "linear"):
                row = mission(sc, seed, planner, 0.0, rule=rule)
                row.update(condition="attacks" if attackers else "no_attacks", config=name)
                rows.append(row)
    return rows


def _done(path: Path) -> set[int]:
    if not path.exists():
        return set()
    return {json.loads(line)["seed"] for line in path.read_text().splitlines() if line.strip()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("configs", nargs="+")
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--first", type=int, default=1)
    parser.add_argument("--attacks", action="store_true", help="the own-map attack study")
    parser.add_argument("--planners", nargs="+", default=list(PLANNERS), choices=PLANNERS,
                        help="planners to compare with paper (default: all)")
    parser.add_argument("--matched-only", action="store_true",
                        help="only at paper's metres, not at the full budget")
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "planners" / "runs")
    args = parser.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    logging.getLogger("rmipp").setLevel(logging.WARNING)
    args.out.mkdir(parents=True, exist_ok=True)
    for name in args.configs:
        path = args.out / (f"attacks-{name}.jsonl" if args.attacks else f"{name}.jsonl")
        done = _done(path)
        for seed in range(args.first, args.first + args.seeds):
            if seed in done:
                continue
            start = time.perf_counter()
            rows = (attack_rows(name, seed) if args.attacks
                    else planner_rows(base_scenario(name), seed, args.planners,
                                      not args.matched_only))
            with path.open("a") as fh:
                for row in rows:
                    fh.write(json.dumps({"config": name, **row}) + "\n")
            log.info("%s seed %d: %d missions in %.0f s", name, seed, len(rows),
                     time.perf_counter() - start)


if __name__ == "__main__":
    main()
