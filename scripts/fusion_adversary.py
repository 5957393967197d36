"""The attacker designed against resilient fusion, measured (docs/fusion.md).

For every configuration and seed, one mission (kinematic, n_a = F, ``[fusion] method =
"resilient"``); its fusion is then evaluated with the attackers sending, instead of their
injected readings, the truth plus the largest offset no honest robot's screening removes
(``attack = "subthreshold"``), and the same offset only in the last area's readings
(``"sleeper"``), on the same paths and holdings. One JSON line per evaluation goes to
``<out>/adversary.jsonl``.
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
import json
import logging
import time
from pathlib import Path

from rmipp.sim.mission import fusion as fusion_module
from rmipp.sim.mission.loop import run_mission
from rmipp.sim.mission.scenario import load_scenario, with_overrides

ROOT = Path(__file__).resolve().parents[1]
log = logging.getLogger("fusion_adversary")
ATTACKS = ("subthreshold", "sleeper")


def attack_evaluation(finish, fusion, robots, t, attack):
    """``finish`` of a copy of ``fusion`` whose attackers send ``attack`` instead."""
    other = copy.copy(fusion)
    other._caches = {}
    other.scenario = dataclasses.replace(
        fusion.scenario, fusion=dataclasses.replace(fusion.scenario.fusion, attack=attack))
    return finish(other, robots, None, t)


def attack_rows(scenario, seed, data, extra, seconds):
    """One JSON row per attack evaluated on the mission ``data`` (its ``to_dict()``)."""
    rows = []
    for attack, out in extra.items():
        honest = [i for i, r in enumerate(data["robots"]) if not r["attacked"]]
        rows.append({
            "config": scenario.name, "seed": seed, "attack": attack,
            "adversary": out["record"]["adversary"],
            "fused_rmse": [out["per_robot"][i]["rmse_fused"] for i in honest],
            "paper_fused_rmse": [data["robots"][i]["rmse_fused"] for i in honest],
            "centralised_rmse": out["baselines"]["centralised_rmse"],
            "naive_rmse": out["baselines"]["naive_rmse"],
            "screening": out["record"]["robots"],
            "seconds": seconds,
        })
    return rows


def run_seed(scenario, seed):
    extra = {}
    finish = fusion_module.TeamFusion.finish

    def finish_and_attacks(self, robots, observer=None, t=0.0, attacked=None):
        for attack in ATTACKS:
            extra[attack] = attack_evaluation(finish, self, robots, t, attack)
        return finish(self, robots, observer, t, attacked)

    fusion_module.TeamFusion.finish = finish_and_attacks
    start = time.perf_counter()
    try:
        result = run_mission(scenario, seed=seed)
    finally:
        fusion_module.TeamFusion.finish = finish
    return attack_rows(scenario, seed, result.to_dict(), extra, time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("configs", nargs="+")
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--first", type=int, default=100)
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "fusion" / "runs")
    args = parser.parse_args()
    logging.basicConfig(level=logging.WARNING)
    log.setLevel(logging.INFO)
    args.out.mkdir(parents=True, exist_ok=True)
    for seed in range(args.first, args.first + args.seeds):
        for name in args.configs:
            scenario = with_overrides(load_scenario(ROOT / "scenarios" / f"{name}.toml"),
                                      {"motion.backend": "kinematic",
                                       "fusion.method": "resilient"})
            for row in run_seed(scenario, seed):
                with (args.out / "adversary.jsonl").open("a") as fh:
                    fh.write(json.dumps(row) + "\n")
                a = row["adversary"]
                log.info("%s seed %d %s: shape %s c=%.3f shift %.3f bound ratio %.2f "
                         "fused %.3f vs central %.3f", name, seed, row["attack"], a["shape"],
                         a["scale"], a["shift_rms"], a["bound_ratio_max"],
                         max(row["fused_rmse"]), row["centralised_rmse"])


if __name__ == "__main__":
    main()
