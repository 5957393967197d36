"""``rmipp reproduce``: the paper's Tables I and II and Fig. 6 from our own Monte Carlo runs.

Runs the five configurations of the paper's Section IV (``scenarios/paper_n4_f1.toml`` ...
``paper_n7_f2.toml``), each ``--runs`` seeds with resilient (W-MSR) and non-resilient (linear)
consensus, through the experiment machinery of :mod:`sim.experiments` (so it can be resumed and
sent to a Dask cluster). The default backend is ``kinematic`` (integrated unicycle, several times
faster than PyBullet; the paper's numbers do not depend on the physics); pass
``--backend physics`` for the full simulation.

Writes to ``--out``: ``tables.md`` (both tables, ours with 95 % CIs next to the paper's values
and the ratio, and every reading of the paper's errors), ``table1.csv``, ``table2.csv``,
``readings.csv``, ``table1.png``, ``table2.png`` and ``fig6.png``
(one run of paper_n4_f1: actual field, initial knowledge, maps learned with R and NR), plus one
experiment directory per configuration.
"""

from __future__ import annotations

import argparse
import logging
import os
from pathlib import Path

from rmipp import scenarios as shipped
from rmipp.sim.commands.montecarlo import (
    add_experiment_arguments,
    add_record_argument,
    check_record,
    experiment_options,
)
from rmipp.sim.experiments.intervals import interval_note
from rmipp.sim.experiments.readings import markdown_readings, readings_csv, table_readings
from rmipp.sim.experiments.runner import prepare_offline, run_experiment
from rmipp.sim.experiments.tables import (
    EXTRA_METRICS,
    load_paper_values,
    markdown_table_one,
    markdown_table_two,
    table_one,
    table_one_csv,
    table_two,
    table_two_csv,
    write_csv,
)
from rmipp.sim.files import atomic_write_text
from rmipp.sim.mission.scenario import Scenario, list_scenarios, load_scenario, with_overrides

__all__ = [
    "DEFAULT_RUNS",
    "HELP",
    "NAME",
    "add_arguments",
    "default_scenarios",
    "paper_scenarios",
    "run",
    "tables_markdown",
]

log = logging.getLogger(__name__)

NAME = "reproduce"
HELP = "regenerate the paper's Tables I and II and Fig. 6 (five configurations, R vs NR)"

DEFAULT_RUNS = 20


def default_scenarios() -> Path:
    """The shipped scenarios' directory (package data of :mod:`rmipp.scenarios`)."""
    return shipped.directory()


def paper_scenarios(directory: str | Path) -> list[Path]:
    """The ``paper_*.toml`` files of ``directory``, sorted by name."""
    files = [p for p in list_scenarios(directory) if p.name.startswith("paper_")]
    if not files:
        raise ValueError(f"--scenarios {directory}: no paper_*.toml scenario files there")
    return files


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_experiment_arguments(parser, runs=DEFAULT_RUNS)
    parser.add_argument(
        "--out", type=Path, default=Path("runs") / "reproduce", help="output directory"
    )
    parser.add_argument(
        "--backend",
        choices=("kinematic", "physics"),
        default="kinematic",
        help="motion backend (default kinematic, for speed)",
    )
    parser.add_argument(
        "--scenarios",
        type=Path,
        default=None,
        help="directory with the paper_*.toml configurations (default: the repository's)",
    )
    parser.add_argument("--resume", action="store_true", help="continue an interrupted run")
    parser.add_argument(
        "--figure-seed", type=int, default=0, help="seed of the Fig. 6 run (default 0)"
    )
    parser.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    parser.add_argument(
        "--worlds", type=int, default=0, metavar="K",
        help="run every configuration in K generated worlds (world.generator) instead of its "
             "own; tables over worlds in worlds.md (default 0: the configurations' worlds)",
    )
    parser.add_argument(
        "--generator", choices=("blocks", "maze", "office"), default="blocks",
        help="kind of generated world for --worlds (default blocks, as the paper's)",
    )
    parser.add_argument(
        "--world-seeds", type=int, default=0, metavar="FIRST",
        help="generator_seed of the first world (default 0): worlds FIRST .. FIRST + K - 1",
    )
    add_record_argument(parser)


def tables_markdown(lines: list[dict], runs: int, backend: str) -> str:
    """Both tables with a short legend."""
    paper = load_paper_values()
    one, two = table_one(lines, paper), table_two(lines, paper)
    return "\n".join(
        [
            "# Reproduction of Wehbe & Williams, Tables I and II",
            "",
            f"{runs} runs per configuration and rule (the paper: {paper['runs']}), backend "
            f"{backend}. Ours: mean [95 % t confidence interval] over runs of the per-run "
            "averages over well-behaving robots; paper values copied from the paper; "
            "ours/paper is the ratio of the means. NR - R is the paired difference over seeds. "
            "Proportions (P_r) carry Wilson intervals, inside [0, 1]; they bound the variance "
            "of a per-run value by p (1 - p), so they are conservative. At sb* every run has "
            "the same P_r (the offline plan belongs to the world): its interval is that bound, "
            "not a spread between runs.",
            "",
            *([interval_note(runs), ""] if interval_note(runs) else []),
            "## Table I: resilient (R) and non-resilient (NR) MIPP",
            "",
            markdown_table_one(one),
            "## Table II: communication at sb* (best subarea) and sb^r (random subarea)",
            "",
            "P_r = probability of (r,s)-robustness (eq. 6) averaged over a run's meetings, "
            "#_t = expected rounds until the union of realised graphs is robust; 'realised at "
            "sb*' is P_r under the true radio at the robots' actual positions and the rounds "
            "they needed.",
            "",
            markdown_table_two(two),
            "## Table I b: the same runs under metrics beside the paper's",
            "",
            "err(s_k), err(l_k) against a maximum-likelihood fit to one noisy reading at every "
            "free cell (what the field itself determines), relative errors err / true value, "
            "and the map's RMSE, SMSE and NLPD against the true field (docs/experiments.md).",
            "",
            markdown_table_one(table_one(lines, None, metrics=tuple(EXTRA_METRICS))),
            "## Table I c: every reading of the paper's errors, next to its values",
            "",
            "The paper's err(y) read as the error against the true field, against the GP mean "
            "of the robot's own readings under the reference hyperparameters (err_mean_"
            "reference), as an RMSE, and the centralised honest GP's RMSE; err(s_k) and "
            "err(l_k) as absolute errors, signed errors (compared by the absolute value of "
            "their mean) and against the full-field fit. Each next to the paper's value of "
            "the error it reads; NR/R compares the size of the effect (sim/experiments/"
            "readings.py).",
            "",
            markdown_readings(table_readings(lines, paper)),
        ]
    )


def _prepare(path: Path, backend: str) -> Scenario:
    scenario = load_scenario(path)
    return with_overrides(scenario, {"motion.backend": backend})


def generated_worlds(scenario: Scenario, worlds: int, generator: str, first: int = 0
                     ) -> list[Scenario]:
    """``scenario`` in ``worlds`` generated worlds, named ``<name>+w<k>``.

    The obstacles are drawn by ``generator`` with ``generator_seed = first .. first + K - 1``
    at the share of blocked cells of the configuration's own world (the paper scenarios':
    0.19), so that the worlds are as crowded as the one they replace; everything else is the
    configuration's.
    """
    from rmipp.sim.experiments.worlds import world_name
    from rmipp.sim.physics.worldgen import MAX_DENSITY

    density = min(MAX_DENSITY, max(0.01, round(float(scenario.blocked().mean()), 3)))
    return [
        with_overrides(scenario, {
            "name": world_name(scenario.name, k), "world.obstacles": [],
            "world.generator": generator, "world.generator_seed": k, "world.density": density,
        })
        for k in range(first, first + worlds)
    ]


def worlds_markdown(lines: list[dict], runs: int, worlds: int, generator: str,
                    backend: str) -> str:
    """Tables I and II over generated worlds (:mod:`rmipp.sim.experiments.worlds`)."""
    from rmipp.sim.experiments.worlds import BOOTSTRAP_RESAMPLES, markdown_worlds, world_rows

    return "\n".join([
        "# Tables I and II over generated worlds",
        "",
        f"{worlds} '{generator}' worlds per configuration, {runs} seeds per world and rule, "
        f"backend {backend}; every world has its own obstacles, radio, communication map and "
        "meeting plan. Mean over worlds of the per-world means; two-level 95 % interval from a "
        f"two-stage cluster bootstrap ({BOOTSTRAP_RESAMPLES} resamples: worlds, then seeds "
        "within them); between-world sd of the per-world means. 'verdict holds in': worlds "
        "where R beats NR (NR - R > 0) or sb* beats sb^r (higher P_r, fewer rounds) on "
        "average over the world's seeds; 'significantly': where the world's paired 95 % t "
        "interval is on that side of zero.",
        "",
        *([interval_note(runs), ""] if interval_note(runs) else []),
        *([f"Note: {worlds} world(s): a bootstrap over fewer than 10 worlds understates the "
           "between-world uncertainty; the two-level intervals are not informative.", ""]
          if worlds < 10 else []),
        markdown_worlds(world_rows(lines, load_paper_values())),
    ])


def run(args: argparse.Namespace) -> int:
    directory = args.scenarios if args.scenarios is not None else default_scenarios()
    scenarios = [_prepare(p, args.backend) for p in paper_scenarios(directory)]
    if args.worlds < 0 or args.world_seeds < 0:
        raise ValueError(f"--worlds {args.worlds} --world-seeds {args.world_seeds}: expected "
                         "numbers >= 0")
    if args.worlds:
        scenarios = [w for sc in scenarios
                     for w in generated_worlds(sc, args.worlds, args.generator,
                                               args.world_seeds)]
    options = experiment_options(args)  # checks --rules before any run starts
    check_record(args.record)
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    lines: list[dict] = []
    offline = None
    if not options["scheduler"] and options["workers"] != 1:
        # The five worlds' meeting plans and communication maps, built once and in parallel;
        # every configuration's workers start with them.
        log.info("building the offline plans of %d configurations", len(scenarios))
        offline = prepare_offline(scenarios, workers=options["workers"] or os.cpu_count() or 1)
    for k, scenario in enumerate(scenarios, 1):
        result = run_experiment(
            scenario,
            out=out / scenario.name,
            label=f"[{k}/{len(scenarios)}] {scenario.name}",
            offline=offline,
            **options,
        )
        lines += result.lines
        if result.failed:
            log.warning(
                "%s: %d runs failed (see %s)", scenario.name, result.failed, result.results_path
            )

    if args.worlds:
        return _finish_worlds(args, out, lines)
    paper = load_paper_values()
    one, two = table_one(lines, paper), table_two(lines, paper)
    text = tables_markdown(lines, args.runs, args.backend)
    atomic_write_text(out / "tables.md", text)
    write_csv(out / "table1.csv", table_one_csv(one))
    write_csv(out / "table2.csv", table_two_csv(two))
    write_csv(out / "readings.csv", readings_csv(table_readings(lines, paper)))
    print(text)
    if not args.no_figures:
        # matplotlib and rerun load only when used (each about a second: see cli)
        from rmipp.sim.experiments.figures import (
            fig6_data,
            plot_fig6,
            plot_table_one,
            plot_table_two,
        )

        if one:
            plot_table_one(one, out / "table1.png")
        if two:
            plot_table_two(two, out / "table2.png")
        figure = next((s for s in scenarios if s.name == "paper_n4_f1"), scenarios[0])
        plot_fig6(fig6_data(figure, seed=args.figure_seed), out / "fig6.png")
    if args.record is not None and lines:
        from rmipp.sim.experiments.recording import record_experiment

        record_experiment(args.record, lines, name="reproduce")
        print(f"recording: {args.record}  (view: rmipp view {args.record})")
    print(f"tables and figures in {out}")
    return 0


def _finish_worlds(args: argparse.Namespace, out: Path, lines: list[dict]) -> int:
    """``--worlds``: worlds.md and worlds.csv (no per-world tables or figures)."""
    from rmipp.sim.experiments.worlds import world_rows, worlds_csv

    text = worlds_markdown(lines, args.runs, args.worlds, args.generator, args.backend)
    atomic_write_text(out / "worlds.md", text)
    write_csv(out / "worlds.csv", worlds_csv(world_rows(lines, load_paper_values())))
    print(text)
    if args.record is not None and lines:
        from rmipp.sim.experiments.recording import record_experiment

        record_experiment(args.record, lines, name="reproduce")
    print(f"tables over worlds in {out}")
    return 0
