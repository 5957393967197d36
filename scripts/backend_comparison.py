"""Physics against kinematic on the same seeds: ``python scripts/backend_comparison.py KIN PHYS``.

KIN and PHYS are ``rmipp reproduce`` (or ``montecarlo``) output directories of the same
configurations and seeds, one run with ``--backend kinematic``, one with ``--backend physics``
(one sub-directory per configuration with a ``results.jsonl``, or the compressed
``results.jsonl.gz`` of ``docs/reproduction/runs``). Writes ``backends.md``, ``backends.csv``
and the figure ``backends.png`` into ``--out`` (default PHYS): per configuration, rule and
metric the mean on each backend and the paired difference physics - kinematic with its 95 %
t-interval, then whether the paper's comparison NR - R has the same verdict on both and how far
physics moves it, seed by seed (:mod:`rmipp.sim.experiments.backends`).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from rmipp.sim.experiments.backends import compare_backends, conclusions, verdict
from rmipp.sim.experiments.figures import plot_backend_conclusions
from rmipp.sim.experiments.runner import read_results
from rmipp.sim.experiments.tables import RULE_LABELS, TABLE1_METRICS, markdown_table, write_csv
from rmipp.sim.files import atomic_write_text


def _lines(directory: Path) -> list[dict]:
    out: list[dict] = []
    for sub in sorted(p for p in directory.iterdir() if p.is_dir()):
        plain, packed = sub / "results.jsonl", sub / "results.jsonl.gz"
        out += read_results(plain if plain.exists() else packed)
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
        ["configuration", "metric", "NR - R, kinematic", "NR - R, physics", "same verdict",
         "physics - kinematic of NR - R (paired)", "seeds"],
        [[c.configuration, TABLE1_METRICS[c.metric],
          f"{c.kinematic.format()} ({verdict(c.kinematic)})",
          f"{c.physics.format()} ({verdict(c.physics)})", "yes" if c.same_verdict else "NO",
          f"{c.change.format()} ({verdict(c.change)})", str(c.change.n)]
         for c in verdicts])
    atomic_write_text(
        out / "backends.md",
        "# Physics against kinematic, same seeds\n\n"
        f"Kinematic runs from `{args.kinematic}`, physics runs from `{args.physics}`; mean [95 % "
        "t-interval] over the seeds both backends ran; the difference is paired by seed.\n\n"
        + table + "\n\n## Does the kinematic shortcut change the paper's comparison?\n\n"
        "Per configuration, the paired NR - R difference on each backend over the seeds both "
        "ran with both rules, its verdict (interval above zero, below it, or containing it), and "
        "the paired difference of the two effects, seed by seed: an interval containing zero "
        "means the motion model does not measurably move the effect.\n\n"
        + same + "\n")
    write_csv(out / "backends.csv", [
        {"configuration": r.configuration, "rule": r.rule, "metric": r.metric,
         "kinematic_mean": r.kinematic.mean, "physics_mean": r.physics.mean,
         "difference_mean": r.difference.mean, "difference_low": r.difference.low,
         "difference_high": r.difference.high, "pairs": r.difference.n} for r in rows])
    plot_backend_conclusions(verdicts, out / "backends.png")
    print(same)


if __name__ == "__main__":
    main()
