"""The mission end to end, through the ``rmipp`` command line (issue: the product works).

* quickstart with physics writes a recording that passes ``rerun rrd verify`` and holds the
  mission's entity hierarchy, and a JSON result; the same seed gives identical numbers, with
  or without the recording;
* on a fixed seed of the paper's n = 4, F = 1 configuration, resilient consensus (W-MSR) gives
  every well-behaving robot smaller hyperparameter errors than linear consensus;
* every shipped scenario runs; every malformed one stops ``rmipp run`` with exit code 2 and a
  message that names the problem.
"""

from __future__ import annotations

import json
import math
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
from rerun.chunk import RrdReader

from rmipp.sim.commands import cli
from rmipp.sim.mission.loop import run_mission
from rmipp.sim.mission.results import MissionResult
from rmipp.sim.mission.scenario import list_scenarios, load_scenario, with_overrides
from rmipp.sim.mission.scenario.feasibility import minimum_area_time
from tests.sim.mission.test_scenario import MALFORMED, MALFORMED_CASES, SCENARIOS

QUICKSTART = SCENARIOS / "quickstart.toml"


@pytest.fixture(scope="module")
def quickstart_run(tmp_path_factory) -> tuple[Path, Path, str]:
    """One recorded quickstart run through the CLI: (recording, result JSON, stdout)."""
    out = tmp_path_factory.mktemp("quickstart")
    rrd, result = out / "quickstart.rrd", out / "quickstart.json"
    code = subprocess.run(
        [sys.executable, "-m", "rmipp", "run", str(QUICKSTART), "--out", str(rrd),
         "--json", str(result)],
        capture_output=True, text=True, check=False, env={**os.environ, "CI": "1"},
    )
    assert code.returncode == 0, code.stderr
    return rrd, result, code.stdout


def test_quickstart_summary_names_every_robot(quickstart_run):
    _, _, stdout = quickstart_run
    scenario = load_scenario(QUICKSTART)
    for i in range(scenario.team.n):
        role = "ATTACKED" if i in scenario.attackers else "normal"
        assert re.search(rf"^robot{i}\s+{role}\s", stdout, re.M), stdout
    assert "well-behaving robots: err(s_k)" in stdout


def test_quickstart_recording_passes_rerun_verify(quickstart_run, tmp_path):
    rrd, _, _ = quickstart_run
    rerun_cli = Path(sys.executable).parent / "rerun"
    proc = subprocess.run(
        [str(rerun_cli), "rrd", "verify", str(rrd)],
        capture_output=True, text=True, check=False,
        env={**os.environ, "CI": "1", "HOME": str(tmp_path)},
    )
    assert proc.returncode == 0, proc.stderr


def test_quickstart_recording_holds_the_mission(quickstart_run):
    rrd, result_path, _ = quickstart_run
    result = MissionResult.from_dict(json.loads(result_path.read_text()))
    paths = {chunk.entity_path for chunk in RrdReader(rrd).stream()}
    normal = next(r.name for r in result.robots if not r.attacked)
    attacked = next(r.name for r in result.robots if r.attacked)
    expected = [
        "/world/obstacles", "/world/grid", "/maps/true_field", "/log",
        "/comm/meetings/0/links/arrows",
        f"/world/robots/{normal}", f"/world/robots/{normal}/estimate",
        f"/world/plans/{normal}", f"/world/trails/{normal}",
        f"/world/measurements/{normal}", f"/world/measurements/{attacked}/attacked",
        f"/maps/{normal}/mean", f"/maps/{normal}/variance",
        f"/consensus/0/signal/{normal}", f"/consensus/0/length/{normal}",
        f"/metrics/err_signal/{normal}",
    ]
    missing = [p for p in expected if p not in paths]
    assert not missing, f"missing {missing}; have {sorted(paths)}"


def test_same_seed_same_numbers_with_and_without_recording(quickstart_run):
    _, result_path, _ = quickstart_run
    recorded = MissionResult.from_dict(json.loads(result_path.read_text()))
    again = run_mission(load_scenario(QUICKSTART))  # no observer
    assert again.numbers() == recorded.numbers()
    assert again.sim_time > 0
    assert all(r.measurements > 0 for r in again.robots)


def test_resilient_consensus_beats_linear_for_every_normal_robot():
    """paper_n4_f1, physics, seed 1: W-MSR against linear consensus on the same seed."""
    scenario = load_scenario(SCENARIOS / "paper_n4_f1.toml")
    resilient = run_mission(scenario, seed=1, rule="wmsr")
    linear = run_mission(scenario, seed=1, rule="linear")
    assert resilient.attackers == linear.attackers == [0]
    for r, nr in zip(resilient.normal_robots, linear.normal_robots, strict=True):
        assert r.err_signal < nr.err_signal, (r, nr)
        assert r.err_length < nr.err_length, (r, nr)
    assert all(m.robust for m in resilient.meetings)


#: Shipped worlds big enough that a short mission takes minutes (docs/scaling.md).
BIG_WORLDS = {"world_100m"}


@pytest.mark.parametrize(
    "path",
    [pytest.param(p, marks=pytest.mark.slow) if p.stem in BIG_WORLDS else p
     for p in list_scenarios(SCENARIOS)],
    ids=lambda p: p.stem,
)
def test_every_scenario_runs(path):
    """Each shipped scenario runs a short mission (the shortest time per area validation
    accepts, fewer samples)."""
    scenario = load_scenario(path)
    scenario = with_overrides(
        scenario,
        {
            "motion.max_area_time": math.ceil(minimum_area_time(scenario)) + 1.0,
            "planning.meeting_samples": 2,
            "planning.probability_method": "monte_carlo",
            "planning.probability_samples": 500,
        },
    )
    result = run_mission(scenario)
    assert len(result.robots) == scenario.team.n
    assert len(result.meetings) == scenario.planning.areas
    assert result.sim_time > 0


@pytest.mark.parametrize(("name", "fragment"), sorted(MALFORMED_CASES.items()))
def test_run_rejects_malformed_scenario_with_exit_2(name, fragment, capsys, tmp_path):
    out = tmp_path / "never.rrd"
    code = cli.main(["run", str(MALFORMED / name), "--out", str(out)])
    stderr = capsys.readouterr().err
    assert code == cli.EXIT_USAGE
    assert re.search(fragment, stderr), stderr
    assert "Traceback" not in stderr
    assert not out.exists()


def test_run_rejects_bad_arguments(capsys, tmp_path):
    assert cli.main(["run", str(QUICKSTART), "--seed", "-3", "--no-record"]) == cli.EXIT_USAGE
    assert "--seed must be a non-negative integer" in capsys.readouterr().err
    assert cli.main(["run", str(QUICKSTART), "--out", str(tmp_path / "x.txt")]) == 2
    assert "--out must name a .rrd file" in capsys.readouterr().err
    assert cli.main(["run", str(tmp_path / "missing.toml")]) == cli.EXIT_USAGE
    assert "missing.toml" in capsys.readouterr().err


def test_view_tells_how_to_open_a_recording_without_a_display(quickstart_run, capsys,
                                                              monkeypatch):
    rrd, _, _ = quickstart_run
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert cli.main(["view", str(rrd)]) == 0
    out = capsys.readouterr().out
    assert "--web-viewer" in out
    assert "127.0.0.1" in out
    assert str(rrd) in out
