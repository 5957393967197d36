"""Monte Carlo of map fusion over the paper's five configurations (docs/fusion.md).

For every configuration and seed, one mission (kinematic backend, ``[fusion] method =
"resilient"``) with the paper's attackers (n_a = F); its fusion is then also evaluated as if
nobody had attacked (n_a = 0: the attackers' clean readings) and as if one more robot had been
compromised (n_a = F + 1: the paper's injection added to its readings), on the same paths and
holdings (:meth:`rmipp.sim.mission.fusion.TeamFusion.finish` with ``attacked``). The own-map
column of those two rows is the mission's (robots honest in both). With ``--adversary`` the same
mission's fusion is also evaluated against the designed adversaries of
``scripts/fusion_adversary.py`` (one line per attack in ``<out>/adversary.jsonl``). CPU is scarce:
one mission instead of three (or five) per seed. One JSON line per evaluation is appended to
``<out>/<config>.jsonl`` (seeds already there are skipped, so the script can be resumed).

``--missions`` checks the counterfactual rows instead: n_a = 0 and n_a = F + 1 run as missions
of their own (``attack.robots`` set accordingly, ``attack.beyond_tolerance`` for F + 1), so their
paths and consensus follow from the new attackers; one line per mission in
``<out>/missions-<config>.jsonl``.

Usage::

    OMP_NUM_THREADS=1 python scripts/fusion_experiment.py --seeds 20 paper_n4_f1 paper_n5_f1
"""

from __future__ import annotations

import argparse
import json
import logging
import time
from pathlib import Path

from fusion_adversary import ATTACKS, attack_evaluation, attack_rows

from rmipp.sim.mission import fusion as fusion_module
from rmipp.sim.mission.loop import run_mission
from rmipp.sim.mission.scenario import load_scenario, with_overrides

ROOT = Path(__file__).resolve().parents[1]
log = logging.getLogger("fusion_experiment")


def variants(scenario):
    """(label, attackers) for n_a = F, 0 and F + 1."""
    paper = tuple(scenario.attack.robots)
    extra = next(i for i in range(scenario.team.n) if i not in paper)
    return [("n_a=F", paper), ("n_a=0", ()), ("n_a=F+1", tuple(sorted((*paper, extra))))]


def run_seed(scenario, seed, adversary=False):
    """The mission at n_a = F, and its fusion evaluated at n_a = 0 and F + 1 (module doc).

    Returns ``(rows, adversary_rows)``; the second is empty unless ``adversary``.
    """
    extra: dict[str, dict] = {}
    attacks: dict[str, dict] = {}
    labels = variants(scenario)
    finish = fusion_module.TeamFusion.finish

    def finish_and_counterfactuals(self, robots, observer=None, t=0.0, attacked=None):
        if attacked is None:
            for label, bad in labels[1:]:
                flags = [i in bad for i in range(len(robots))]
                extra[label] = finish(self, robots, None, t, attacked=flags)
            if adversary:
                for attack in ATTACKS:
                    attacks[attack] = attack_evaluation(finish, self, robots, t, attack)
        return finish(self, robots, observer, t, attacked)

    fusion_module.TeamFusion.finish = finish_and_counterfactuals
    start = time.perf_counter()
    try:
        result = run_mission(scenario, seed=seed)
    finally:
        fusion_module.TeamFusion.finish = finish
    seconds = time.perf_counter() - start
    data = result.to_dict()
    rows = []
    paper = set(labels[0][1])
    for label, bad in labels:
        if label == labels[0][0]:
            per_robot, base, rec = ([{k: r.get(k) for k in ("rmse_fused", "smse_fused",
                                                            "nlpd_fused")}
                                     if not r["attacked"] else None for r in data["robots"]],
                                    data["baselines"], data["fusion"])
        else:
            out = extra[label]
            per_robot, base, rec = out["per_robot"], out["baselines"], out["record"]
        honest = [i for i in range(scenario.team.n) if i not in bad]
        rows.append({
            "config": scenario.name, "variant": label, "seed": seed, "attackers": list(bad),
            "F": scenario.consensus.F, "n": scenario.team.n,
            "own_rmse": [data["robots"][i]["rmse"] for i in honest if i not in paper],
            "fused_rmse": [per_robot[i]["rmse_fused"] for i in honest],
            "fused_smse": [per_robot[i]["smse_fused"] for i in honest],
            "fused_nlpd": [per_robot[i]["nlpd_fused"] for i in honest],
            "baselines": base,
            "screening": rec["robots"],
            "bytes_per_meeting": [m["total_bytes"] for m in data["fusion"]["meetings"]],
            "seconds": seconds,
        })
    return rows, attack_rows(scenario, seed, data, attacks, seconds)


def run_missions(scenario, seed):
    """n_a = 0 and n_a = F + 1 as missions of their own (module doc): one row each."""
    rows = []
    for label, bad in variants(scenario)[1:]:
        overrides = {"attack.robots": list(bad)}
        if len(bad) > scenario.consensus.F:
            overrides["attack.beyond_tolerance"] = True
        start = time.perf_counter()
        data = run_mission(with_overrides(scenario, overrides), seed=seed).to_dict()
        honest = [i for i in range(scenario.team.n) if i not in bad]
        rows.append({
            "config": scenario.name, "variant": f"{label} mission", "seed": seed,
            "attackers": list(bad), "F": scenario.consensus.F, "n": scenario.team.n,
            "own_rmse": [data["robots"][i]["rmse"] for i in honest],
            "fused_rmse": [data["robots"][i]["rmse_fused"] for i in honest],
            "fused_smse": [data["robots"][i]["smse_fused"] for i in honest],
            "fused_nlpd": [data["robots"][i]["nlpd_fused"] for i in honest],
            "baselines": data["baselines"],
            "screening": data["fusion"]["robots"],
            "bytes_per_meeting": [m["total_bytes"] for m in data["fusion"]["meetings"]],
            "seconds": time.perf_counter() - start,
        })
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("configs", nargs="+")
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--first", type=int, default=0)
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "fusion" / "runs")
    parser.add_argument("--fusion", default="resilient")
    parser.add_argument("--adversary", action="store_true",
                        help="also evaluate the designed adversaries (adversary.jsonl)")
    parser.add_argument("--missions", action="store_true",
                        help="n_a = 0 and F + 1 as missions of their own (missions-*.jsonl)")
    args = parser.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s")
    args.out.mkdir(parents=True, exist_ok=True)
    for seed in range(args.first, args.first + args.seeds):
        for name in args.configs:
            base = load_scenario(ROOT / "scenarios" / f"{name}.toml")
            scenario = with_overrides(base, {"motion.backend": "kinematic",
                                             "fusion.method": args.fusion,
                                             "recording.enabled": False})
            target = args.out / (f"missions-{name}.jsonl" if args.missions else f"{name}.jsonl")
            done = set()
            if target.exists():
                done = {r["seed"] for r in map(json.loads, target.open())}
            if seed in done:
                continue
            if args.missions:
                rows, adversary_rows = run_missions(scenario, seed), []
            else:
                rows, adversary_rows = run_seed(scenario, seed, args.adversary)
            if adversary_rows:
                with (args.out / "adversary.jsonl").open("a") as fh:
                    fh.writelines(json.dumps(row) + "\n" for row in adversary_rows)
            with target.open("a") as fh:  # last: a seed counts as done when its rows are here
                fh.writelines(json.dumps(row) + "\n" for row in rows)
            for row in rows:
                log.info("%s %s seed %d: own %.3f fused %.3f central %.3f naive %.3f (%.0f s)",
                         name, row["variant"], seed, sum(row["own_rmse"]) / len(row["own_rmse"]),
                         max(row["fused_rmse"]), row["baselines"]["centralised_rmse"],
                         row["baselines"]["naive_rmse"], row["seconds"])


if __name__ == "__main__":
    main()
