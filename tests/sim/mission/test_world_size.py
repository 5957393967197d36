"""Big worlds: the gain approximation switch, the memory model, the oracle's subset."""

from __future__ import annotations

import numpy as np
import pytest

from rmipp.planning.gp import Hyperparameters
from rmipp.sim.mission import oracle
from rmipp.sim.mission.loop import run_mission
from rmipp.sim.mission.scenario import ScenarioError, load_scenario, parse_scenario, with_overrides
from rmipp.sim.mission.scenario.feasibility import (
    BASELINE_BYTES,
    LOCAL_BLOCK_BYTES,
    LOCAL_BYTES_PER_CELL,
    estimate_memory,
)
from rmipp.sim.mission.scenario.planning import LOCAL_ABOVE_CELLS, PlanningConfig
from tests.e2e.test_pinned_records import ROOT


@pytest.mark.parametrize(("mode", "cells", "local"), [
    ("auto", 625, False), ("auto", LOCAL_ABOVE_CELLS, False), ("auto", LOCAL_ABOVE_CELLS + 1, True),
    ("exact", 10_000, False), ("local", 144, True),
])
def test_gain_approximation_resolves_by_cell_count(mode, cells, local):
    assert PlanningConfig(gain_approximation=mode).local_gains(cells) is local


def test_memory_model_of_the_local_gains_is_linear_in_the_cells():
    small = estimate_memory(10_000, 7, 1)
    big = estimate_memory(20_000, 7, 1)
    assert big["matrices"] - small["matrices"] == 10_000 * LOCAL_BYTES_PER_CELL
    assert small["matrices"] == 10_000 * LOCAL_BYTES_PER_CELL + LOCAL_BLOCK_BYTES
    # measured peak RSS of world_100m, kinematic: 647 MB (docs/scaling.md, "World size")
    assert 0.9 * 647e6 < small["total"] < 1.5 * 647e6
    assert small["total"] - small["field"] - BASELINE_BYTES == small["matrices"]
    exact = estimate_memory(10_000, 7, 1, gains="exact")
    assert exact["matrices"] == 8 * 10_000**2 * (7 + 4)
    assert estimate_memory(625, 4, 1) == estimate_memory(625, 4, 1, gains="exact")


def test_exact_gains_in_a_big_world_are_refused_naming_the_key():
    world = {"world": {"size": [100.0, 100.0]}, "team": {"n": 7}, "attack": {"robots": [0, 1]},
             "consensus": {"F": 2}}
    parse_scenario(world)  # auto: local gains, fits
    with pytest.raises(ScenarioError) as info:
        parse_scenario({**world, "planning": {"gain_approximation": "exact"}})
    (problem,) = info.value.problems
    assert problem.startswith("planning.gain_approximation: 'exact' keeps 11 dense 10000 x "
                              "10000 matrices")


def test_the_oracle_fits_a_seeded_subset_of_a_big_world(monkeypatch):
    """Oracle: fit_full_field on the documented subset, drawn from its own stream."""
    rng = np.random.default_rng(3)
    cells = rng.uniform(0, 10, (90, 2))
    truth = np.sin(cells[:, 0]) + np.cos(cells[:, 1])
    sc = load_scenario(ROOT / "scenarios" / "quickstart.toml")
    full = oracle.oracle_fit(sc, 5, cells, truth, 1.0, 2.0)
    monkeypatch.setattr(oracle, "ORACLE_MAX_CELLS", 40)
    monkeypatch.setattr(oracle, "offline", lambda kind, key, build: build())
    got = oracle.oracle_fit(sc, 5, cells, truth, 1.0, 2.0)
    pick = np.random.default_rng(np.random.SeedSequence(5, spawn_key=(oracle.ORACLE_SPAWN_KEY, 1)))
    keep = np.sort(pick.choice(90, size=40, replace=False))
    noise = float(sc.field.noise)
    expected = oracle.fit_full_field(
        cells[keep], truth[keep], noise, Hyperparameters(1.0, 2.0, noise),
        np.random.default_rng(np.random.SeedSequence(5, spawn_key=(oracle.ORACLE_SPAWN_KEY,))),
    )
    assert got == expected
    assert got != full


def test_a_mission_with_local_gains_runs_without_the_cell_distances(monkeypatch):
    from rmipp.sim.mission import setup, stages

    def no_distances(*args, **kwargs):
        raise AssertionError("the local gains built the N x N cell distances")

    monkeypatch.setattr(setup, "squared_distances", no_distances)
    monkeypatch.setattr(stages, "prior_covariance", no_distances)
    sc = with_overrides(load_scenario(ROOT / "scenarios" / "quickstart.toml"), {
        "motion.backend": "kinematic", "planning.gain_approximation": "local",
        "motion.max_area_time": 20.0, "planning.probability_samples": 300,
        "world.size": [13.0, 12.0],  # a world no other test has put in the offline cache
    })
    result = run_mission(sc, seed=2)
    assert len(result.robots) == sc.team.n
    assert all(r.measurements > 0 for r in result.robots)
