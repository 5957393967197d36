"""``[world] generator``: the scenario's obstacles drawn from a seed; the checks, the round trip
through scenario_to_dict, the cache keys of the world's offline results, a mission on it."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from rmipp.sim.mission import cache
from rmipp.sim.mission.cache import world_key
from rmipp.sim.mission.loop import run_mission
from rmipp.sim.mission.scenario import (
    ScenarioError,
    load_scenario,
    parse_scenario,
    scenario_to_dict,
    with_overrides,
)
from rmipp.sim.mission.setup import meeting_plan_key, offline_products
from rmipp.sim.physics.worldgen import generate_world

ROOT = Path(__file__).resolve().parents[3]


def _generated(kind: str = "blocks", seed: int = 0, **extra) -> dict:
    world = {"size": [16.0, 12.0], "generator": kind, "generator_seed": seed, **extra}
    return {"world": world, "team": {"n": 4}, "planning": {"areas": 2, "subareas": 4,
                                                           "meeting_samples": 4}}


@pytest.mark.parametrize("kind", ["blocks", "maze", "office"])
def test_the_obstacles_are_the_generators_and_the_team_can_reach_everything(kind):
    sc = parse_scenario(_generated(kind, 4))
    keep = np.zeros((12, 16), bool)
    keep[:, 0] = True  # "left" and "right": the edge columns stay free
    keep[:, 15] = True
    layout = generate_world(kind, size=(16.0, 12.0), cell_size=1.0, clearance=0.5, seed=4,
                            keep_free=keep)
    boxes = tuple(o.to_box() for o in sc.world.obstacles)
    assert boxes == layout.boxes
    assert boxes
    grid = sc.grid()
    free = grid.free_indices
    assert grid.reachable(free[:1])[free].all()
    starts = grid.index_of(np.asarray(sc.team.start_positions))
    goals = grid.index_of(np.asarray(sc.team.goal_positions))
    assert grid.free[starts].all()
    assert grid.free[goals].all()


def test_generated_scenarios_are_deterministic_and_round_trip():
    a, b = parse_scenario(_generated("maze", 2)), parse_scenario(_generated("maze", 2))
    assert a == b
    data = scenario_to_dict(a)
    assert "obstacles" not in data["world"]
    assert data["world"]["generator"] == "maze"
    assert parse_scenario(data) == a
    other = with_overrides(a, {"world.generator_seed": 3})
    assert other.world.obstacles != a.world.obstacles


def test_default_worlds_are_written_back_as_before():
    sc = load_scenario(ROOT / "scenarios" / "paper_n4_f1.toml")
    world = scenario_to_dict(sc)["world"]
    assert set(world) == {"size", "cell_size", "clearance", "obstacles"}


def test_the_density_knob_reaches_the_scenario():
    sparse = parse_scenario(_generated("blocks", 1, density=0.05))
    dense = parse_scenario(_generated("blocks", 1, density=0.3))
    assert sparse.blocked().mean() < dense.blocked().mean()


@pytest.mark.parametrize(
    ("world", "message"),
    [
        ({"generator_seed": 3}, "world.generator_seed: set only with world.generator"),
        ({"density": 0.2}, "world.density: set only with world.generator"),
        ({"generator": "blocks", "obstacles": [{"centre": [3, 3], "half_extents": [1, 1]}]},
         "world.obstacles: world.generator = 'blocks' draws the obstacles"),
        ({"generator": "forest"}, "world.generator: expected one of 'blocks', 'maze', 'office'"),
        ({"generator": "maze", "density": 0.9}, r"world.density: expected a number in \(0, 0.6\]"),
        ({"generator": "maze", "feature_size": 50.0},
         r"world.generator: feature_size must be in \(0, 12\], got 50.0"),
    ],
)
def test_bad_generator_settings_are_refused(world, message):
    with pytest.raises(ScenarioError, match=message):
        parse_scenario({"world": {"size": [16.0, 12.0], **world}})


def test_each_generated_world_has_its_own_offline_results(tmp_path, monkeypatch):
    monkeypatch.setenv("RMIPP_CACHE", str(tmp_path))
    cache.clear()
    a, b = parse_scenario(_generated("office", 0)), parse_scenario(_generated("office", 1))
    assert a.world.obstacles != b.world.obstacles
    assert world_key(a, "world") != world_key(b, "world")
    # the meeting plan's key is built from the key data with the venue settings reset
    assert meeting_plan_key(a, 1) != meeting_plan_key(b, 1)
    pa, pb = offline_products(a), offline_products(b)
    comm_a = next(v for (kind, _), v in pa.items() if kind == "comm_map")[0]
    comm_b = next(v for (kind, _), v in pb.items() if kind == "comm_map")[0]
    assert not np.allclose(comm_a.p, comm_b.p)  # the radio follows the obstacles
    plans = [next(v for (kind, _), v in p.items() if kind == "meetings") for p in (pa, pb)]
    assert [m.means.tolist() for m in plans[0].meetings] != [
        m.means.tolist() for m in plans[1].meetings]
    cache.clear()


def test_a_mission_runs_on_a_generated_maze(tmp_path, monkeypatch):
    monkeypatch.setenv("RMIPP_CACHE", str(tmp_path))
    sc = load_scenario(ROOT / "scenarios" / "quickstart.toml")
    sc = with_overrides(sc, {"world.obstacles": [], "world.generator": "maze",
                             "world.generator_seed": 1, "motion.backend": "kinematic"})
    result = run_mission(sc, seed=2)
    assert len(result.meetings) == 2
    assert all(r.stuck == 0 for r in result.robots)
    again = run_mission(sc, seed=2)
    assert again.numbers() == result.numbers()


def test_world_k_is_the_same_for_every_team_size():
    a = parse_scenario(_generated("blocks", 3))
    b = parse_scenario({**_generated("blocks", 3), "team": {"n": 6}})
    assert a.world.obstacles == b.world.obstacles


def test_the_cache_key_holds_the_drawn_obstacles():
    # explicit goals are kept free, so they change the layout the same generator keys draw:
    # the offline results of the two must not share a key
    base = _generated("maze", 1, density=0.3)
    goals = [[15.5, 1.5], [15.5, 4.5], [15.5, 7.5], [15.5, 10.5]]
    other = {**base, "team": {"n": 4, "goals": [[15.5, 2.5], [15.5, 5.5], [15.5, 8.5],
                                                [15.5, 11.5]]}}
    a = parse_scenario({**base, "team": {"n": 4, "goals": goals}})
    b = parse_scenario(other)
    assert scenario_to_dict(a)["world"] == scenario_to_dict(b)["world"]
    assert a.world.obstacles != b.world.obstacles
    assert world_key(a, "world") != world_key(b, "world")
    # the meeting plan's key is built from the key data with the venue settings reset
    assert meeting_plan_key(a, 1) != meeting_plan_key(b, 1)
