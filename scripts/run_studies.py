"""The experiments of docs/results.md as ``rmipp sweep`` calls, in one process.

One process, so that the offline meeting plan of the world (minutes to compute, memoised in
the process) is computed once for all studies. Kinematic backend, one worker, resumable::

    nice -n 10 .venv/bin/python scripts/run_studies.py --runs 20 [--scenario paper_n4_f1]

Every study is a directory of ``--out`` with ``summary.csv``, ``summary.md`` and ``sweep.png``
(docs/results.md reads them).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from rmipp.sim.commands.cli import main as rmipp

#: Study name -> the ``--param`` options of its sweep.
STUDIES: dict[str, list[str]] = {
    "budget": ["consensus.max_rounds=1,3", "planning.meeting=planned,random"],
    # Meetings that cost rounds: the robots stand at a random one of the sampled placements
    # (the placements eq. 9 averages over), not the best one, so the realised graphs are as
    # likely to be robust as the plan predicted.
    "costly": ["consensus.max_rounds=1,2,3,5", "planning.meeting=planned,random",
               "planning.placement=random"],
    "injection": ["attack.injection=[0.5,1.0],[2.0,4.0],[8.0,16.0]"],
    "behaviour": ["attack.behaviour=stubborn,byzantine"],
    "attackers": ["attack.count=1,2,0", "attack.beyond_tolerance=true"],
}


#: Study name -> the metrics of its figure.
PLOTS: dict[str, str] = {
    "budget": "err_signal,err_length,err_field,robust",
    "costly": "err_signal_oracle,err_length_oracle,err_field,robust",
    "injection": "err_signal,err_length,err_field,err_length_oracle",
    "behaviour": "err_signal,err_length,err_field,err_length_oracle",
    "attackers": "err_signal,err_length,err_field,err_length_oracle",
}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=20)
    parser.add_argument("--budget-runs", type=int, default=None, help="runs of the budget study")
    parser.add_argument("--scenario", default="paper_n4_f1",
                        help="scenario name or path; several comma-separated")
    parser.add_argument("--out", default="docs/experiments")
    parser.add_argument("--only", default=None, help="comma-separated study names")
    args = parser.parse_args()
    names = args.only.split(",") if args.only else list(STUDIES)
    for scenario in args.scenario.split(","):
        for name in names:
            run_study(name, scenario, args)
    return 0


def run_study(name: str, scenario: str, args: argparse.Namespace) -> None:
    """Run (or resume) one study of one scenario with ``rmipp sweep``."""
    runs = args.budget_runs if name in ("budget", "costly") and args.budget_runs else args.runs
    argv = ["sweep", scenario, "--runs", str(runs), "--workers", "1",
            "--backend", "kinematic", "--resume", "--no-progress",
            "--out", f"{args.out}/{name}-{Path(scenario).stem}"]
    for param in STUDIES[name]:
        argv += ["--param", param]
    argv += ["--plot", PLOTS[name]]
    start = time.perf_counter()
    code = rmipp(argv)
    wall = time.perf_counter() - start
    print(f"study {name} of {scenario}: exit {code}, {wall:.0f} s wall", flush=True)


if __name__ == "__main__":
    raise SystemExit(main())
