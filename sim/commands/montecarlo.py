"""``rmipp montecarlo SCENARIO --runs N``: many seeded missions, resilient and non-resilient.

Every seed ``seed_start + i`` draws a new field, new initial knowledge and new injections and runs
once per rule (paired R/NR, paper Section IV). Finished runs are appended at once to
``DIR/results.jsonl`` (see :mod:`sim.experiments`); ``--resume`` continues an interrupted
experiment. At the end the per-rule means with 95 % confidence intervals are printed and written
to ``DIR/summary.md``.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from rmipp import scenarios as shipped
from rmipp.sim.commands.outputs import check_directory
from rmipp.sim.experiments.intervals import interval_note
from rmipp.sim.experiments.runner import RULES, ExperimentResult, run_experiment
from rmipp.sim.experiments.tables import (
    load_paper_values,
    markdown_table,
    markdown_table_one,
    markdown_table_two,
    rule_summary,
    table_one,
    table_two,
)
from rmipp.sim.files import atomic_write_text
from rmipp.sim.mission.scenario import Scenario, load_scenario, with_overrides

__all__ = [
    "HELP",
    "NAME",
    "SUMMARY_METRICS",
    "add_arguments",
    "add_experiment_arguments",
    "add_record_argument",
    "check_record",
    "experiment_options",
    "parse_rules",
    "run",
    "summary_markdown",
]

NAME = "montecarlo"
HELP = "run N seeded missions (resilient and non-resilient, paired) into a results directory"

#: Per-run numbers summarised at the end.
SUMMARY_METRICS = (
    "err_signal",
    "err_length",
    "err_field",
    "rmse",
    "tracking_error",
    "localization_error",
    "rounds",
)


def parse_rules(text: str) -> tuple[str, ...]:
    """``"wmsr,linear"`` -> ``("wmsr", "linear")``; unknown names raise ValueError."""
    rules = tuple(r.strip() for r in text.split(",") if r.strip())
    bad = [r for r in rules if r not in RULES]
    if bad or not rules:
        raise ValueError(
            f"--rules {text!r}: expected a comma-separated subset of {','.join(RULES)}"
        )
    return rules


def add_experiment_arguments(parser: argparse.ArgumentParser, *, runs: int | None) -> None:
    """Options shared by montecarlo, reproduce and sweep."""
    parser.add_argument(
        "--runs", type=int, default=runs, required=runs is None, help="number of seeds"
    )
    parser.add_argument(
        "--workers",
        type=int,
        default=None,
        help="local worker processes (default: all CPUs; 1 = in this process)",
    )
    parser.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        default=None,
        help="run on a Dask distributed cluster at ADDRESS (needs the 'cluster' extra)",
    )
    parser.add_argument("--seed-start", type=int, default=0, help="first seed (default 0)")
    parser.add_argument(
        "--no-progress", action="store_true", help="no progress line on standard error"
    )
    parser.add_argument(
        "--rules",
        default=",".join(RULES),
        help="consensus rules, comma-separated (default wmsr,linear)",
    )


def experiment_options(args: argparse.Namespace) -> dict[str, Any]:
    """The :func:`sim.experiments.run_experiment` keywords of :func:`add_experiment_arguments`
    (and ``--resume``)."""
    return {
        "runs": args.runs,
        "workers": args.workers,
        "scheduler": args.scheduler,
        "resume": args.resume,
        "seed_start": args.seed_start,
        "rules": parse_rules(args.rules),
        "progress": not args.no_progress,
    }


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "scenario", type=Path, help="a scenario TOML file, or a shipped scenario's name"
    )
    add_experiment_arguments(parser, runs=None)
    parser.add_argument(
        "--out", type=Path, default=None, help="results directory (default runs/mc-<scenario>)"
    )
    parser.add_argument("--resume", action="store_true", help="continue an experiment in --out")
    parser.add_argument(
        "--retry-failed", action="store_true", help="with --resume, run failed runs again"
    )
    parser.add_argument(
        "--backend",
        choices=("physics", "kinematic"),
        default=None,
        help="motion backend (default: the scenario's)",
    )
    add_record_argument(parser)


def add_record_argument(parser: argparse.ArgumentParser) -> None:
    """``--record FILE.rrd``: the per-run metrics as a rerun recording (timeline ``run``)."""
    parser.add_argument(
        "--record",
        type=Path,
        default=None,
        metavar="FILE",
        help="also write the per-run metrics to this rerun recording (.rrd; timeline 'run')",
    )


def check_record(path: Path | None) -> None:
    """Refuse a ``--record`` path that is not an .rrd file before any run starts."""
    if path is not None and (path.suffix != ".rrd" or path.is_dir()):
        raise ValueError(f"--record {str(path)!r}: expected a file name ending in '.rrd'")


def _runs_per_rule(per_rule: dict) -> int:
    return min((max(e.n for e in m.values()) for m in per_rule.values()), default=0)


def summary_markdown(scenario: Scenario, result: ExperimentResult) -> str:
    """Per-rule means [95 % CI] of the run metrics, then Tables I and II of this scenario."""
    per_rule = rule_summary(result.lines, SUMMARY_METRICS)
    header = ["rule", *SUMMARY_METRICS]
    rows = [[rule, *(per_rule[rule][m].format() for m in SUMMARY_METRICS)] for rule in per_rule]
    paper = load_paper_values()
    text = [
        f"# Monte Carlo: {scenario.name}",
        "",
        f"{result.ok} runs ok, {result.failed} failed "
        f"(backend {scenario.motion.backend}); means with 95 % confidence intervals.",
        "",
        *([note, ""] if (note := interval_note(_runs_per_rule(per_rule))) else []),
        markdown_table(header, rows),
    ]
    one = table_one(result.lines, paper)
    if one:
        text += ["## Table I", "", markdown_table_one(one)]
    two = table_two(result.lines, paper)
    if two:
        text += ["## Table II", "", markdown_table_two(two)]
    return "\n".join(text)


def run(args: argparse.Namespace) -> int:
    scenario = load_scenario(shipped.resolve(args.scenario))
    if args.backend is not None:
        scenario = with_overrides(scenario, {"motion.backend": args.backend})
    out = args.out if args.out is not None else Path("runs") / f"mc-{scenario.name}"
    check_directory(out, "--out")
    check_record(args.record)
    result = run_experiment(
        scenario, out=out, retry_failed=args.retry_failed, **experiment_options(args)
    )
    text = summary_markdown(scenario, result)
    atomic_write_text(out / "summary.md", text)
    print(text)
    print(f"results: {result.results_path} ({result.ran} run now, {result.skipped} already done)")
    if args.record is not None and result.lines:
        from rmipp.sim.experiments.recording import record_experiment  # loads rerun

        record_experiment(args.record, result.lines, name=f"montecarlo {scenario.name}")
        print(f"recording: {args.record}  (view: rmipp view {args.record})")
    return 1 if result.failed and not result.ok else 0
