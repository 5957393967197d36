"""Build docs/fusion/table.md and docs/fusion/rmse.png from the runs of fusion_experiment.py.

Per configuration and attacker count: RMSE on the free cells of the honest robots' own maps,
naive fusion, per-location W-MSR, resilient fusion (mean and worst honest robot) and the
centralised honest GP, each as the mean over runs with a 95 % t-interval; the ratio of the worst
honest robot's fused RMSE to the centralised one; the share of runs in which every honest robot
is within 20 % of it; bytes per meeting.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from scipy import stats

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ["paper_n4_f1", "paper_n5_f1", "paper_n6_f1", "paper_n6_f2", "paper_n7_f2"]
VARIANTS = ["n_a=F", "n_a=0", "n_a=F+1"]
#: The n_a = 0 and F + 1 rows run as missions of their own (fusion_experiment.py --missions).
MISSION_VARIANTS = ["n_a=0 mission", "n_a=F+1 mission"]


def read_jsonl(path: Path) -> list[dict]:
    """The rows of ``path``; a line cut short by an interrupted writer is skipped."""
    rows = []
    for line in path.open():
        try:
            rows.append(json.loads(line))
        except json.JSONDecodeError:
            continue
    return rows


def ci(values) -> tuple[float, float]:
    v = np.asarray(values, dtype=float)
    if v.size < 2:
        return float(v.mean()) if v.size else float("nan"), float("nan")
    half = stats.t.ppf(0.975, v.size - 1) * v.std(ddof=1) / np.sqrt(v.size)
    return float(v.mean()), float(half)


def fmt(pair) -> str:
    m, h = pair
    return f"{m:.3f} ± {h:.3f}" if np.isfinite(h) else f"{m:.3f}"


def columns(rows):
    own = [np.mean(r["own_rmse"]) for r in rows]
    naive = [r["baselines"]["naive_rmse"] for r in rows]
    point = [r["baselines"]["pointwise_wmsr_rmse"] for r in rows]
    fused = [np.mean(r["fused_rmse"]) for r in rows]
    worst = [np.max(r["fused_rmse"]) for r in rows]
    central = [r["baselines"]["centralised_rmse"] for r in rows]
    ratio = [w / c for w, c in zip(worst, central, strict=True)]
    within = float(np.mean([x <= 1.2 for x in ratio]))
    kbytes = [np.mean(r["bytes_per_meeting"]) / 1024 for r in rows]
    return dict(own=own, naive=naive, point=point, fused=fused, worst=worst, central=central,
                ratio=ratio, within=within, kbytes=kbytes)


def paired_missions(rows) -> list[str]:
    """Per configuration and n_a: the counterfactual rows against the missions, same seeds."""
    out = ["| configuration | attackers | seeds | worst / centralised, counterfactual | "
           "same, mission | worst fused RMSE, mission - counterfactual |", "|" + "---|" * 6]
    for variant in VARIANTS[1:]:
        for name in CONFIGS:
            cf = {r["seed"]: r for r in rows.get((name, variant), [])}
            ms = {r["seed"]: r for r in rows.get((name, f"{variant} mission"), [])}
            seeds = sorted(set(cf) & set(ms))
            if not seeds:
                continue
            ratio = [ci([np.max(d[s]["fused_rmse"]) / d[s]["baselines"]["centralised_rmse"]
                         for s in seeds]) for d in (cf, ms)]
            diff = ci([np.max(ms[s]["fused_rmse"]) - np.max(cf[s]["fused_rmse"]) for s in seeds])
            out.append(f"| {name} | {variant} | {len(seeds)} | {fmt(ratio[0])} | "
                       f"{fmt(ratio[1])} | {fmt(diff)} |")
    return out


def adversary_table(path: Path) -> list[str]:
    """The designed adversary per configuration and attack, over runs."""
    out = ["| configuration | attack | runs | scale c (median) | RMS shift of the honest fused "
           "maps | max shift / bound (largest) | accepted by every honest robot | worst honest "
           "fused RMSE | same, paper attacker | centralised | worst / centralised | runs "
           "within 20 % |", "|" + "---|" * 12]
    if not path.exists():
        return out
    groups: dict[tuple[str, str], list[dict]] = {}
    for r in read_jsonl(path):
        groups.setdefault((r["config"], r["attack"]), []).append(r)
    for name in CONFIGS:
        for attack in ("subthreshold", "sleeper"):
            rs = {r["seed"]: r for r in groups.get((name, attack), [])}.values()
            if not rs:
                continue
            honest_accepts = []
            for r in rs:
                bad = [i for i, x in enumerate(r["screening"]) if x is None]
                honest_accepts.append(all(set(bad) <= set(x["accepted"])
                                          for x in r["screening"] if x))
            worst = [max(r["fused_rmse"]) for r in rs]
            central = [r["centralised_rmse"] for r in rs]
            ratio = [w / c for w, c in zip(worst, central, strict=True)]
            out.append(
                f"| {name} | {attack} | {len(rs)} | "
                f"{np.median([r['adversary']['scale'] for r in rs]):.2f} | "
                f"{fmt(ci([r['adversary']['shift_rms'] for r in rs]))} | "
                f"{max(r['adversary']['bound_ratio_max'] for r in rs):.2f} | "
                f"{100 * np.mean(honest_accepts):.0f} % | {fmt(ci(worst))} | "
                f"{fmt(ci([max(r['paper_fused_rmse']) for r in rs]))} | {fmt(ci(central))} | "
                f"{fmt(ci(ratio))} | {100 * np.mean([x <= 1.2 for x in ratio]):.0f} % |")
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=Path, default=ROOT / "docs" / "fusion" / "runs")
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "fusion")
    args = parser.parse_args()
    rows = {}
    for name in CONFIGS:
        for path in (args.runs / f"{name}.jsonl", args.runs / f"missions-{name}.jsonl"):
            if path.exists():
                for r in read_jsonl(path):
                    rows.setdefault((name, r["variant"]), []).append(r)
    lines = ["| configuration | attackers | runs | own map | naive fusion | per-location W-MSR | "
             "resilient fusion (mean) | resilient (worst honest) | centralised honest GP | "
             "worst / centralised | runs all within 20 % | kB per meeting |",
             "|" + "---|" * 12]
    for variant in VARIANTS + MISSION_VARIANTS:
        for name in CONFIGS:
            rs = rows.get((name, variant))
            if not rs:
                continue
            c = columns(rs)
            lines.append(
                f"| {name} | {variant} ({len(rs[0]['attackers'])}) | {len(rs)} | "
                f"{fmt(ci(c['own']))} | {fmt(ci(c['naive']))} | {fmt(ci(c['point']))} | "
                f"{fmt(ci(c['fused']))} | {fmt(ci(c['worst']))} | {fmt(ci(c['central']))} | "
                f"{fmt(ci(c['ratio']))} | {100 * c['within']:.0f} % | "
                f"{np.mean(c['kbytes']):.1f} |")
    print("\n".join(lines))

    paired = paired_missions(rows)
    adversary = adversary_table(args.runs / "adversary.jsonl")
    (args.out / "table.md").write_text(
        "RMSE of the honest robots' maps on the free cells (mean over runs ± 95 % t-interval; "
        "kinematic backend; generated by scripts/fusion_table.py from docs/fusion/runs/). "
        "Rows 'mission': n_a = 0 and F + 1 as missions of their own instead of counterfactual "
        "evaluations of the n_a = F mission.\n\n" + "\n".join(lines) + "\n\n"
        + "Counterfactual against mission, same seeds (worst honest fused RMSE / centralised; "
        "paired difference mission - counterfactual of the worst honest fused RMSE):\n\n"
        + "\n".join(paired) + "\n\n"
        + "The designed adversary (scripts/fusion_experiment.py --adversary; n_a = F, on the "
        "same missions as the rows n_a=F):\n\n" + "\n".join(adversary) + "\n")
    print("\n".join(paired + adversary))

    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2), sharey=True)
    labels = [("own", "own map"), ("naive", "naive fusion"), ("point", "per-location W-MSR"),
              ("worst", "resilient (worst honest)"), ("central", "centralised honest GP")]
    for ax, variant in zip(axes, VARIANTS, strict=True):
        names = [n for n in CONFIGS if (n, variant) in rows]
        x = np.arange(len(names))
        for k, (key, label) in enumerate(labels):
            pairs = [ci(columns(rows[(n, variant)])[key]) for n in names]
            ax.bar(x + (k - 2) * 0.16, [p[0] for p in pairs], 0.16,
                   yerr=[0 if not np.isfinite(p[1]) else p[1] for p in pairs], capsize=2,
                   label=label)
        ax.set_xticks(x, [n.replace("paper_", "") for n in names], rotation=20)
        ax.set_title(f"{variant}")
        ax.grid(axis="y", alpha=0.3)
        ax.set_ylim(bottom=0)
    axes[0].set_ylabel("RMSE on free cells")
    handles, names = axes[0].get_legend_handles_labels()
    fig.legend(handles, names, loc="lower center", ncol=5, fontsize=9)
    fig.suptitle("Honest robots' map error: own, naive, per-location W-MSR, resilient fusion, "
                 "centralised honest GP")
    fig.tight_layout(rect=(0, 0.07, 1, 1))
    fig.savefig(args.out / "rmse.png", dpi=110)


if __name__ == "__main__":
    main()
