"""The motion-noise figure of docs/navigation.md: errors against tracking and localisation error.

``python scripts/noise_figure.py SWEEP_DIR [SWEEP_DIR ...] --out PNG [--table MD]``

Each SWEEP_DIR is an ``rmipp sweep ... --param motion.noise_scale=...`` output (one directory a
level, ``results.jsonl`` of paired R/NR runs). For every level the figure puts the mean tracking
error (left column) and localisation error (right column) of the normal robots on the x axis and
err(s_k), err(l_k), err(y) of R and NR on the y axes, with 95 % t intervals over the runs; the
table lists, per level, the navigation outcome (runs with a stuck robot, parked robot-areas,
robot-robot contacts, robust meetings with the Wilson interval's lower end) and the paired gap
NR - R with its 95 % t interval.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np
from scipy import stats

ERRORS = ("err_signal", "err_length", "err_field")
LABELS = {"err_signal": "err(s_k)", "err_length": "err(l_k)", "err_field": "err(y)"}


def _t(values: list[float]) -> tuple[float, float]:
    """Mean and half-width of its 95 % t interval."""
    x = np.asarray(values, dtype=float)
    if len(x) < 2:
        return float(x.mean()), 0.0
    half = stats.t.ppf(0.975, len(x) - 1) * x.std(ddof=1) / math.sqrt(len(x))
    return float(x.mean()), float(half)


def _wilson_low(k: int, n: int, z: float = 1.96) -> float:
    if n == 0:
        return math.nan
    p = k / n
    d = 1 + z * z / n
    return (p + z * z / (2 * n)) / d - z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d


def _normal_mean(record: dict, key: str) -> float:
    values = [r[key] for r in record["robots"] if not r["attacked"]]
    return sum(values) / len(values)


def levels(root: Path) -> list[dict]:
    """Per noise level of one sweep: the figures of the table and the plot."""
    out = []
    for d in sorted(root.glob("motion.noise_scale=*"), key=lambda p: float(p.name.split("=")[1])):
        recs: dict[tuple[int, str], dict] = {}
        for line in (d / "results.jsonl").read_text().splitlines():
            entry = json.loads(line)
            seed, rule = entry["key"].split("/")
            recs[(int(seed), rule)] = entry["record"]
        seeds = sorted({s for s, rule in recs if (s, "wmsr") in recs and (s, "linear") in recs})
        runs = list(recs.values())
        held = [m for r in runs for m in r["meetings"] if m["subarea"] is not None]
        row = {
            "scale": float(d.name.split("=")[1]), "runs": len(runs),
            "stuck_runs": sum(any(x["stuck"] for x in r["robots"]) for r in runs),
            "stuck": sum(x["stuck"] for r in runs for x in r["robots"]),
            "parked": sum(x.get("parked", 0) for r in runs for x in r["robots"]),
            "contacts": sum(r.get("robot_contacts", 0) for r in runs),
            "robust": sum(m["robust"] for m in held), "meetings": len(held),
            "tracking": _t([_normal_mean(r, "tracking_error") for r in runs]),
            "localization": _t([_normal_mean(r, "localization_error") for r in runs]),
        }
        row["robust_low"] = _wilson_low(row["robust"], row["meetings"])
        for key in ERRORS:
            for rule in ("wmsr", "linear"):
                row[f"{key}/{rule}"] = _t([_normal_mean(recs[(s, rule)], key) for s in seeds])
            row[f"{key}/gap"] = _t([_normal_mean(recs[(s, "linear")], key)
                                    - _normal_mean(recs[(s, "wmsr")], key) for s in seeds])
        out.append(row)
    return out


def table(sweeps: dict[str, list[dict]]) -> str:
    head = ("| sweep | noise scale | runs | runs with a stuck robot | stuck robot-areas | parked | "
            "contacts | robust meetings (95 % low) | tracking (m) | localisation (m) | "
            + " | ".join(f"NR - R {LABELS[k]}" for k in ERRORS) + " |")
    lines = [head, "|" + "---|" * (10 + len(ERRORS))]
    for name, rows in sweeps.items():
        for r in rows:
            gaps = " | ".join(
                f"{r[f'{k}/gap'][0]:.3f} [{r[f'{k}/gap'][0] - r[f'{k}/gap'][1]:.3f}, "
                f"{r[f'{k}/gap'][0] + r[f'{k}/gap'][1]:.3f}]" for k in ERRORS)
            lines.append(
                f"| {name} | {r['scale']:g} | {r['runs']} | {r['stuck_runs']} | {r['stuck']} | "
                f"{r['parked']} | {r['contacts']} | {r['robust']}/{r['meetings']} "
                f"({r['robust_low']:.2f}) | {r['tracking'][0]:.3f} | {r['localization'][0]:.3f} | "
                f"{gaps} |")
    return "\n".join(lines) + "\n"


def plot(sweeps: dict[str, list[dict]], out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(ERRORS), 2, figsize=(10, 9), sharex="col", squeeze=False)
    styles = {"wmsr": ("R (W-MSR)", "-o"), "linear": ("NR (linear)", "--s")}
    for name, rows in sweeps.items():
        for col, xkey in enumerate(("tracking", "localization")):
            x = [r[xkey][0] for r in rows]
            for i, key in enumerate(ERRORS):
                ax = axes[i, col]
                for rule, (label, fmt) in styles.items():
                    y = [r[f"{key}/{rule}"][0] for r in rows]
                    e = [r[f"{key}/{rule}"][1] for r in rows]
                    ax.errorbar(x, y, yerr=e, fmt=fmt, capsize=3, ms=4,
                                label=f"{label}, {name}")
                ax.set_ylabel(LABELS[key])
                ax.grid(alpha=0.3)
            axes[-1, col].set_xlabel(f"mean {xkey} error (m), one point per noise scale")
    axes[0, 0].legend(fontsize=7)
    fig.suptitle("errors against tracking and localisation error (95 % t intervals)")
    fig.tight_layout()
    fig.savefig(out, dpi=110)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("sweeps", nargs="+", type=Path)
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--table", type=Path, default=None)
    args = parser.parse_args()
    sweeps = {p.name: levels(p) for p in args.sweeps}
    plot(sweeps, args.out)
    text = table(sweeps)
    if args.table is not None:
        args.table.write_text(text)
    print(text, end="")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
