"""``rmipp sweep SCENARIO --param KEY=V1,V2,...``: a Monte Carlo experiment per parameter value.

Any scenario key (dotted, as in :func:`sim.scenario.with_overrides`) can be swept; several
``--param`` options form a grid. Each point is a paired R/NR Monte Carlo experiment in its own
subdirectory of ``--out`` (resumable), and the sweep ends with ``summary.csv``, ``summary.md`` and
``sweep.png``: tracking error, localization error and err(y) against the first swept parameter,
R against NR, with 95 % confidence bands.

Values are TOML scalars (``0.5``, ``true``, ``"ekf"``); a bare word is taken as a string.
"""

from __future__ import annotations

import argparse
import itertools
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from rmipp import scenarios as shipped
from rmipp.sim.commands.montecarlo import add_experiment_arguments, experiment_options
from rmipp.sim.commands.params import parse_param, parse_value
from rmipp.sim.experiments.intervals import interval_note
from rmipp.sim.experiments.runner import run_experiment
from rmipp.sim.experiments.tables import (
    markdown_table,
    paired_difference,
    per_run_metrics,
    rule_summary,
    write_csv,
)
from rmipp.sim.files import atomic_write_text
from rmipp.sim.mission.scenario import Scenario, ScenarioError, load_scenario, with_overrides

__all__ = [
    "HELP",
    "METRICS",
    "METRIC_LABELS",
    "NAME",
    "PLOT_METRICS",
    "add_arguments",
    "grid_points",
    "parse_param",
    "parse_plot",
    "parse_value",
    "point_directory",
    "run",
]

NAME = "sweep"
HELP = "sweep scenario keys over values; a paired R/NR Monte Carlo at every point"

#: Summarised per point and rule.
METRICS = (
    "tracking_error",
    "localization_error",
    "err_field",
    "err_signal",
    "err_length",
    "rmse",
    "err_signal_oracle",
    "err_length_oracle",
    "nlpd",
    "rounds",
    "robust",
)

#: Plotted against the swept value (the default of ``--plot``).
PLOT_METRICS = {
    "tracking_error": "tracking error (m)",
    "localization_error": "localization error (m)",
    "err_field": "err(y)",
}

#: Titles of the metrics ``--plot`` can choose (any of :data:`METRICS`).
METRIC_LABELS = PLOT_METRICS | {
    "err_signal": "err(s_k)",
    "err_length": "err(l_k)",
    "rmse": "RMSE(y)",
    "err_signal_oracle": "err(s_k) vs full-field fit",
    "err_length_oracle": "err(l_k) vs full-field fit",
    "nlpd": "NLPD(y)",
    "rounds": "rounds per meeting",
    "robust": "fraction of robust meetings",
}


def parse_plot(text: str | None) -> dict[str, str]:
    """``--plot err_signal,robust`` -> their titles; None -> :data:`PLOT_METRICS`."""
    if text is None:
        return dict(PLOT_METRICS)
    names = [t.strip() for t in text.split(",") if t.strip()]
    unknown = [n for n in names if n not in METRICS]
    if unknown or not names:
        raise ValueError(f"--plot {text!r}: expected metrics among {', '.join(METRICS)}")
    return {n: METRIC_LABELS[n] for n in names}


def grid_points(params: Sequence[tuple[str, list[Any]]]) -> list[dict[str, Any]]:
    """Every combination of the swept values, first parameter slowest."""
    keys = [k for k, _ in params]
    if len(set(keys)) != len(keys):
        raise ValueError(f"--param: a key is given twice ({', '.join(keys)})")
    return [
        dict(zip(keys, combo, strict=True)) for combo in itertools.product(*(v for _, v in params))
    ]


def point_directory(point: dict[str, Any]) -> str:
    """Subdirectory name of a grid point, e.g. ``motion.noise_scale=0.5``."""
    parts = [f"{k}={_plain(v)}" for k, v in point.items()]
    return "__".join(parts).replace("/", "_").replace(" ", "_")


def _plain(value: Any) -> str:
    """A value as it appears in names: an array ``[2, 4]`` as ``2-4``."""
    if isinstance(value, list):
        return "-".join(str(v) for v in value)
    return str(value)


def _scenario_at(base: Scenario, point: dict[str, Any]) -> Scenario:
    try:
        return with_overrides(base, point)
    except ScenarioError as exc:
        shown = ", ".join(f"{k}={v!r}" for k, v in point.items())
        raise ValueError(f"--param {shown}: {exc}") from None


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "scenario", type=Path, help="a scenario TOML file, or a shipped scenario's name"
    )
    parser.add_argument(
        "--param",
        action="append",
        required=True,
        metavar="KEY=V1,V2,...",
        help="a scenario key and its values; repeat for a grid",
    )
    add_experiment_arguments(parser, runs=None)
    parser.add_argument(
        "--out", type=Path, default=None, help="output directory (default runs/sweep-<scenario>)"
    )
    parser.add_argument("--resume", action="store_true", help="continue an interrupted sweep")
    parser.add_argument(
        "--plot", default=None, metavar="M1,M2,...",
        help="metrics of sweep.png (default tracking_error,localization_error,err_field)",
    )
    parser.add_argument(
        "--backend",
        choices=("physics", "kinematic"),
        default=None,
        help="motion backend (default: the scenario's)",
    )


def _numeric(values: Sequence[Any]) -> bool:
    return all(isinstance(v, int | float) and not isinstance(v, bool) for v in values)


def run(args: argparse.Namespace) -> int:
    base = load_scenario(shipped.resolve(args.scenario))
    if args.backend is not None:
        base = with_overrides(base, {"motion.backend": args.backend})
    params = [parse_param(p) for p in args.param]
    points = grid_points(params)
    scenarios = [_scenario_at(base, point) for point in points]  # validate all before running
    options = experiment_options(args)  # checks --rules before any run starts
    plot_metrics = parse_plot(getattr(args, "plot", None))
    out = args.out if args.out is not None else Path("runs") / f"sweep-{base.name}"
    out.mkdir(parents=True, exist_ok=True)

    first_key, first_values = params[0]
    numeric = _numeric(first_values)
    rows: list[dict[str, Any]] = []
    md_rows: list[list[str]] = []
    plot_points: list[dict[str, Any]] = []
    for k, (point, scenario) in enumerate(zip(points, scenarios, strict=True), 1):
        result = run_experiment(
            scenario,
            out=out / point_directory(point),
            label=f"[{k}/{len(points)}] {point_directory(point)}",
            **options,
        )
        summary = rule_summary(result.lines, METRICS)
        by_rule = {
            rule: {
                int(d["seed"]): per_run_metrics(d["record"])["err_field"]
                for d in result.lines
                if d["status"] == "ok" and d["rule"] == rule
            }
            for rule in summary
        }
        diff = paired_difference(by_rule.get("wmsr", {}), by_rule.get("linear", {}))
        for rule, estimates in summary.items():
            row: dict[str, Any] = dict(point) | {"rule": rule}
            for metric, e in estimates.items():
                row |= {f"{metric}_mean": e.mean, f"{metric}_low": e.low, f"{metric}_high": e.high}
            row |= {"runs": estimates[METRICS[0]].n, "failed": result.failed}
            row |= {"err_field_diff_mean": diff.mean, "err_field_diff_low": diff.low}
            row |= {"err_field_diff_high": diff.high}
            rows.append(row)
            md_rows.append(
                [
                    *(str(v) for v in point.values()),
                    rule,
                    *(estimates[m].format() for m in METRICS),
                    diff.format(),
                ]
            )
        others = {k2: v for k2, v in point.items() if k2 != first_key}
        value = point[first_key]
        plot_points.append(
            {
                "value": float(value) if numeric else first_values.index(value),
                "group": ", ".join(f"{k2}={v}" for k2, v in others.items()),
                "estimates": summary,
            }
        )

    write_csv(out / "summary.csv", rows)
    header = [*(k for k, _ in params), "rule", *METRICS, "err(y) NR - R (paired)"]
    text = "\n".join(
        [
            f"# Sweep of {base.name}: {', '.join(k for k, _ in params)}",
            "",
            f"{args.runs} runs per point and rule; mean [95 % CI] (Wilson for the proportions "
            "robust and P_r, t otherwise).",
            "",
            *([interval_note(args.runs), ""] if interval_note(args.runs) else []),
            markdown_table(header, md_rows),
        ]
    )
    atomic_write_text(out / "summary.md", text)
    from rmipp.sim.experiments.figures import plot_sweep  # loads matplotlib

    plot_sweep(
        plot_points,
        first_key,
        plot_metrics,
        out / "sweep.png",
        tick_labels=None if numeric else [str(v) for v in first_values],
    )
    print(text)
    print(f"summary and plot in {out}")
    finite = [r for r in rows if not math.isnan(r.get("err_field_mean", math.nan))]
    return 0 if finite else 1
