"""The table of the adversary suite (docs/fusion/suite.md) from scripts/fusion_suite.py's runs.

Per attack, configuration and redundancy k: the honest robots' RMSE on the free cells of their
own maps, naive fusion, resilient fusion (mean over the honest robots, then over runs) and the
centralised honest GP, each the mean over runs with a 95 % t-interval; the worst honest fused
RMSE over the centralised one (mean over runs with its interval, and the largest); the honest
peers left out of the pool (pairs per run) and convicted; the honest robots whose fused map is
worse than 1.05 x their own; the share of runs in which every honest robot is within 1.05 x its
own map (do no harm) and within 1.3 x the centralised GP. A second table gives the price of
redundancy: own-map RMSE and mutual information of the planned cells, k = F + 1 against k = 1,
paired by seed.
"""

from __future__ import annotations

import argparse
import gzip
import json
from collections import defaultdict
from pathlib import Path

import numpy as np
from scipy import stats

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ["paper_n4_f1", "paper_n5_f1", "paper_n6_f1", "paper_n6_f2", "paper_n7_f2"]
ATTACKS = ["none", "readings", "subthreshold", "sleeper", "frame", "equivocate", "smooth",
           "exclusive"]


def read(out: Path) -> dict[tuple[str, int], dict[int, dict]]:
    """Rows by (configuration, k) and seed, from the .jsonl and .jsonl.gz files of ``out``."""
    rows: dict[tuple[str, int], dict[int, dict]] = defaultdict(dict)
    for path in sorted(out.glob("*.jsonl*")):
        opener = gzip.open if path.suffix == ".gz" else open
        with opener(path, "rt") as fh:
            for line in fh:
                try:
                    row = json.loads(line)
                except json.JSONDecodeError:
                    continue
                rows[(row["config"], row["redundancy"])][row["seed"]] = row
    return rows


def ci(values) -> tuple[float, float]:
    v = np.asarray(values, dtype=float)
    if v.size < 2:
        return (float(v.mean()) if v.size else float("nan")), float("nan")
    return float(v.mean()), float(stats.t.ppf(0.975, v.size - 1) * v.std(ddof=1)
                                  / np.sqrt(v.size))


def fmt(pair, digits: int = 3) -> str:
    m, h = pair
    return f"{m:.{digits}f} ± {h:.{digits}f}" if np.isfinite(h) else f"{m:.{digits}f}"


def suite_rows(rows: dict[int, dict], attack: str) -> dict[str, str]:
    """One line of the table: an attack on one configuration and redundancy."""
    own = [np.mean(r["own_rmse"]) for r in rows.values()]
    got = [r["attacks"][attack] for r in rows.values()]
    fused = [np.mean(a["fused_rmse"]) for a in got]
    ratio = [max(a["fused_rmse"]) / a["centralised_rmse"] for a in got]
    harm = [max(f / o for f, o in zip(a["fused_rmse"], a.get("own_rmse", r["own_rmse"]),
                                      strict=True))
            for a, r in zip(got, rows.values(), strict=True)]
    honest = sum(len(a["fused_rmse"]) for a in got)
    return {
        "runs": str(len(got)),
        "own": fmt(ci(own)),
        "naive": fmt(ci([a["naive_rmse"] for a in got])),
        "resilient": fmt(ci(fused)),
        "centralised": fmt(ci([a["centralised_rmse"] for a in got])),
        "worst/centralised": f"{fmt(ci(ratio), 2)} (max {max(ratio):.2f})",
        "worst fused/own": f"{max(harm):.3f}",
        "honest not pooled": str(sum(a["honest_not_pooled"] for a in got)),
        "honest convicted": str(sum(a["honest_convicted"] for a in got)),
        "honest worse than 1.05 own": f"{sum(sum(a['worse_than_own']) for a in got)}/{honest}",
        "runs no harm": f"{100 * np.mean([h <= 1.05 for h in harm]):.0f} %",
        "runs within 1.3 central": f"{100 * np.mean([q <= 1.3 for q in ratio]):.0f} %",
    }


def price_rows(rows, configs) -> list[str]:
    """k = F + 1 against k = 1, paired by seed: own-map RMSE, information, centralised RMSE."""
    lines = ["| configuration | k | paired runs | own-map RMSE, k=1 | change with k=F+1 | "
             "information (nats), k=1 | change with k=F+1 | centralised RMSE, k=1 | "
             "change with k=F+1 |", "|" + "---|" * 9]
    for name in configs:
        ks = sorted(k for c, k in rows if c == name)
        if len(ks) < 2:
            continue
        one, more = rows[(name, 1)], rows[(name, ks[-1])]
        seeds = sorted(set(one) & set(more))
        if not seeds:
            continue
        own1 = [np.mean(one[s]["own_rmse"]) for s in seeds]
        ownk = [np.mean(more[s]["own_rmse"]) for s in seeds]
        mi1 = [one[s]["information"] for s in seeds]
        mik = [more[s]["information"] for s in seeds]
        c1 = [one[s]["attacks"]["readings"]["centralised_rmse"] for s in seeds]
        ck = [more[s]["attacks"]["readings"]["centralised_rmse"] for s in seeds]
        lines.append(
            f"| {name} | {ks[-1]} | {len(seeds)} | {fmt(ci(own1))} | "
            f"{fmt(ci(np.subtract(ownk, own1)))} | {fmt(ci(mi1), 1)} | "
            f"{fmt(ci(np.subtract(mik, mi1)), 1)} | {fmt(ci(c1))} | "
            f"{fmt(ci(np.subtract(ck, c1)))} |")
    return lines


def summary_rows(rows) -> list[str]:
    """Per attack and redundancy, over the five configurations: the worst fused / own ratio of
    any honest robot, the runs with no harm, and worst / centralised (range of the per-config
    means, and the largest of any run)."""
    lines = ["| attack | redundancy | runs | largest fused/own | runs no harm | "
             "worst/centralised, means per configuration | largest | runs within 1.3 |",
             "|" + "---|" * 8]
    for attack in ATTACKS:
        for label in ("1", "F+1"):
            harm, ratio, means = [], [], []
            for (_name, k), cell in sorted(rows.items()):
                if (k == 1) != (label == "1"):
                    continue
                got = [r for r in cell.values() if attack in r["attacks"]]
                if not got:
                    continue
                q = [max(r["attacks"][attack]["fused_rmse"])
                     / r["attacks"][attack]["centralised_rmse"] for r in got]
                harm += [max(f / o for f, o in zip(r["attacks"][attack]["fused_rmse"],
                                                   r["own_rmse"], strict=True)) for r in got]
                ratio += q
                means.append(float(np.mean(q)))
            if not harm:
                continue
            lines.append(
                f"| {attack} | {label} | {len(harm)} | {max(harm):.3f} | "
                f"{100 * np.mean(np.array(harm) <= 1.05):.1f} % | "
                f"{min(means):.2f}-{max(means):.2f} | {max(ratio):.2f} | "
                f"{100 * np.mean(np.array(ratio) <= 1.3):.0f} % |")
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "fusion" / "suite")
    parser.add_argument("--table", type=Path, default=None,
                        help="write the markdown here (default: print it)")
    args = parser.parse_args()
    rows = read(args.out)
    cols = None
    lines = []
    for attack in ATTACKS:
        for name in CONFIGS:
            for k in sorted(k for c, k in rows if c == name):
                have = {s: r for s, r in rows[(name, k)].items() if attack in r["attacks"]}
                if not have:
                    continue
                cells = suite_rows(have, attack)
                if cols is None:
                    cols = list(cells)
                    lines += ["| attack | configuration | k | " + " | ".join(cols) + " |",
                              "|" + "---|" * (len(cols) + 3)]
                lines.append(f"| {attack} | {name} | {k} | "
                             + " | ".join(cells[c] for c in cols) + " |")
    text = "\n".join([*summary_rows(rows), "", *lines, "", *price_rows(rows, CONFIGS)]) + "\n"
    if args.table is None:
        print(text)
    else:
        args.table.write_text(text)


if __name__ == "__main__":
    main()
