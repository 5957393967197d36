"""Tests that validation predicts the failures of a mission: memory, reachability, limits."""

from __future__ import annotations

import time
import tracemalloc

import numpy as np
import pytest

from rmipp.sim.commands import cli
from rmipp.sim.mission.scenario import ScenarioError, parse_scenario
from rmipp.sim.mission.scenario.feasibility import (
    BASELINE_BYTES,
    FIELD_CHUNK,
    MIN_CONTROLLER_SPEED,
    estimate_memory,
    memory_limit,
)

#: A hollow square of four walls in a 12 x 12 m world: the cells inside are free but enclosed.
POCKET = {
    "world": {
        "size": [12.0, 12.0],
        "obstacles": [
            {"centre": [3.0, 6.0], "half_extents": [0.25, 3.25]},
            {"centre": [9.0, 6.0], "half_extents": [0.25, 3.25]},
            {"centre": [6.0, 3.0], "half_extents": [3.25, 0.25]},
            {"centre": [6.0, 9.0], "half_extents": [3.25, 0.25]},
        ],
    },
    "planning": {"areas": 2, "subareas": 2},
}


def _problems(mapping):
    with pytest.raises(ScenarioError) as info:
        parse_scenario(mapping)
    return info.value.problems


@pytest.mark.parametrize(
    ("world", "cells"),
    [({"size": [1000.0, 1000.0], "cell_size": 0.1}, 100_000_000),
     # above 4,096 cells the local gains keep no N x N matrix: memory grows linearly
     ({"size": [2000.0, 2000.0]}, 4_000_000)],
)
def test_a_huge_grid_is_refused_quickly_with_the_figures(world, cells):
    started = time.perf_counter()
    problems = _problems({"world": world})
    assert time.perf_counter() - started < 1.0
    assert len(problems) == 1
    assert problems[0].startswith(f"world.cell_size: {cells} cells (")
    assert "exceed the memory limit 8 GiB" in problems[0]
    assert "raise world.cell_size above" in problems[0]


@pytest.mark.parametrize(("world", "limit_gb", "model"),
                         [({"size": [60.0, 60.0]}, "0.5", "dense"),  # 3,600 cells
                          ({"size": [1000.0, 1000.0], "cell_size": 0.1}, "8", "local"),
                          ({"size": [2000.0, 2000.0]}, "8", "local")])
def test_the_suggested_cell_count_fits_the_memory_model(world, limit_gb, model, monkeypatch):
    """The refusal speaks of the model that predicted it and suggests a cell count that the
    same model (estimate_memory) accepts, while ten times more would still be refused."""
    import re

    from rmipp.sim.mission.scenario.feasibility import estimate_memory

    monkeypatch.setenv("RMIPP_MEMORY_LIMIT_GB", limit_gb)
    problem = _problems({"world": world})[0]
    assert ("local gains" in problem) == (model == "local")
    assert ("dense" in problem) == (model == "dense")
    most = int(re.search(r"at most about (\d+) cells", problem).group(1))
    defaults = parse_scenario({})
    n, features = defaults.team.n, defaults.field.features
    assert estimate_memory(most, n, features)["total"] <= memory_limit()
    assert estimate_memory(int(1.2 * most) + 1, n, features)["total"] > memory_limit()


def test_field_features_beyond_memory_are_refused_naming_the_key():
    started = time.perf_counter()
    problems = _problems({"field": {"features": 100_000_000}})
    assert time.perf_counter() - started < 1.0
    assert len(problems) == 1
    assert problems[0].startswith("field.features: 100000000 features need ")
    assert "expected at most about" in problems[0]


def test_the_memory_limit_follows_the_environment(monkeypatch):
    world = {"world": {"size": [60.0, 60.0]}}  # 3600 cells: 8 * 3600^2 * 8 = 0.77 GiB
    parse_scenario(world)
    monkeypatch.setenv("RMIPP_MEMORY_LIMIT_GB", "0.5")
    assert memory_limit() == 2**29
    assert "exceed the memory limit 0.5 GiB" in _problems(world)[0]
    monkeypatch.setenv("RMIPP_MEMORY_LIMIT_GB", "lots")
    with pytest.raises(ValueError, match="RMIPP_MEMORY_LIMIT_GB must be a number > 0"):
        memory_limit()


def test_the_memory_model_counts_what_the_arrays_take():
    from rmipp.sim.physics.field import GaussianField

    cells, robots, features = 300, 4, 500
    est = estimate_memory(cells, robots, features)
    assert est["matrices"] == (robots + 4) * np.zeros((cells, cells)).nbytes
    tracemalloc.start()
    field = GaussianField(1.0, 2.0, seed=0, n_features=features)
    field.value(np.zeros((cells, 2)))
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    # the field's own arrays plus the evaluation temporaries: within the model
    assert peak <= est["field"] * 1.1
    assert peak >= 0.5 * est["field"]
    assert est["total"] == BASELINE_BYTES + est["matrices"] + est["field"]
    assert estimate_memory(10**6, 2, 1)["field"] == 8 * (4 + 2 * FIELD_CHUNK)


def test_an_enclosed_pocket_of_free_cells_is_named():
    problems = _problems(POCKET)
    assert len(problems) == 1
    assert problems[0].startswith("world.obstacles: 16 free cell(s) cannot be reached from the "
                                  "starts (the first at [4.5, 4.5])")


def test_filling_the_pocket_makes_the_scenario_valid():
    filled = {**POCKET, "world": {**POCKET["world"], "obstacles": [
        *POCKET["world"]["obstacles"], {"centre": [6.0, 6.0], "half_extents": [2.5, 2.5]}]}}
    assert parse_scenario(filled).world.obstacles


@pytest.mark.parametrize("speed", [1e-9, 0.01, 0.049])
def test_a_speed_below_the_controller_minimum_names_team_speed(speed):
    problems = _problems({"team": {"speed": speed}})
    assert problems == [
        f"team.speed: {speed:g} m/s is below the controller's minimum speed 0.05 m/s (it slows "
        "to that near corners); expected team.speed >= 0.05"
    ]


def test_the_minimum_speed_is_the_controllers():
    from rmipp.sim.physics.control import PursuitParams

    assert PursuitParams().min_speed == MIN_CONTROLLER_SPEED
    assert parse_scenario({"team": {"speed": MIN_CONTROLLER_SPEED}}).team.speed == 0.05


def test_exact_probability_for_a_large_team_is_refused():
    problems = _problems({"team": {"n": 7}, "consensus": {"F": 2}, "attack": {"robots": [0]},
                          "planning": {"probability_method": "exact"}})
    assert problems == [
        "planning.probability_method: 'exact' builds a decision diagram over all n(n-1) links, "
        "out of reach for team.n = 7 > 6; expected 'auto' or 'monte_carlo'"
    ]


def test_run_refuses_before_any_work(tmp_path, capsys):
    path = tmp_path / "huge.toml"
    path.write_text('name = "huge"\n[world]\nsize = [500.0, 500.0]\ncell_size = 0.5\n')
    out = tmp_path / "never.rrd"
    started = time.perf_counter()
    assert cli.main(["run", str(path), "--out", str(out)]) == 2
    assert time.perf_counter() - started < 5.0  # no mission work, only imports
    err = capsys.readouterr().err
    assert "world.cell_size: 1000000 cells" in err
    assert not out.exists()


@pytest.mark.parametrize("command", ["montecarlo", "sweep"])
def test_experiments_refuse_an_unreachable_pocket_before_any_run(tmp_path, capsys, command):
    """On main every montecarlo run failed with "no path from cell ..."; now nothing runs."""
    walls = ",\n".join(
        f"  {{ centre = {o['centre']}, half_extents = {o['half_extents']} }}"
        for o in POCKET["world"]["obstacles"])
    path = tmp_path / "pocket.toml"
    path.write_text(f'name = "pocket"\n[world]\nsize = [12.0, 12.0]\nobstacles = [\n{walls}\n]\n'
                    "[planning]\nareas = 2\nsubareas = 2\n")
    out = tmp_path / "mc"
    argv = [command, str(path), "--runs", "2", "--workers", "1", "--out", str(out)]
    if command == "sweep":
        argv += ["--param", "team.speed=0.5,0.6"]
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert "world.obstacles: 16 free cell(s) cannot be reached from the starts" in err
    assert not out.exists()


@pytest.mark.parametrize(("k", "m"), [(1, 1), (7, 300), (3000, 2000), (2100, 2100)])
def test_nearest_distances_match_a_k_d_tree(k, m, monkeypatch):
    """Oracle: scipy's k-d tree, on both sides of the brute-force threshold."""
    from scipy.spatial import cKDTree

    from rmipp.sim.mission.scenario import feasibility

    rng = np.random.default_rng(k + m)
    points, targets = rng.uniform(0, 50, (k, 2)), rng.uniform(0, 50, (m, 2))
    expected = cKDTree(targets).query(points)[0]
    np.testing.assert_allclose(feasibility.nearest(points, targets), expected, rtol=1e-12)
    monkeypatch.setattr(feasibility, "BRUTE_FORCE_PAIRS", 10**9)  # all pairs, in chunks
    np.testing.assert_allclose(feasibility.nearest(points, targets), expected, rtol=1e-12)
    assert feasibility.nearest(points[:0], targets).shape == (0,)
