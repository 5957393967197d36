"""Scaling targets of the meeting plan and of the robustness checks (new against old, one run).

* ``rmipp robustness --random 20 --r 5 --s 5`` under 60 s (before: more than 300 s; the
  violating pair scanned all 3^20 / 2 subset pairs).
* Monte Carlo checks of n = 12 graphs: the in-degree conditions settle most sampled graphs
  before the enumeration; ratio against the enumeration alone.
* Subset values of n = 16 and 20 node graphs: split tables against the matrix product (the hot
  path of the 12-20 robot plans; ratio of one run).
* Certificates against the exact check at n = 20, r = s = 5 (the 20-robot, F = 4 plan): graphs
  of one round of a meeting-like link matrix (most fail; a verified violating pair settles them)
  and unions of two rounds (most robust; the small-set search proves them), against the
  enumeration alone; same verdicts, CPU ratio.
* The paper_n7_f2 meeting plan, ``search="adaptive"`` against ``"exhaustive"`` (target: at least
  5x less CPU time, the same sb*).
* Adaptive plans for 12 robots, F = 3 (target under 2 minutes) and 20 robots, F = 4 (under 10
  minutes; 5 subareas per area, since few blocks of a tenth of an area hold 20 free cells), in
  the paper_n7_f2 world. These two are ``slow``.

Figures are CPU seconds of this process (``time.process_time``) next to wall seconds: the
machine is shared, and the wall time of a busy machine says little. Run:
``.venv/bin/python -m pytest benchmarks/bench_scale.py --benchmark-enable -p no:cacheprovider
-s -m 'slow or not slow'``.
"""

from __future__ import annotations

import argparse
import functools
import io
import time
from contextlib import redirect_stdout

import numpy as np
import pytest

from rmipp.planning.meetings import select_meetings
from rmipp.resilience import robustness
from rmipp.resilience.robustness import _robust_from_values, is_rs_robust, subset_values
from rmipp.sim.commands import robustness as robustness_command
from rmipp.sim.mission.scenario import load_scenario
from rmipp.sim.mission.setup import radio_model
from rmipp.sim.physics.comms import CommunicationMap
from rmipp.sim.physics.world import World

SCENARIO = "scenarios/paper_n7_f2.toml"


def _report(benchmark, **info) -> None:
    benchmark.extra_info.update(info)
    print(" ".join(f"{k}={v}" for k, v in info.items()))


def _timed(fn):
    t0, w0 = time.process_time(), time.perf_counter()
    out = fn()
    return out, time.process_time() - t0, time.perf_counter() - w0


@functools.cache
def _world():
    sc = load_scenario(SCENARIO)
    grid = sc.grid()
    world = World(
        [o.to_box() for o in sc.world.obstacles],
        size=tuple(sc.world.size),
        time_step=sc.motion.time_step,
    )
    comm = CommunicationMap.build(
        grid.centres,
        radio_model(sc),
        world.count_obstacles,
        free=grid.free,
        pilot_samples=sc.survey.pilot_samples,
        pings=sc.survey.pings,
        seed=sc.seed,
        cache_dir=None,
    )
    return sc, grid, comm


def _plan(search: str, n: int | None = None, F: int | None = None, f: int | None = None):
    sc, grid, comm = _world()
    return select_meetings(
        grid,
        comm.link_probability,
        n=n or sc.team.n,
        F=sc.consensus.F if F is None else F,
        m=sc.planning.areas,
        f=f or sc.planning.subareas,
        samples=sc.planning.meeting_samples,
        seed=sc.seed,
        method=sc.planning.probability_method,
        probability_options={"samples": sc.planning.probability_samples},
        search=search,
    )


def test_robustness_command_n20(benchmark) -> None:
    args = argparse.Namespace(
        matrix=None,
        random=20,
        seed=0,
        r=5,
        s=5,
        method="auto",
        samples=100_000,
        max_rounds=1000,
        top=5,
        no_progress=True,
    )

    def run():
        with redirect_stdout(io.StringIO()) as out:
            robustness_command.run(args)
        return out.getvalue()

    (text, cpu, wall) = benchmark.pedantic(lambda: _timed(run), rounds=1, iterations=1)
    _report(benchmark, cpu_s=round(cpu, 2), wall_s=round(wall, 2), old_s=">300 (timed out)")
    assert "violating pair" in text
    assert wall < 60.0


def test_monte_carlo_checks_n12(benchmark) -> None:
    n, r, s = 12, 4, 4
    rng = np.random.default_rng(0)
    P = rng.uniform(0.4, 1.0, size=(n, n))
    graphs = rng.random((4000, n, n)) < P
    idx = np.arange(n)
    graphs[:, idx, idx] = False

    step = max(1, ((1 << 16) * 16) // ((1 << n) * n))  # the chunking of is_rs_robust

    def old():  # the enumeration alone, as before the degree conditions
        return np.concatenate(
            [
                _robust_from_values(subset_values(graphs[k : k + step], r), s)
                for k in range(0, len(graphs), step)
            ]
        )

    (new_out, new_cpu, _) = benchmark.pedantic(
        lambda: _timed(lambda: is_rs_robust(graphs, r, s)), rounds=1, iterations=1
    )
    old_out, old_cpu, _ = _timed(old)
    assert new_out.tolist() == old_out.tolist()
    _report(
        benchmark,
        graphs=len(graphs),
        new_cpu_s=round(new_cpu, 3),
        old_cpu_s=round(old_cpu, 3),
        ratio_old_over_new=round(old_cpu / new_cpu, 1),
    )


@pytest.mark.parametrize(("n", "graphs"), [(16, 16), (20, 2)])
def test_subset_values_split_tables(benchmark, n, graphs) -> None:
    rng = np.random.default_rng(n)
    g = rng.random((graphs, n, n)) < 0.7
    g[:, np.arange(n), np.arange(n)] = False
    robustness.subset_membership(n)  # cached outside the timing
    (new, new_cpu, _) = benchmark.pedantic(
        lambda: _timed(lambda: robustness._values_by_split_tables(g, 5)), rounds=1, iterations=1
    )
    old, old_cpu, _ = _timed(lambda: robustness._values_by_product(g, 5))
    assert np.array_equal(new, old)
    _report(
        benchmark,
        n=n,
        new_ms_per_graph=round(1e3 * new_cpu / graphs, 1),
        old_ms_per_graph=round(1e3 * old_cpu / graphs, 1),
        ratio_old_over_new=round(old_cpu / new_cpu, 1),
    )
    assert old_cpu / new_cpu > 2.0


def _meeting_like(n: int, seed: int) -> np.ndarray:
    """Link probabilities of n robots close together: most links likely, a tail of weak ones."""
    rng = np.random.default_rng(seed)
    pos = rng.uniform(0.0, 5.0, size=(n, 2))
    d = np.linalg.norm(pos[:, None] - pos[None], axis=-1)
    p = np.clip(1.05 - d / 6.0, 0.05, 0.98) * rng.uniform(0.8, 1.0, size=(n, n))
    np.fill_diagonal(p, 0.0)
    return p


@pytest.mark.parametrize("rounds", [1, 2])
def test_certificates_against_exact_n20(benchmark, rounds) -> None:
    n, r, s, m = 20, 5, 5, 24
    P = _meeting_like(n, 3)
    rng = np.random.default_rng(rounds)
    graphs = np.zeros((m, n, n), dtype=bool)
    for _ in range(rounds):
        graphs |= rng.random((m, n, n)) < P
    graphs = robustness.validate_adjacency(graphs)
    robustness.subset_membership(n)  # cached outside the timing

    def exact_only():
        return np.concatenate(
            [_robust_from_values(subset_values(graphs[k : k + 4], r), s) for k in range(0, m, 4)]
        )

    (new, new_cpu, _) = benchmark.pedantic(
        lambda: _timed(lambda: is_rs_robust(graphs, r, s)), rounds=1, iterations=1
    )
    old, old_cpu, _ = _timed(exact_only)
    assert new.tolist() == old.tolist()
    _report(
        benchmark,
        rounds=rounds,
        robust=int(new.sum()),
        graphs=m,
        new_ms_per_graph=round(1e3 * new_cpu / m, 2),
        exact_ms_per_graph=round(1e3 * old_cpu / m, 1),
        ratio_exact_over_new=round(old_cpu / new_cpu, 1),
    )
    assert old_cpu / new_cpu > 2.0


def test_meeting_plan_paper_n7_f2(benchmark) -> None:
    _world()
    (adaptive, cpu_a, wall_a) = benchmark.pedantic(
        lambda: _timed(lambda: _plan("adaptive")), rounds=1, iterations=1
    )
    exhaustive, cpu_e, wall_e = _timed(lambda: _plan("exhaustive"))
    same = [
        a.chosen == e.chosen for a, e in zip(adaptive.meetings, exhaustive.meetings, strict=True)
    ]
    _report(
        benchmark,
        adaptive_cpu_s=round(cpu_a, 2),
        exhaustive_cpu_s=round(cpu_e, 2),
        ratio_cpu=round(cpu_e / cpu_a, 1),
        adaptive_wall_s=round(wall_a, 1),
        exhaustive_wall_s=round(wall_e, 1),
        same_sb=same,
    )
    assert all(same)
    assert cpu_e / cpu_a >= 5.0


@pytest.mark.slow
@pytest.mark.parametrize(("n", "F", "f", "limit"), [(12, 3, 10, 120.0), (20, 4, 5, 600.0)])
def test_meeting_plan_large_team(benchmark, n, F, f, limit) -> None:
    _world()
    (plan, cpu, wall) = benchmark.pedantic(
        lambda: _timed(lambda: _plan("adaptive", n, F, f)), rounds=1, iterations=1
    )
    _report(
        benchmark,
        n=n,
        F=F,
        f=f,
        cpu_s=round(cpu, 1),
        wall_s=round(wall, 1),
        sb=[m.chosen for m in plan.meetings],
        P_r=[round(m.chosen_score.mean, 4) for m in plan.meetings],
        stderr=[round(m.chosen_score.stderr, 4) for m in plan.meetings],
    )
    assert cpu < limit
