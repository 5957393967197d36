"""Tests of the stuck-robot replay (scripts/stuck_robots.py)."""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

import pytest

from rmipp.sim.experiments.runner import jsonable
from rmipp.sim.mission.scenario import load_scenario, scenario_to_dict
from rmipp.sim.physics.pursuit import PursuitParams

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def stuck():
    path = ROOT / "scripts" / "stuck_robots.py"
    spec = importlib.util.spec_from_file_location("_stuck_script", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules["_stuck_script"] = module
    spec.loader.exec_module(module)
    yield module
    del sys.modules["_stuck_script"]


def test_classify_by_distance_then_motion(stuck):
    reach, still = stuck.LIVELOCK_REACH, stuck.PINNED_MOTION
    assert stuck.classify(reach, 0.0) == "livelock"  # near the waypoint, moving or not
    assert stuck.classify(reach / 2, 1.0) == "livelock"
    assert stuck.classify(reach + 0.01, still / 2) == "pinned"
    assert stuck.classify(reach + 0.01, still) == "other"


def test_the_event_pattern_reads_what_the_mission_logs(stuck):
    m = stuck._EVENT.match("robot6 stuck in area 2 after 87.10 s")
    assert (m["name"], m["status"], m["area"], m["time"]) == ("robot6", "stuck", "2", "87.10")
    assert stuck._EVENT.match("robot1 is stuck in area 0 (fault)") is None  # an injected fault


def test_manifest_scenario_reads_back_its_infinities(stuck, tmp_path):
    scenario = scenario_to_dict(load_scenario(ROOT / "scenarios" / "paper_n4_f1.toml"))
    (tmp_path / "manifest.json").write_text(json.dumps({"scenario": jsonable(scenario)}))
    assert stuck._scenario_of(tmp_path / "manifest.json") == scenario


def _before_reach(**kwargs: object) -> PursuitParams:
    """The controller before ``stuck_reach`` (a reach no robot attains), and before the
    acceptance rule, the recoveries and ORCA (docs/navigation.md)."""
    return PursuitParams(**{**kwargs, "stuck_reach": 1e-9, "acceptance_sigmas": 0.0,
                            "max_recoveries": 0, "avoidance": False})


@pytest.fixture
def without_reach(monkeypatch):
    """The mission's controller as it was before ``stuck_reach``."""
    from rmipp.sim.mission import team

    monkeypatch.setattr(team, "ControllerParams", _before_reach)


def test_replay_finds_the_livelock_that_stuck_reach_prevents(stuck, tmp_path, monkeypatch,
                                                             without_reach):
    """paper_n6_f1 seed 56 (R, kinematic): robot1 hovers at waypoint 3 of area 2 and gives up."""
    monkeypatch.setenv("RMIPP_CACHE", str(tmp_path / "cache"))
    scenario = scenario_to_dict(load_scenario(ROOT / "scenarios" / "paper_n6_f1.toml"))
    rows = stuck.replay(scenario, 56, "wmsr", "kinematic")
    assert [(r["area"], r["robot"], r["status"], r["waypoint"], r["kind"]) for r in rows] == [
        (2, "robot1", "stuck", 3, "livelock")]
    (row,) = rows
    assert 0.1 <= row["est_distance_min"] <= stuck.LIVELOCK_REACH  # outside the tolerance
    assert row["true_motion"] > 0  # it kept moving


def test_with_stuck_reach_the_same_robot_drives_on(stuck, tmp_path, monkeypatch):
    monkeypatch.setenv("RMIPP_CACHE", str(tmp_path / "cache"))
    scenario = scenario_to_dict(load_scenario(ROOT / "scenarios" / "paper_n6_f1.toml"))
    assert stuck.replay(scenario, 56, "wmsr", "kinematic") == []
