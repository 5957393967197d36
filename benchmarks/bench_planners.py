"""Every planner on the same fields and seeds: team-map RMSE per metre and planning time,
as ratios against "paper", in one run (docs/planners.md).

For each configuration (paper world, no attackers, F = 0, kinematic) and seed the "paper"
mission runs first; every other planner then runs at the metres paper drove (matched, as in
``scripts/compare_planners.py``) and at the full budget. The team map is one GP on every
robot's readings with the true hyperparameters, scored over the free cells. Every call of a
planner inside the missions is timed in CPU seconds (``time.process_time``, one BLAS thread,
so other jobs on the machine slow it less than wall time); the n = 20 line times every planner
on the n = 7 missions' requests with each robot tripled (up to 20: the same starts, goals,
priors and sensed cells), full budget. Ratios are of means over the same seeds and areas.

Run::

    OPENBLAS_NUM_THREADS=1 nice -n 10 .venv/bin/python benchmarks/bench_planners.py --seeds 3
"""

from __future__ import annotations

import argparse
import json
import logging
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "scripts"))

from compare_planners import PLANNERS, base_scenario, matched, mission  # noqa: E402

from rmipp.planning.planners import AreaRequest, plan_area  # noqa: E402
from rmipp.sim.mission import stages  # noqa: E402

COMMIT = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                        cwd=ROOT, check=False).stdout.strip()


class PlanTimer:
    """Replaces the mission's planner dispatch: times every call, keeps the requests."""

    def __init__(self) -> None:
        self.calls: list[tuple[str, float, AreaRequest]] = []
        self.original = stages.plan_with

    def __enter__(self) -> PlanTimer:
        def timed(name: str, request: AreaRequest):
            start = time.process_time()
            plan = self.original(name, request)
            self.calls.append((name, time.process_time() - start, request))
            return plan

        stages.plan_with = timed
        return self

    def __exit__(self, *exc) -> None:
        stages.plan_with = self.original


def repeated(request: AreaRequest, n: int) -> AreaRequest:
    """``request`` with its robots repeated up to ``n`` (same starts, goals, priors, sensed)."""
    idx = [k % request.n for k in range(n)]

    def pick(seq):
        return None if seq is None else [seq[k] for k in idx]

    return AreaRequest(request.grid, np.asarray(request.starts)[idx],
                       np.asarray(request.goals)[idx], request.area_cells,
                       covariances=pick(request.covariances), gains=pick(request.gains),
                       sensed=pick(request.sensed), alpha=request.alpha, budget=None,
                       time_limit=request.time_limit, travel=request.travel,
                       seed=request.seed)


def run(configs, seeds, big_n: int) -> list[dict]:
    rows = []
    for name in configs:
        sc = base_scenario(name)
        for seed in seeds:
            with PlanTimer() as timer:
                paper = mission(sc, seed, "paper", 0.0)
            rows.append({"config": name, "seed": seed, "planner": "paper",
                         "condition": "paper", **_scores(paper, timer)})
            requests = [req for _, _, req in timer.calls]
            for planner in PLANNERS[1:]:
                for condition in ("matched", "full"):
                    with PlanTimer() as timer:
                        row = (matched(sc, seed, planner, paper["driven"])
                               if condition == "matched" else mission(sc, seed, planner, 0.0))
                    rows.append({"config": name, "seed": seed, "planner": planner,
                                 "condition": condition, **_scores(row, timer)})
            if sc.team.n == 7 and big_n:
                for planner in PLANNERS:
                    times = []
                    for req in requests:
                        big = repeated(replace_budget(req), big_n)
                        start = time.process_time()
                        plan_area(planner, big)
                        times.append(time.process_time() - start)
                    rows.append({"config": f"{name} x{big_n}", "seed": seed,
                                 "planner": planner, "condition": "full",
                                 "plan_cpu_s": float(np.mean(times)),
                                 "plan_cpu_max_s": float(np.max(times))})
            logging.info("%s seed %d done", name, seed)
    return rows


def replace_budget(request: AreaRequest) -> AreaRequest:
    return request if request.budget is None else replace(request, budget=None)


def _scores(row: dict, timer: PlanTimer) -> dict:
    times = [t for _, t, _ in timer.calls]  # one call per area
    return {"team_rmse": row["team_rmse"], "driven": row["driven"],
            "rmse_per_metre": row["team_rmse"] / max(row["driven"], 1e-9),
            "plan_cpu_s": float(np.mean(times)), "plan_cpu_max_s": float(np.max(times)),
            "own_rmse": row["own_rmse"]}


def summary(rows: list[dict]) -> str:
    """Markdown table: means over seeds, and ratios against paper on the same seeds."""
    lines = ["| config | planner | budget | team RMSE | x paper | metres | x paper | "
             "plan CPU s/area | x paper |", "|" + " --- |" * 9]
    by = {}
    for r in rows:
        by.setdefault((r["config"], r["planner"], r["condition"]), []).append(r)
    for (config, planner, condition), group in by.items():
        ref = by.get((config, "paper", "paper" if "team_rmse" in group[0] else "full"), group)

        def mean(key, g):
            return float(np.mean([x[key] for x in g])) if key in g[0] else float("nan")

        cells = [config, planner, condition]
        for key in ("team_rmse", "driven", "plan_cpu_s"):
            value, base = mean(key, group), mean(key, ref)
            cells += [f"{value:.4g}", f"{value / base:.2f}" if base == base and base else "-"]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--configs", nargs="+", default=["paper_n4_f1", "paper_n7_f2"])
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--big-n", type=int, default=20)
    parser.add_argument("--json", type=Path, help="write every row here")
    args = parser.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    logging.getLogger("rmipp").setLevel(logging.WARNING)
    start = time.perf_counter()
    rows = run(args.configs, range(1, args.seeds + 1), args.big_n)
    load = Path("/proc/loadavg").read_text().split()[:3] if Path("/proc/loadavg").exists() else []
    print(f"commit {COMMIT}, {time.strftime('%Y-%m-%d')}, load average {' '.join(load)}, "
          f"{time.perf_counter() - start:.0f} s wall")
    print(summary(rows))
    if args.json:
        args.json.write_text("\n".join(json.dumps(r) for r in rows) + "\n")


if __name__ == "__main__":
    main()
