"""Physics against kinematic on the same seeds: ``python scripts/backend_comparison.py KIN PHYS``.

KIN and PHYS are ``rmipp reproduce`` (or ``montecarlo``) output directories of the same
configurations and seeds, one run with ``--backend kinematic``, one with ``--backend physics``
(one sub-directory with a ``results.jsonl`` per configuration). Writes ``backends.md`` and
``backends.csv`` into ``--out`` (default PHYS): per configuration, rule and metric the mean on
each backend and the paired difference physics - kinematic with its 95 % t-interval, then
whether the paper's comparison NR - R has the same verdict on both
(:mod:`rmipp.sim.experiments.backends`).
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

from rmipp.sim.experiments.backends import compare_backends, conclusions, verdict
from rmipp.sim.experiments.runner import read_results
from rmipp.sim.experiments.tables import RULE_LABELS, TABLE1_METRICS, markdown_table


def _lines(directory: Path) -> list[dict]:
    out: list[dict] = []
    for path in sorted(directory.glob("*/results.jsonl")):
        out += read_results(path)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("kinematic", type=Path)
    parser.add_argument("physics", type=Path)
    parser.add_argument("--out", type=Path)
    args = parser.parse_args()
    out = args.out or args.physics
    kin, phy = _lines(args.kinematic), _lines(args.physics)
    rows = compare_backends(kin, phy)
    label = {**TABLE1_METRICS, "rmse": "RMSE(y)", "tracking_error": "tracking error (m)",
             "localization_error": "localisation error (m)", "rounds": "rounds"}
    table = markdown_table(
        ["configuration", "rule", "metric", "kinematic", "physics", "physics - kinematic (paired)",
         "pairs"],
        [[r.configuration, RULE_LABELS.get(r.rule, r.rule), label.get(r.metric, r.metric),
          r.kinematic.format(), r.physics.format(), r.difference.format(),
          str(r.difference.n)] for r in rows])
    verdicts = conclusions(kin, phy)
    same = markdown_table(
        ["configuration", "metric", "NR - R, kinematic", "NR - R, physics", "same verdict"],
        [[c.configuration, TABLE1_METRICS[c.metric],
          f"{c.kinematic.format()} ({verdict(c.kinematic)})",
          f"{c.physics.format()} ({verdict(c.physics)})", "yes" if c.same_verdict else "NO"]
         for c in verdicts])
    out.mkdir(parents=True, exist_ok=True)
    (out / "backends.md").write_text(
        "# Physics against kinematic, same seeds\n\n"
        f"Kinematic runs from `{args.kinematic}`, physics runs from `{args.physics}`; mean [95 % "
        "t-interval] over the seeds both backends ran; the difference is paired by seed.\n\n"
        + table + "\n\n## Does the kinematic shortcut change the paper's comparison?\n\n"
        + same + "\n")
    with (out / "backends.csv").open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["configuration", "rule", "metric", "kinematic_mean", "physics_mean",
                    "difference_mean", "difference_low", "difference_high", "pairs"])
        for r in rows:
            w.writerow([r.configuration, r.rule, r.metric, r.kinematic.mean, r.physics.mean,
                        r.difference.mean, r.difference.low, r.difference.high, r.difference.n])
    print(same)


if __name__ == "__main__":
    main()
