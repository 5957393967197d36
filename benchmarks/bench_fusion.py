"""What map fusion costs: against the mission, and the screening over n, F and readings.

* ``test_fusion_against_the_mission``: a kinematic mission of each paper configuration and of
  paper_n7_f2's world with n = 12, F = 3 (attackers 0, 4, 8), run with ``[fusion] method =
  "none"`` and ``"resilient"`` (the paper's attacker, and the costliest attack to craft,
  ``"subthreshold"``), same seed, offline caches warm; ``extra_info`` holds the CPU seconds of
  the mission without fusion, of the fusion's ``finish``, of the part of it the robots compute
  (``robots_cpu_s``: every honest robot's screening, proposal fit and hull; the rest is the
  record's baselines: naive pooling, the centralised GP and per-location W-MSR, each with its own
  fit, and the attack's crafting) and the ratios (with fusion) / (without), total and robots'
  part only. The target (issue 29): fusion adds at most one mission's time, ratio <= 2.
* ``test_screening_over_n_F_and_readings``: one robot's :func:`~rmipp.planning.fusion.screen`
  on a synthetic team (16 x 16 cells) for n in 4..16, F in 1..4 and 25..100 readings a robot:
  CPU seconds, GP factorisations, and the subsets the old guard would have tested,
  sum_{k <= F} C(n - 1, k), for comparison (the screening no longer depends on F).

Run: ``OPENBLAS_NUM_THREADS=1 python -m pytest benchmarks/bench_fusion.py --benchmark-enable
-p no:cacheprovider -s``
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
import pytest

from rmipp.planning.fusion import GainCache, Source, screen
from rmipp.planning.gp import Hyperparameters, se_kernel
from rmipp.sim.mission import fusion as fusion_module
from rmipp.sim.mission.loop import run_mission
from rmipp.sim.mission.scenario import load_scenario, with_overrides

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"
CONFIGS = ["paper_n4_f1", "paper_n5_f1", "paper_n6_f1", "paper_n6_f2", "paper_n7_f2", "n12_f3"]


def _scenario(name: str, **overrides):
    if name == "n12_f3":
        base = load_scenario(SCENARIOS / "paper_n7_f2.toml")
        overrides = {"team.n": 12, "team.goals": "right", "consensus.F": 3,
                     "attack.robots": [0, 4, 8], **overrides}
    else:
        base = load_scenario(SCENARIOS / f"{name}.toml")
    return with_overrides(base, {"motion.backend": "kinematic", **overrides})


def _cpu(fn):
    start = time.process_time()
    out = fn()
    return out, time.process_time() - start


@pytest.mark.parametrize("name", CONFIGS)
@pytest.mark.parametrize("attack", ["readings", "subthreshold"])
def test_fusion_against_the_mission(benchmark, name, attack):
    plain = _scenario(name)
    fused = _scenario(name, **{"fusion.method": "resilient", "fusion.attack": attack})
    # warm the offline caches (comm map, meeting plan) with another seed, so that neither timed
    # run resumes a saved first area (sim.mission.fork)
    run_mission(plain, seed=1)
    spent: list[float] = []
    robots: list[float] = []
    finish = fusion_module.TeamFusion.finish
    resilient = fusion_module.TeamFusion._resilient

    def timed_finish(self, *args, **kwargs):
        out, seconds = _cpu(lambda: finish(self, *args, **kwargs))
        spent.append(seconds)
        return out

    def timed_resilient(self, *args, **kwargs):
        out, seconds = _cpu(lambda: resilient(self, *args, **kwargs))
        robots.append(seconds)
        return out

    _, without = _cpu(lambda: run_mission(plain, seed=0))
    fusion_module.TeamFusion.finish = timed_finish
    fusion_module.TeamFusion._resilient = timed_resilient
    try:
        _, with_fusion = _cpu(lambda: benchmark.pedantic(
            lambda: run_mission(fused, seed=0), rounds=1, iterations=1))
    finally:
        fusion_module.TeamFusion.finish = finish
        fusion_module.TeamFusion._resilient = resilient
    ratio = with_fusion / without
    mine = sum(robots)
    own_ratio = (with_fusion - spent[-1] + mine) / without
    benchmark.extra_info.update({"mission_cpu_s": round(without, 3),
                                 "finish_cpu_s": round(spent[-1], 3),
                                 "robots_cpu_s": round(mine, 3),
                                 "with_fusion_cpu_s": round(with_fusion, 3),
                                 "ratio": round(ratio, 3), "robots_ratio": round(own_ratio, 3)})
    print(f"\n{name} {attack}: mission {without:.2f} s, finish {spent[-1]:.2f} s (robots "
          f"{mine:.2f} s), with fusion {with_fusion:.2f} s, ratio {ratio:.2f} (robots' part "
          f"only {own_ratio:.2f})")


def _team(n: int, per: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    hyper = Hyperparameters(1.0, 2.5, 0.1)
    g = np.arange(16) + 0.5
    xx, yy = np.meshgrid(g, g)
    cells = np.column_stack([xx.ravel(), yy.ravel()])
    truth = np.linalg.cholesky(se_kernel(cells, cells, 1.0, 2.5) + 1e-8 * np.eye(256)) @ \
        rng.standard_normal(256)
    sources = []
    for i in range(n):
        idx = rng.choice(256, per, replace=False)
        sources.append(Source(i, cells[idx], truth[idx] + 0.05 * rng.standard_normal(per)))
    pidx = rng.choice(256, 12, replace=False)
    pilot = Source("pilot", cells[pidx], truth[pidx])
    return cells, hyper, pilot, sources


@pytest.mark.parametrize("n", [4, 8, 12, 16])
@pytest.mark.parametrize("F", [1, 2, 3, 4])
@pytest.mark.parametrize("per", [25, 100])
def test_screening_over_n_F_and_readings(benchmark, n, F, per):
    if n < 2 * F + 1:
        pytest.skip("n < 2F + 1")
    cells, hyper, pilot, sources = _team(n, per)
    caches = []

    def once():
        cache = GainCache(cells, hyper)
        caches.append(cache)
        return screen(cache, [pilot, sources[0]], {s.key: s for s in sources[1:]}, F, 5.0,
                      conviction=10.0)

    benchmark.pedantic(once, rounds=3, iterations=1)
    subsets = sum(math.comb(n - 1, k) for k in range(1, F + 1))
    benchmark.extra_info.update({"factorisations": caches[-1].factorisations,
                                 "old_guard_subsets": subsets})
    print(f"\nn={n} F={F} readings={per}: {caches[-1].factorisations} factorisations "
          f"(the old guard: {subsets} subsets per pass)")
