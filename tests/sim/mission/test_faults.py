"""Faults injected into a mission: a robot that fails, a radio blackout, a stuck robot.

Each committed fault scenario is run with the kinematic backend and compared with the same
mission without its ``[faults]`` table (the oracle: everything the fault does not touch is
identical, what it touches changes the way it must)."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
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
    assert [(e["robot"], e["t"]) for e in failures] == [(3, 15.0), (2, 55.0)]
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


# ------------------------------------------------------------------ one meeting path
class _Watcher:
    """Keeps what a mission shows its observer at the meetings."""

    listening = True  # (else the NullObserver it delegates to would answer False)

    def __init__(self):
        from rmipp.sim.mission.observer import NullObserver

        self._null = NullObserver()
        self.rounds, self.consensus, self.events = [], [], []

    def __getattr__(self, name):
        return getattr(self._null, name)

    def on_comm_round(self, **kw):
        self.rounds.append(kw)

    def on_consensus(self, **kw):
        self.consensus.append(kw)

    def on_event(self, *, t, text, level="INFO"):
        self.events.append(text)


@pytest.fixture(scope="module")
def failure_run():
    watcher = _Watcher()
    result = run_mission(load_scenario(SCENARIOS / "fault_robot_failure.toml"), observer=watcher)
    return result, watcher


def test_fault_meetings_record_rounds_and_consensus_like_any_meeting(failure_run):
    result, watcher = failure_run
    record = json.loads(json.dumps(result.to_dict()))
    for meeting in record["meetings"]:
        assert meeting["rounds"] >= 1
        assert isinstance(meeting["robust"], bool)
        assert meeting["consensus_rule"] == "wmsr"
        assert meeting["consensus_iterations"] >= 1
        assert all(isinstance(v, float) for v in meeting["consensus_value"])
    logged = [e for e in result.faults if e["kind"] == "meeting"]
    assert [e["rounds"] for e in logged] == [m.rounds for m in result.meetings]
    assert [e["consensus_iterations"] for e in logged] == [
        m.consensus_iterations for m in result.meetings]
    # the observer (and so the recording) saw every round and every consensus
    for area, meeting in enumerate(result.meetings):
        seen = [r for r in watcher.rounds if r["meeting"] == area]
        assert [r["round"] for r in seen] == list(range(1, meeting.rounds + 1))
        assert seen[-1]["robust"] == meeting.robust
    assert [c["meeting"] for c in watcher.consensus] == [0, 1]


def test_a_robot_failed_before_a_meeting_is_absent_from_its_consensus(failure_run, baseline):
    result, watcher = failure_run
    # robot 3 fails at t = 15 s, before meeting 0; robot 2 at t = 55 s, before meeting 1
    first = watcher.consensus[0]["values"]
    assert first.shape[1] == 4  # full-team arrays for the recording
    assert np.all(first[:, 3] == first[0, 3])  # its estimate takes no part
    # the others' do (W-MSR keeps the median of three robots where it is: not every one moves)
    assert not all(np.all(first[:, k] == first[0, k]) for k in (0, 1, 2))
    for r in (r for r in watcher.rounds if r["meeting"] == 0):
        assert not r["realised"][3].any()
        assert not r["realised"][:, 3].any()  # its radio is silent
        assert not r["probabilities"][3].any()
    second = watcher.consensus[1]["values"]
    assert np.all(second[:, 2] == second[0, 2])
    assert np.all(second[:, 3] == second[0, 3])
    assert baseline.meetings[0].consensus_value != result.meetings[0].consensus_value


def test_the_meeting_says_when_f_can_no_longer_be_tolerated(failure_run):
    result, watcher = failure_run
    lost = [e for e in result.faults if e["kind"] == "tolerance_lost"]
    assert lost == [{"kind": "tolerance_lost", "meeting": 1, "present": 2, "F": 1,
                     "F_tolerated": 0}]
    assert any("F = 1 can no longer be tolerated" in text for text in watcher.events)


def test_a_blackout_is_shown_as_rounds_without_links():
    watcher = _Watcher()
    result = run_mission(load_scenario(SCENARIOS / "fault_radio_blackout.toml"), observer=watcher)
    dark = [r for r in watcher.rounds if r["meeting"] == 0][:5]
    assert [r["round"] for r in dark] == [1, 2, 3, 4, 5]
    assert not any(r["union"].any() or r["robust"] for r in dark)
    assert result.meetings[0].consensus_iterations >= 1


def test_a_fault_mission_records_to_a_valid_recording(tmp_path):
    from rerun.chunk import RrdReader

    from rmipp.sim.mission.recording import RerunRecorder

    path = tmp_path / "failure.rrd"
    recorder = RerunRecorder(path, recording_id="failure")
    run_mission(load_scenario(SCENARIOS / "fault_robot_failure.toml"), observer=recorder)
    recorder.close()
    entities = {chunk.entity_path for chunk in RrdReader(path).stream()}
    assert any(e.startswith("/consensus/0/") for e in entities)
    assert any(e.startswith("/consensus/1/") for e in entities)


# ------------------------------------------------------------------ the hooks on their own
def _faults(table: dict, n: int = 5, F: int = 2):
    from rmipp.sim.mission.faults import MissionFaults

    config = parse_scenario({"faults": table}).faults
    return MissionFaults(config, [f"r{i}" for i in range(n)], F, max_rounds=10)


def test_without_faults_every_hook_returns_its_input():
    faults, warned = _faults({}), []
    paths = [np.arange(3) + i for i in range(5)]
    poses = np.zeros((5, 3))
    out, stuck = faults.before_drive(0, 5.0, paths, poses, poses.copy(), warned.append)
    assert out is paths
    assert stuck == []
    readings = [[(np.zeros(2), np.zeros(2), 1.0)] for _ in range(5)]
    assert faults.after_drive(9.0, readings, poses, poses, warned.append) is readings
    roster = faults.roster(0, warned.append)
    assert roster.present.tolist() == list(range(5))
    assert (roster.tolerated, roster.dark) == (2, 0)
    assert warned == []
    assert faults.log == []


def test_a_failure_inside_a_drive_keeps_the_readings_before_it_and_the_pose_there():
    faults, warned = _faults({"failures": [{"robot": 1, "time": 4.0}]}), []
    poses, est = np.ones((5, 3)), np.full((5, 3), 2.0)
    early = (np.array([3.0, 3.0]), np.array([3.1, 3.0]), 3.0)
    late = (np.array([6.0, 6.0]), np.array([6.1, 6.0]), 6.0)
    readings = [[] for _ in range(5)]
    readings[1] = [early, late]
    kept = faults.after_drive(8.0, readings, poses, est, warned.append)
    assert kept[1] == [early]
    assert readings[1] == [early, late]  # the input is not changed
    after_poses, after_est = np.zeros((5, 3)), np.zeros((5, 3))
    faults.hold(after_poses, after_est)
    assert after_poses[1, :2].tolist() == [3.0, 3.0]
    assert after_est[1, :2].tolist() == [3.1, 3.0]
    assert not after_poses[[0, 2, 3, 4]].any()
    assert [e["kind"] for e in faults.log] == ["failure"]
    assert len(warned) == 1
    # from now on the failed robot stays at its first cell
    paths = [np.arange(4) for _ in range(5)]
    out, _ = faults.before_drive(1, 8.0, paths, poses, est, warned.append)
    assert out[1].tolist() == [0]
    assert all(out[k].tolist() == [0, 1, 2, 3] for k in (0, 2, 3, 4))


@pytest.mark.parametrize("failed", [0, 1, 2, 3])
def test_the_roster_tolerates_what_the_robots_present_can(failed):
    """F' = min(F, floor((k - 1) / 2)) against the smallest k with k >= 2F' + 1 by search."""
    failures = [{"robot": i, "time": 0.0} for i in range(failed)]
    faults, warned = _faults({"failures": failures} if failures else {}, n=5, F=2), []
    paths = [np.arange(2) for _ in range(5)]
    poses = np.zeros((5, 3))
    faults.before_drive(0, 1.0, paths, poses, poses, warned.append)
    roster = faults.roster(0, warned.append)
    k = 5 - failed
    assert roster.present.tolist() == list(range(failed, 5))
    expected = max(f for f in range(0, 3) if k >= 2 * f + 1 or f == 0)
    assert roster.tolerated == expected
    assert any("can no longer be tolerated" in w for w in warned) == (expected < 2)
