"""Attack strength down to stealthy: NR - R of every metric against the attackers' offset.

Two ``rmipp sweep`` studies per configuration, each resumable, then the curves:

* ``uniform``: the paper's injection with a fixed offset ``attack.injection = c`` per reading,
  ``c`` from half the sensor noise's standard deviation (0.025 at noise 0.05) to three field
  standard deviations (3.0; the paper's s_k is 0.5-1.5);
* ``smooth``: the colluders' shared GP-shaped bias (``attack.shape = "smooth"``, no constant
  part) with ``attack.smooth_signal = c`` over the same values, length
  ``attack.smooth_length`` (default 2 m).

Every point is a paired R/NR experiment of ``--runs`` seeds (kinematic backend);
``DIR/<configuration>-<shape>/`` holds the sweep (``summary.md``, ``sweep.png``, the runs),
``DIR/curves.csv`` every point's paired NR - R of every metric
(:func:`rmipp.sim.experiments.curves.paired_curves`) and ``DIR/curves-<configuration>.png``
the curves, both shapes in one figure. The full study (five configurations, 100 seeds a point)::

    nice -n 10 .venv/bin/python scripts/attack_strength.py --runs 100 --workers 2

and a check at small scale::

    .venv/bin/python scripts/attack_strength.py --runs 3 --values 0.05,1.0 \\
        --scenario paper_n4_f1 --out /tmp/attack-check
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from rmipp.sim.commands.cli import main as rmipp
from rmipp.sim.commands.sweep import parse_value, point_directory
from rmipp.sim.experiments.curves import paired_curves, plot_curves
from rmipp.sim.experiments.runner import read_results
from rmipp.sim.experiments.tables import write_csv

#: Offsets (uniform) and bias scales (smooth): 0.5 sensor-noise std up to 3 field std.
VALUES = "0.025,0.05,0.1,0.25,0.5,1.0,2.0,3.0"
CONFIGURATIONS = "paper_n4_f1,paper_n5_f1,paper_n6_f1,paper_n6_f2,paper_n7_f2"


def shape_params(shape: str, values: str, smooth_length: float | None) -> list[str]:
    """The ``--param`` options of a shape's sweep; the swept key comes first."""
    if shape == "uniform":
        return [f"attack.injection={values}"]
    params = [f"attack.smooth_signal={values}", "attack.shape=smooth", "attack.injection=0.0"]
    if smooth_length is not None:
        params.append(f"attack.smooth_length={smooth_length}")
    return params


def _points(params: list[str]) -> list[dict]:
    """The grid points of a sweep, as ``rmipp sweep`` names their directories."""
    key, values = params[0].split("=", 1)
    fixed = {p.split("=", 1)[0]: parse_value(p.split("=", 1)[1]) for p in params[1:]}
    return [{key: parse_value(v), **fixed} for v in values.split(",")]


def run_shape(scenario: str, shape: str, args: argparse.Namespace) -> list[dict]:
    """Run (or resume) one sweep; its paired curves."""
    params = shape_params(shape, args.values, args.smooth_length)
    out = Path(args.out) / f"{Path(scenario).stem}-{shape}"
    argv = ["sweep", scenario, "--runs", str(args.runs), "--workers", str(args.workers),
            "--backend", "kinematic", "--resume", "--no-progress", "--out", str(out),
            "--plot", "err_signal,err_length,err_field"]
    for param in params:
        argv += ["--param", param]
    start = time.perf_counter()
    code = rmipp(argv)
    print(f"{scenario} {shape}: exit {code}, {time.perf_counter() - start:.0f} s wall",
          flush=True)
    if code != 0:
        raise SystemExit(code)
    key = params[0].split("=", 1)[0]
    points = [(float(p[key]), read_results(out / point_directory(p) / "results.jsonl"))
              for p in _points(params)]
    rows = paired_curves(points)
    return [{"configuration": Path(scenario).stem, "shape": shape, **r} for r in rows]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=100, help="seeds per point")
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--values", default=VALUES, help="comma-separated offsets")
    parser.add_argument("--scenario", default=CONFIGURATIONS,
                        help="scenario names or paths, comma-separated")
    parser.add_argument("--shapes", default="uniform,smooth")
    parser.add_argument("--smooth-length", type=float, default=None)
    parser.add_argument("--out", default="docs/experiments/attack-strength")
    args = parser.parse_args()
    all_rows = []
    for scenario in args.scenario.split(","):
        by_shape = {shape: run_shape(scenario, shape, args) for shape in args.shapes.split(",")}
        all_rows += [r for rows in by_shape.values() for r in rows]
        plot_curves(by_shape, Path(args.out) / f"curves-{Path(scenario).stem}.png",
                    "offset (uniform: attack.injection; smooth: attack.smooth_signal)")
    write_csv(Path(args.out) / "curves.csv", all_rows)
    print(f"curves in {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
