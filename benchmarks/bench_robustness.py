"""Exact P_r (BDD) build and evaluation, and Monte Carlo throughput of the robustness checker.

* Every edge uncertain, n = 4..7 with (2, 2) and (3, 3). n = 7 with every edge uncertain is out
  of reach of an interactive build and is skipped ((3, 3) takes about two minutes and has about
  4.6 million nodes on these machines; (2, 2) is larger still). Target: n = 6, (2, 2) in under
  5 s (build + first evaluation).
* Realistic meetings: robots in a square (6 m for 6 robots) with distance-decaying links
  (``sim.commands.robustness.random_meeting``). Target: n = 7, (3, 3) in under 1 s when most
  links are exactly 0 or 1 (at most half of them uncertain); the denser seed is recorded only.
* Monte Carlo: 10^5 sampled graphs, n = 7, (3, 3), on one BLAS thread, in under 1 s; the
  speed-up over a per-graph Python loop (measured on 2,000 graphs and scaled) is recorded.

Figures go to ``extra_info`` and are printed. Run: ``.venv/bin/python -m pytest
benchmarks/bench_robustness.py --benchmark-enable -p no:cacheprovider -s``.
"""

from __future__ import annotations

import time

import numpy as np
import pytest
from threadpoolctl import threadpool_limits

from rmipp.resilience.diagram import RobustnessDiagram, edge_pattern
from rmipp.resilience.probability import probability_rs_robust
from rmipp.resilience.robustness import is_rs_robust
from rmipp.sim.commands.robustness import random_meeting

CASES = [(n, rs) for n in (4, 5, 6, 7) for rs in ((2, 2), (3, 3))]


def _report(benchmark, **info) -> None:
    benchmark.extra_info.update(info)
    print(" ".join(f"{k}={v}" for k, v in info.items()))


@pytest.mark.parametrize(("n", "rs"), CASES, ids=[f"n{n}-r{rs[0]}s{rs[1]}" for n, rs in CASES])
def test_exact_every_edge_uncertain(benchmark, n: int, rs: tuple[int, int]) -> None:
    if n == 7:
        pytest.skip("n = 7 with every edge uncertain: out of reach (minutes, millions of nodes)")
    r, s = rs
    rng = np.random.default_rng(n)
    P = rng.uniform(0.3, 0.95, size=(n, n))
    pattern = -np.ones((n, n), dtype=np.int8)
    t0 = time.perf_counter()
    diagram = benchmark.pedantic(RobustnessDiagram, args=(n, r, s, pattern), rounds=1, iterations=1)
    build = time.perf_counter() - t0
    t0 = time.perf_counter()
    value = diagram.probability(P)
    evaluate = time.perf_counter() - t0
    _report(
        benchmark,
        n=n,
        r=r,
        s=s,
        nodes=diagram.node_count,
        build_s=round(build, 3),
        eval_s=round(evaluate, 4),
        P_r=round(value, 6),
    )
    if (n, r, s) == (6, 2, 2):
        assert build + evaluate < 5.0


REALISTIC = [(n, rs, seed) for n in (4, 5, 6, 7) for rs in ((2, 2), (3, 3)) for seed in (3, 5)]
SIDE = 6.0  # metres: a compact meeting, where (3, 3)-robustness is within reach


@pytest.mark.parametrize(
    ("n", "rs", "seed"),
    REALISTIC,
    ids=[f"n{n}-r{rs[0]}s{rs[1]}-seed{sd}" for n, rs, sd in REALISTIC],
)
def test_exact_realistic_meeting(benchmark, n: int, rs: tuple[int, int], seed: int) -> None:
    r, s = rs
    P = random_meeting(n, seed, side=SIDE * np.sqrt(n / 6.0))
    pattern = edge_pattern(P)
    uncertain = int(np.count_nonzero(pattern == -1))

    def build_and_evaluate():
        diagram = RobustnessDiagram(n, r, s, pattern)  # uncached: a fresh build every round
        return diagram, diagram.probability(P)

    diagram, value = benchmark.pedantic(build_and_evaluate, rounds=3, iterations=1)
    _report(
        benchmark,
        n=n,
        r=r,
        s=s,
        seed=seed,
        uncertain=uncertain,
        nodes=diagram.node_count,
        mean_s=round(benchmark.stats.stats.mean, 4),
        P_r=round(value, 6),
    )
    if (n, r, s) == (7, 3, 3) and uncertain <= n * (n - 1) // 2:
        assert benchmark.stats.stats.mean < 1.0


def test_monte_carlo_n7_throughput(benchmark) -> None:
    n, r, s, samples = 7, 3, 3, 100_000
    rng = np.random.default_rng(0)
    P = rng.uniform(0.6, 1.0, size=(n, n))
    with threadpool_limits(limits=1):
        result = benchmark.pedantic(
            probability_rs_robust,
            args=(P, r, s),
            kwargs={"method": "monte_carlo", "samples": samples, "seed": 1},
            rounds=3,
            iterations=1,
        )
        graphs = np.random.default_rng(2).random((2000, n, n)) < P
        t0 = time.perf_counter()
        loop = [is_rs_robust(g, r, s) for g in graphs]
        per_graph = (time.perf_counter() - t0) / len(graphs)
        t0 = time.perf_counter()
        stacked = is_rs_robust(graphs, r, s)
        assert stacked.tolist() == loop
    mean = benchmark.stats.stats.mean
    _report(
        benchmark,
        samples=samples,
        mean_s=round(mean, 3),
        P_r=round(result.value, 5),
        stderr=round(result.stderr, 5),
        loop_s_scaled=round(per_graph * samples, 2),
        speedup=round(per_graph * samples / mean, 1),
    )
    assert mean < 1.0
