"""Faults injected into a mission: a robot that fails, a radio blackout, a stuck robot.

Each committed fault scenario is run with the kinematic backend and compared with the same
mission without its ``[faults]`` table (the oracle: everything the fault does not touch is
identical, what it touches changes the way it must)."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import pytest

from rmipp.sim.mission.loop import run_mission
from rmipp.sim.mission.results import MissionResult
from rmipp.sim.mission.scenario import (
    FaultsConfig,
    ScenarioError,
    load_scenario,
    parse_scenario,
    scenario_to_dict,
)

SCENARIOS = Path(__file__).resolve().parents[3] / "scenarios"


@pytest.fixture(scope="module", autouse=True)
def _cache(tmp_path_factory):
    mp = pytest.MonkeyPatch()
    mp.setenv("RMIPP_CACHE", str(tmp_path_factory.mktemp("cache")))
    yield
    mp.undo()


@pytest.fixture(scope="module")
def baseline():
    """The fault scenarios' mission without faults."""
    scenario = load_scenario(SCENARIOS / "fault_robot_failure.toml")
    return run_mission(dataclasses.replace(scenario, faults=FaultsConfig()))


def _run(name):
    return run_mission(load_scenario(SCENARIOS / f"{name}.toml"))


def test_the_fault_scenarios_differ_from_each_other_only_in_faults():
    plain = [scenario_to_dict(load_scenario(p)) for p in sorted(SCENARIOS.glob("fault_*.toml"))]
    assert len(plain) == 3
    for d in plain:
        d.pop("name")
        d.pop("description")
        d.pop("faults")
    assert plain[0] == plain[1] == plain[2]


def test_a_mission_without_faults_records_no_faults(baseline):
    assert baseline.faults == []
    assert "faults" not in baseline.to_dict()
    assert "faults" not in scenario_to_dict(parse_scenario({}))


def test_robot_failure_mission_completes_with_those_present(baseline):
    result = _run("fault_robot_failure")
    assert len(result.meetings) == 2
    failures = [e for e in result.faults if e["kind"] == "failure"]
    assert [(e["robot"], e["t"]) for e in failures] == [(3, 15.0), (2, 40.0)]
    meetings = {e["meeting"]: e for e in result.faults if e["kind"] == "meeting"}
    assert meetings[0]["present"] == [0, 1, 2]
    assert meetings[0]["F_tolerated"] == 1
    assert meetings[1]["present"] == [0, 1]
    assert meetings[1]["F_tolerated"] == 0  # two robots cannot tolerate F = 1
    # a robot that failed early measured less than it did without the fault
    assert result.robots[3].measurements < baseline.robots[3].measurements
    assert result.robots[2].measurements < baseline.robots[2].measurements
    # the record round-trips through JSON with its faults
    again = MissionResult.from_dict(json.loads(json.dumps(result.to_dict())))
    assert again.faults == result.faults


def test_radio_blackout_costs_rounds(baseline):
    result = _run("fault_radio_blackout")
    entry = next(e for e in result.faults if e["kind"] == "meeting")
    assert entry["blackout_rounds"] == 5
    assert entry["present"] == [0, 1, 2, 3]
    assert result.meetings[0].rounds >= 6
    assert result.meetings[0].rounds > baseline.meetings[0].rounds
    # the driving before the meeting is not touched by the fault
    for r, b in zip(result.robots, baseline.robots, strict=True):
        assert r.path_length == b.path_length


def test_stuck_robot_stays_and_the_rest_go_on(baseline):
    result = _run("fault_stuck_robot")
    assert [e for e in result.faults if e["kind"] == "stuck"] == [
        {"kind": "stuck", "robot": 1, "area": 0, "t": 0.0}
    ]
    assert result.robots[1].stuck >= 1
    assert result.robots[1].path_length < baseline.robots[1].path_length
    assert len(result.meetings) == 2


@pytest.mark.parametrize(
    ("faults", "fragment"),
    [
        ({"failures": [{"robot": 7, "time": 1.0}]},
         r"faults\.failures\[0\]\.robot: robot index 7 is out of range for team\.n = 4"),
        ({"failures": [{"robot": 1}]}, r"faults\.failures\[0\]\.time: missing"),
        ({"failures": [{"robot": 1, "time": -1.0}]},
         r"faults\.failures\[0\]\.time: expected a number >= 0, got -1\.0"),
        ({"failures": [{"robot": 1, "time": 1.0}, {"robot": 1, "time": 2.0}]},
         r"faults\.failures\[1\]\.robot: robot 1 is already listed"),
        ({"blackouts": [{"meeting": 3, "rounds": 2}]},
         r"faults\.blackouts\[0\]\.meeting: meeting 3 is out of range for planning\.areas = 3"),
        ({"blackouts": [{"meeting": 0, "rounds": 0}]},
         r"faults\.blackouts\[0\]\.rounds: expected an integer >= 1"),
        ({"stuck": [{"robot": 0, "area": 1, "when": 2}]},
         r"faults\.stuck\[0\]\.when: unknown key"),
        ({"stuck": "robot 1"}, r"faults\.stuck: expected an array of tables"),
        ({"failure": []}, r"faults\.failure: unknown key; did you mean 'faults\.failures'\?"),
    ],
)
def test_bad_fault_settings_are_refused(faults, fragment):
    with pytest.raises(ScenarioError, match=fragment):
        parse_scenario({"faults": faults})


def test_faults_round_trip_through_the_scenario_dict():
    s = load_scenario(SCENARIOS / "fault_robot_failure.toml")
    assert parse_scenario(scenario_to_dict(s)) == s
    assert s.faults.any
