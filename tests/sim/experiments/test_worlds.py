"""sim.experiments.worlds: names, the two-stage cluster bootstrap (coverage by Monte Carlo, the
one-seed case against the t interval), the rows against hand computation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rmipp.sim.experiments.tables import load_paper_values, mean_ci, parse_markdown_tables
from rmipp.sim.experiments.worlds import (
    cluster_bootstrap,
    markdown_worlds,
    split_world,
    world_name,
    world_rows,
    worlds_csv,
)


def test_world_names_round_trip():
    assert world_name("paper_n4_f1", 7) == "paper_n4_f1+w7"
    assert split_world("paper_n4_f1+w7") == ("paper_n4_f1", 7)
    assert split_world("paper_n4_f1") == ("paper_n4_f1", None)


def test_bootstrap_is_deterministic_and_degenerate_cases():
    groups = [[1.0, 2.0], [3.0], [2.5, 2.0, 1.0]]
    assert cluster_bootstrap(groups, seed=1) == cluster_bootstrap(groups, seed=1)
    assert all(math.isnan(v) for v in cluster_bootstrap([[1.0, 2.0]]))  # one world
    low, high = cluster_bootstrap([[2.0, 2.0], [2.0], [2.0, 2.0, 2.0]])
    assert low == high == 2.0


def test_one_seed_per_world_is_the_bootstrap_of_world_means():
    rng = np.random.default_rng(3)
    means = rng.normal(1.0, 0.5, 40)
    low, high = cluster_bootstrap([[m] for m in means], resamples=8000)
    t = mean_ci(means)
    assert (high - low) == pytest.approx(t.high - t.low, rel=0.1)
    assert low < means.mean() < high


def test_two_level_coverage_by_monte_carlo():
    # worlds with effects N(0, 0.3^2), seeds N(world, 1): the interval of the mean over
    # worlds must cover the true mean 0 about 95 % of the time (150 replications: a binomial
    # standard error of 1.8 points)
    rng = np.random.default_rng(0)
    hits = 0
    reps = 150
    for rep in range(reps):
        effects = rng.normal(0.0, 0.3, 20)
        groups = [rng.normal(e, 1.0, 6) for e in effects]
        low, high = cluster_bootstrap(groups, resamples=1000, seed=rep)
        hits += low <= 0.0 <= high
    assert 0.87 <= hits / reps <= 0.995


def _line(config, world, seed, rule, err, p_best=0.6, p_rand=0.3, n_best=1.5, n_rand=3.0):
    robots = [{"attacked": True, "err_field": 9.0, "err_signal": 9.0},
              {"attacked": False, "err_field": err, "err_signal": err / 2}]
    meetings = [{"subarea": 1, "planned_probability": p_best, "random_probability": p_rand,
                 "planned_rounds": n_best, "random_rounds": n_rand}]
    return {"scenario": world_name(config, world), "seed": seed, "rule": rule, "status": "ok",
            "record": {"robots": robots, "meetings": meetings}}


def test_rows_by_hand():
    lines = []
    gaps = {0: 0.1, 1: 0.2, 2: -0.05}  # R beats NR in worlds 0 and 1, not in 2
    for world, gap in gaps.items():
        for seed in range(4):
            base = 0.3 + 0.01 * seed + 0.1 * world
            lines.append(_line("paper_n4_f1", world, seed, "wmsr", base,
                               p_best=0.5 if world < 2 else 0.2))
            lines.append(_line("paper_n4_f1", world, seed, "linear", base + gap + 0.001 * seed))
    rows = world_rows(lines, load_paper_values(), metrics=("err_field", "probability"),
                      resamples=500)
    by = {(r.metric, r.quantity): r for r in rows}
    r = by[("err_field", "R")]
    assert r.mean == pytest.approx(np.mean([0.3 + 0.015 + 0.1 * w for w in range(3)]))
    assert r.spread == pytest.approx(np.std([0.315, 0.415, 0.515], ddof=1))
    assert r.paper == 2.864
    assert (r.worlds, r.seeds) == (3, 12)
    d = by[("err_field", "NR - R")]
    assert d.mean == pytest.approx(np.mean(list(gaps.values())) + 0.0015)
    assert d.holds == 2
    assert d.holds_significant == 2  # tiny within-world noise: both intervals above zero
    assert d.low <= d.mean <= d.high
    p = by[("probability", "sb^r - sb*")]
    assert p.holds == 2  # sb* beats sb^r where its P_r (0.5) is above sb^r's (0.3)
    assert by[("probability", "sb*")].paper == 0.512
    text = markdown_worlds(rows)
    (table,) = parse_markdown_tables(text)
    assert table[3][8] == "2/3"
    assert len(worlds_csv(rows)) == len(rows) == 6
