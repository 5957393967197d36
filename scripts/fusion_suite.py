"""The adversary suite over the paper's configurations, resumable (docs/fusion.md).

For every configuration, redundancy k (1 and F + 1 by default) and seed: one kinematic mission
with ``[fusion] method = "resilient"``, the paper's attackers (n_a = F) and ``[planning]
redundancy = k``; its fusion is then evaluated under every attack of the suite on the same
paths, meeting graphs and readings (:meth:`rmipp.sim.mission.fusion.TeamFusion.finish` of a
copy whose ``[fusion] attack`` is replaced): the attacks change what the attackers send, never
where anybody drives. One JSON line per mission goes to ``<out>/<config>-k<k>.jsonl``; missions
already there (or in the ``.jsonl.gz`` beside it) are skipped, so an interrupted run resumes
with the same command. The pseudo-attack ``"none"`` evaluates the same fusion with nobody
compromised (the attackers' clean readings; the counterfactual of ``finish(attacked=...)``).
``--compress`` folds the plain files into the ``.gz`` ones.

Usage::

    OPENBLAS_NUM_THREADS=1 nice -n 10 python scripts/fusion_suite.py --seeds 100 --workers 2
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
import gzip
import json
import logging
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ["paper_n4_f1", "paper_n5_f1", "paper_n6_f1", "paper_n6_f2", "paper_n7_f2"]
log = logging.getLogger("fusion_suite")


def _attacks() -> tuple[str, ...]:
    from rmipp.planning.fusion.attacks import ATTACKS

    return ATTACKS


def scenario(name: str, k: int):
    from rmipp.sim.mission.scenario import load_scenario, with_overrides

    return with_overrides(load_scenario(ROOT / "scenarios" / f"{name}.toml"),
                          {"motion.backend": "kinematic", "fusion.method": "resilient",
                           "planning.redundancy": k})


def summarise(out: dict[str, Any], honest: list[int], own: list[float]) -> dict[str, Any]:
    """One attack's numbers for the table (per honest robot and per run)."""
    record = out["record"]
    fused = [out["per_robot"][i]["rmse_fused"] for i in honest]
    screens = [record["robots"][i] for i in honest]
    not_pooled = [sorted(set(honest) - {i} - set(s["accepted"])) for i, s in
                  zip(honest, screens, strict=True)]
    return {
        "fused_rmse": fused,
        "fused_nlpd": [out["per_robot"][i]["nlpd_fused"] for i in honest],
        "naive_rmse": out["baselines"]["naive_rmse"],
        "centralised_rmse": out["baselines"]["centralised_rmse"],
        "pointwise_wmsr_rmse": out["baselines"]["pointwise_wmsr_rmse"],
        "honest_not_pooled": sum(len(x) for x in not_pooled),
        "honest_convicted": sum(len(set(s["convicted"]) & set(honest)) for s in screens),
        "worse_than_own": [f > 1.05 * o for f, o in zip(fused, own, strict=True)],
        "budget": [s["budget"] for s in screens],
        "clipped": [s["clipped"] for s in screens],
        "adversary": record.get("adversary"),
        "kb_per_meeting": record["total_bytes"] / max(1, len(record["meetings"])) / 1e3,
    }


def run_one(name: str, k: int, seed: int) -> dict[str, Any]:
    """The mission and every attack of the suite on it (module docstring)."""
    from rmipp.sim.mission import fusion as fusion_module
    from rmipp.sim.mission.loop import run_mission

    evaluations: dict[str, Any] = {}
    seconds: dict[str, float] = {}
    finish = fusion_module.TeamFusion.finish

    def finish_every_attack(self, robots, observer=None, t=0.0, attacked=None):
        for attack in _attacks():
            other = copy.copy(self)  # gains depend on positions only: caches are shared
            other.scenario = dataclasses.replace(
                self.scenario, fusion=dataclasses.replace(self.scenario.fusion, attack=attack))
            start = time.process_time()
            evaluations[attack] = finish(other, robots, None, t)
            seconds[attack] = time.process_time() - start
        # what fusion costs when nobody attacks: the same paths, the attackers' clean readings
        evaluations["none"] = finish(self, robots, None, t, attacked=[False] * len(robots))
        return evaluations["readings"]

    sc = scenario(name, k)
    fusion_module.TeamFusion.finish = finish_every_attack
    start = time.process_time()
    try:
        data = run_mission(sc, seed=seed).to_dict()
    finally:
        fusion_module.TeamFusion.finish = finish
    total = time.process_time() - start
    honest = [i for i, r in enumerate(data["robots"]) if not r["attacked"]]
    own = [data["robots"][i]["rmse"] for i in honest]
    return {
        "config": name, "redundancy": k, "seed": seed, "n": data["n"], "F": data["F"],
        "attackers": data["attackers"], "own_rmse": own,
        "information": data["fusion"]["information"],
        "stuck": sum(r["stuck"] for r in data["robots"]),
        "cpu_seconds": total, "fusion_cpu_seconds": seconds,
        "mission_cpu_seconds": total - sum(seconds.values()),
        "attacks": {a: summarise(out, honest, own) for a, out in evaluations.items()},
    }


def done(path: Path) -> set[int]:
    """Seeds already recorded in ``path`` (.jsonl) and its .gz sibling."""
    seeds = set()
    for p in (path, path.with_suffix(".jsonl.gz")):
        if not p.exists():
            continue
        opener = gzip.open if p.suffix == ".gz" else open
        with opener(p, "rt") as fh:
            for line in fh:
                try:
                    seeds.add(int(json.loads(line)["seed"]))
                except (json.JSONDecodeError, KeyError):
                    continue  # a line cut short by an interrupted writer
    return seeds


def compress(out: Path) -> None:
    """Append every plain .jsonl of ``out`` to its .jsonl.gz and remove it."""
    for plain in sorted(out.glob("*.jsonl")):
        with plain.open() as src, gzip.open(plain.with_suffix(".jsonl.gz"), "at") as dst:
            for line in src:
                if line.strip():
                    json.loads(line)  # only whole lines move
                    dst.write(line)
        plain.unlink()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("configs", nargs="*", default=CONFIGS)
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--first", type=int, default=0)
    parser.add_argument("--redundancy", default="1,F+1",
                        help="comma-separated k values; F+1 means F + 1 of the configuration")
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "fusion" / "suite")
    parser.add_argument("--compress", action="store_true")
    args = parser.parse_args()
    logging.basicConfig(level=logging.WARNING, format="%(asctime)s %(message)s")
    log.setLevel(logging.INFO)
    args.out.mkdir(parents=True, exist_ok=True)
    if args.compress:
        compress(args.out)
        return
    jobs = []
    for name in args.configs:
        F = scenario(name, 1).consensus.F
        for text in args.redundancy.split(","):
            k = F + 1 if text.strip() == "F+1" else int(text)
            path = args.out / f"{name}-k{k}.jsonl"
            have = done(path)
            jobs += [(name, k, seed, path) for seed in range(args.first, args.first + args.seeds)
                     if seed not in have]
    jobs.sort(key=lambda job: job[2])  # seed by seed: an interrupted run leaves even cells
    log.info("%d missions to run", len(jobs))
    start = time.perf_counter()
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        futures = {pool.submit(run_one, name, k, seed): path for name, k, seed, path in jobs}
        for count, future in enumerate(as_completed(futures), 1):
            row = future.result()
            with futures[future].open("a") as fh:
                fh.write(json.dumps(row) + "\n")
            log.info("%d/%d %s k=%d seed %d: %.1f s CPU", count, len(jobs), row["config"],
                     row["redundancy"], row["seed"], row["cpu_seconds"])
    log.info("wall time %.0f s", time.perf_counter() - start)


if __name__ == "__main__":
    main()
