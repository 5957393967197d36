"""The frame attack against the fusion of commit 0293f36 (before the suite), as measured in
docs/fusion.md: run it in a checkout of that commit, e.g.

    git worktree add /tmp/rmipp-0293f36 0293f36
    cd /tmp/rmipp-0293f36 && python /path/to/scripts/fusion_frame_main.py paper_n6_f2 10

For every seed, one kinematic mission with ``[fusion] method = "resilient"`` and the paper's
attackers; its fusion is evaluated again with attacker k sending, instead of its readings, only
readings fabricated at honest robot h_k's positions (h_k the k-th honest robot), valued
``mu_{H-h} - 0.8 (y_h - mu_{H-h})`` with mu_{H-h} the GP of the pilot and every other honest
robot's readings under the screening hyperparameters. Prints one line per seed and the totals:
runs with an honest robot removed, wrongful removals, mean resilient and naive RMSE, honest
robots whose fused map is worse than their own.
"""

from __future__ import annotations

import copy
import json
import sys
from pathlib import Path

import numpy as np

from rmipp.planning.fusion import Source
from rmipp.planning.gp import condition
from rmipp.sim.mission import fusion as fusion_module
from rmipp.sim.mission.loop import run_mission
from rmipp.sim.mission.scenario import load_scenario, with_overrides


def framed(state, robots):
    """A copy of the 0293f36 fusion state whose attackers send the frame."""
    other = copy.copy(state)
    other._caches = {}
    n = len(robots)
    bad = [i for i in range(n) if state.attacked[i]]
    honest = [i for i in range(n) if not state.attacked[i]]
    cache = state.cache(robots[honest[0]].hyper)
    blocks = dict(state.blocks)
    for k, a in enumerate(bad):
        h = honest[k % len(honest)]
        rest = [Source("pilot", *state.pilot)] + [
            Source(b, *state.blocks[b]) for b in sorted(state.blocks)
            if b[0] in honest and b[0] != h]
        post = condition(np.concatenate([s.x for s in rest]), np.concatenate([s.y for s in rest]),
                         cache.hyper)
        for b in sorted(state.blocks):
            if b[0] != a:
                continue
            mine = state.blocks.get((h, b[1]))
            if mine is None:
                blocks[b] = (state.blocks[b][0][:0], state.blocks[b][1][:0])
                continue
            x_h, y_h = mine
            mu = post.predict(x_h, return_var=False)
            blocks[b] = (x_h, mu - 0.8 * (y_h - mu))
    other.blocks = blocks
    return other


def main() -> None:
    name, seeds = sys.argv[1], int(sys.argv[2])
    finish = fusion_module.TeamFusion.finish
    rows = []
    for seed in range(seeds):
        got = {}

        def patched(self, robots, observer=None, t=0.0, attacked=None, got=got):
            got["frame"] = framed(self, robots)._evaluate(robots, None, t)
            return finish(self, robots, observer, t, attacked)

        fusion_module.TeamFusion.finish = patched
        sc = with_overrides(load_scenario(Path("scenarios") / f"{name}.toml"),
                            {"motion.backend": "kinematic", "fusion.method": "resilient"})
        try:
            data = run_mission(sc, seed=seed).to_dict()
        finally:
            fusion_module.TeamFusion.finish = finish
        out = got["frame"]
        honest = [i for i, r in enumerate(data["robots"]) if not r["attacked"]]
        wrong = sum(len([k for k in out["record"]["robots"][i]["removed"] if k in honest])
                    for i in honest)
        fused = [out["per_robot"][i]["rmse_fused"] for i in honest]
        own = [data["robots"][i]["rmse"] for i in honest]
        row = {"seed": seed, "wrong": wrong, "fused": float(np.mean(fused)),
               "naive": out["baselines"]["naive_rmse"],
               "worse": int(sum(f > o for f, o in zip(fused, own, strict=True))),
               "honest": len(honest)}
        print(json.dumps(row), flush=True)
        rows.append(row)
    fused, naive = np.mean([r["fused"] for r in rows]), np.mean([r["naive"] for r in rows])
    print(f"runs with a wrongful removal {sum(r['wrong'] > 0 for r in rows)} of {len(rows)}, "
          f"removals {sum(r['wrong'] for r in rows)}; resilient {fused:.3f}, naive {naive:.3f}; "
          f"worse than own {sum(r['worse'] for r in rows)} of {sum(r['honest'] for r in rows)}")


if __name__ == "__main__":
    main()
