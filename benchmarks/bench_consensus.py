"""Cost of resilient consensus: 100 W-MSR rounds for a meeting (n = 7, d = 2) and at scale (n = 50).

Run with ``python -m pytest benchmarks/bench_consensus.py --benchmark-enable -p no:cacheprovider``.
"""

from __future__ import annotations

import numpy as np
import pytest

from rmipp.resilience.consensus import ByzantineAttacker, StubbornAttacker, run_consensus, wmsr_step

ROUNDS = 100


def _setup(n: int, F: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    initial = rng.normal(size=(n, 2))
    graphs = rng.random((ROUNDS, n, n)) < 0.7  # a fresh realised graph every round
    # the last robot hears nobody, so the normals never agree exactly (W-MSR otherwise reaches
    # bit-equal values in about 60 rounds here) and every run does the full 100 rounds
    graphs[:, :, -1] = False
    attackers = {0: StubbornAttacker(value=[5.0, -5.0])}
    if F > 1:
        attackers[1] = ByzantineAttacker(low=-10.0, high=10.0)
    return initial, graphs, attackers


@pytest.mark.parametrize(
    ("n", "F", "rule", "window", "check"),
    [
        (7, 2, "wmsr", 1, True),
        (7, 2, "wmsr", 1, False),
        (7, 2, "sw-msr", 3, True),
        (7, 2, "linear", 1, False),
        (50, 2, "wmsr", 1, False),
        (50, 2, "sw-msr", 3, False),
    ],
)
def test_run_100_rounds(benchmark, n, F, rule, window, check):
    initial, graphs, attackers = _setup(n, F)

    def run():
        return run_consensus(
            initial,
            graphs,
            F=F,
            rule=rule,
            window=window,
            attackers=attackers,
            tol=0.0,
            check_robustness=check,
            seed=1,
        )

    result = benchmark(run)
    assert result.rounds == ROUNDS
    benchmark.extra_info["rounds"] = result.rounds
    benchmark.extra_info["final_spread"] = float(result.spread[-1].max())


@pytest.mark.parametrize("n", [7, 50])
def test_wmsr_step(benchmark, n):
    rng = np.random.default_rng(0)
    values = rng.normal(size=(n, 2))
    adjacency = rng.random((n, n)) < 0.7
    out = benchmark(wmsr_step, values, adjacency, 2)
    assert out.shape == (n, 2)
