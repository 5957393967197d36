"""``rmipp run`` without papercuts: overrides, default recording names, output checks, roles,
messages printed once, progress of the meeting plan, ``--version``."""

from __future__ import annotations

import logging
import os
import shutil
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from rmipp.sim.commands import cli
from rmipp.sim.commands import run as run_command
from rmipp.sim.commands.outputs import check_directory, check_writable
from rmipp.sim.commands.params import parse_param, parse_setting

ROOT = Path(__file__).resolve().parents[3]
QUICKSTART = ROOT / "scenarios" / "quickstart.toml"


class _Stop(Exception):
    """Raised by the fake mission: the command got as far as starting it."""


@pytest.fixture
def fake_mission(monkeypatch, tmp_path):
    """``run_mission`` replaced: records the scenario and stops before any work."""
    import rmipp.sim.mission.loop as loop

    seen = {}

    def fake(scenario, **kwargs):
        seen["scenario"], seen["kwargs"] = scenario, kwargs
        raise _Stop

    monkeypatch.setattr(loop, "run_mission", fake)
    monkeypatch.setenv("RMIPP_CACHE", str(tmp_path / "cache"))
    return seen


def test_set_goes_through_the_scenario_overrides(fake_mission):
    with pytest.raises(_Stop):
        cli.main(["run", str(QUICKSTART), "--no-record", "--set", "motion.noise_scale=2",
                  "--set", "attack.injection=[3, 5]", "--backend", "kinematic"])
    scenario = fake_mission["scenario"]
    assert scenario.motion.noise_scale == 2
    assert tuple(scenario.attack.injection) == (3, 5)
    assert scenario.motion.backend == "kinematic"


@pytest.mark.parametrize(("argv", "message"), [
    (["--set", "motion.noise_scale=1,2"], "expected one value, got 2"),
    (["--set", "motion.noise_scale"], "expected KEY=V1,V2"),
    (["--set", "motion.nosie_scale=1"], "--set motion.nosie_scale=1"),
    (["--set", "motion.noise_scale=1", "--set", "motion.noise_scale=2"], "given twice"),
])
def test_bad_set_is_one_line_and_exit_2(fake_mission, capsys, argv, message):
    assert cli.main(["run", str(QUICKSTART), "--no-record", *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert message in err
    assert "scenario" not in fake_mission  # refused before the mission


def test_set_and_param_share_one_syntax():
    for text in ("motion.noise_scale=0.5", "attack.injection=[2,4]", "consensus.rule=linear",
                 "survey.cache=false"):
        key, [value] = parse_param(text)
        assert parse_setting(text) == (key, value)


def test_default_recording_is_named_after_the_file_and_never_replaces_another(
        fake_mission, tmp_path, monkeypatch, capsys):
    from rmipp.sim.mission.recording import RerunRecorder

    monkeypatch.chdir(tmp_path)
    mine = tmp_path / "mine.toml"
    shutil.copy(QUICKSTART, mine)
    path, prefix = run_command.default_recording(mine, 1)
    assert path == Path("runs") / "mine-1.rrd"
    assert prefix.startswith("mine-1-")
    # A recording of quickstart (the shipped file) is not touched by mine.toml ...
    other, other_prefix = run_command.default_recording(QUICKSTART, 1)
    assert other == Path("runs") / "quickstart-1.rrd"
    assert other_prefix != prefix
    # ... and a file of the same stem elsewhere does not replace mine's without --force.
    (tmp_path / "runs").mkdir()
    with RerunRecorder(path, recording_id=f"{other_prefix}wmsr", blueprint=False):
        pass
    twin = tmp_path / "elsewhere" / "mine.toml"
    twin.parent.mkdir()
    shutil.copy(QUICKSTART, twin)
    assert cli.main(["run", str(twin)]) == 2
    assert "holds the recording of another scenario file" in capsys.readouterr().err
    assert "scenario" not in fake_mission
    with pytest.raises(_Stop):
        cli.main(["run", str(twin), "--force"])
    # The same file may replace its own recording.
    with RerunRecorder(path, recording_id=f"{prefix}wmsr", blueprint=False):
        pass
    fake_mission.clear()
    with pytest.raises(_Stop):
        cli.main(["run", str(mine)])
    assert fake_mission["kwargs"]["observer"].path == path


@pytest.mark.skipif(not Path("/proc/self").exists(), reason="needs /proc")
def test_a_folder_that_refuses_files_is_found_before_the_mission(fake_mission, tmp_path,
                                                                capsys):
    with pytest.raises(ValueError, match="cannot write there"):
        check_writable(Path("/proc/r.json"), "--json")
    with pytest.raises(ValueError, match="cannot write there"):
        check_directory(Path("/proc/cache"), "--out")
    code = cli.main(["run", str(QUICKSTART), "--no-record", "--json", "/proc/r.json"])
    assert code == 2
    assert "--json /proc/r.json: cannot write there" in capsys.readouterr().err
    assert "scenario" not in fake_mission
    check_writable(tmp_path / "new" / "r.json", "--json")
    assert not (tmp_path / "new").exists()  # the probe creates no folder
    assert list(tmp_path.iterdir()) == []  # and leaves no file


def _robot(name, attacked=False, stuck=0, tracking=0.25, parked=0):
    return SimpleNamespace(name=name, attacked=attacked, signal=1.0, length=2.0, err_signal=0.1,
                           err_length=0.2, err_field=0.3, rmse=0.4, path_length=10.0,
                           tracking_error=tracking, localization_error=0.5, stuck=stuck,
                           parked=parked)


def test_failed_and_stuck_robots_are_labelled():
    result = SimpleNamespace(
        scenario="s", seed=1, rule="wmsr", backend="kinematic", n=3, F=1, true_signal=1.0,
        true_length=2.0, meetings=[], timings={},
        robots=[_robot("robot0", attacked=True, parked=1), _robot("robot1", stuck=2),
                _robot("robot2", tracking=1.924)],
        faults=[{"kind": "failure", "robot": 2, "t": 15.0, "position": [0, 0]}],
        summary={"err_signal": 0.1, "err_length": 0.2, "err_field": 0.3},
    )
    assert run_command.robot_roles(result) == ["ATTACKED, parked x1", "normal, stuck x2",
                                               "normal, failed 15s"]
    rows = {line.split()[0]: line for line in run_command.format_summary(result).splitlines()
            if line.startswith("robot")}
    assert "1.924" not in rows["robot2"]  # a stopped robot's tracking error is not shown
    assert rows["robot2"].split()[-2:] == ["-", "-"]
    assert "0.250" in rows["robot1"]


def _cli(*argv: str, env: dict | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "rmipp.sim.commands.cli", *argv],
                          capture_output=True, text=True, timeout=600, check=False,
                          env={**os.environ, **(env or {})}, cwd=ROOT)


def test_every_warning_is_printed_once(tmp_path):
    res = _cli("run", "fault_robot_failure", "--backend", "kinematic", "--no-record",
               env={"RMIPP_CACHE": str(tmp_path)})
    assert res.returncode == 0, res.stderr
    lines = [li for li in res.stderr.splitlines() if "robot3 failed at t" in li]
    assert len(lines) == 1, res.stderr
    assert "WARNING" in lines[0]  # the level stays visible
    assert "normal, failed 15s" in res.stdout
    quiet = _cli("run", "fault_robot_failure", "--backend", "kinematic", "--no-record",
                 "--no-progress", env={"RMIPP_CACHE": str(tmp_path)})
    assert len([li for li in quiet.stderr.splitlines() if "robot3 failed at t" in li]) == 1


def test_the_meeting_plan_reports_its_progress():
    from rmipp.planning.grid import Grid
    from rmipp.planning.meetings import select_meetings

    def links(a, b):
        d = np.linalg.norm(np.asarray(a)[:, None] - np.asarray(b)[None], axis=2)
        return 0.9 * np.exp(-d / 8.0)

    seen = []
    root = logging.getLogger()
    before = [h for h in root.handlers]
    with run_command._plan_progress(lambda done, total: seen.append((done, total)),
                                    verbose=False):
        select_meetings(Grid(8, 6, 1.0, (0.0, 0.0)), links, n=3, F=1, m=2, f=4, samples=2,
                        seed=1, method="exact", rounds=False)
    assert seen == [(k, 4) for k in range(1, 5)]
    assert root.handlers == before
    assert logging.getLogger("rmipp.planning.meetings").level == logging.NOTSET  # restored


def test_version_and_help_load_no_command_module():
    version = _cli("--version")
    assert version.returncode == 0
    assert version.stdout.startswith("rmipp ")
    probe = ("import sys\n"
             "from rmipp.sim.commands.cli import main\n"
             "try:\n    main(['--help'])\nexcept SystemExit:\n    pass\n"
             "print(sorted(m for m in sys.modules if m.startswith('rmipp.sim.commands.')))")
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                         check=True).stdout.strip().splitlines()[-1]
    assert out == "['rmipp.sim.commands.cli', 'rmipp.sim.commands.outputs']"


def test_listed_helps_are_the_modules_own():
    import importlib

    for name, text in cli.COMMANDS.items():
        module = importlib.import_module(f"rmipp.sim.commands.{name}")
        assert name == module.NAME
        assert text == module.HELP, name
