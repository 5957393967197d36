"""Tests of ``rmipp validate``."""

from __future__ import annotations

import re

import pytest

from rmipp.sim.commands import cli, validate
from tests.sim.mission.test_scenario import (
    MALFORMED,
    MALFORMED_CASES,
    MULTIPLE_ERRORS,
    SCENARIOS,
    SHIPPED,
)


@pytest.fixture(autouse=True)
def _registered(monkeypatch):
    """Make sure the dispatcher lists the command (whether or not it is registered yet)."""
    if validate.NAME not in cli.COMMANDS:
        monkeypatch.setattr(cli, "COMMANDS", (*cli.COMMANDS, validate.NAME))


def test_module_follows_the_command_convention():
    assert validate.NAME == "validate"
    assert validate.HELP
    assert callable(validate.add_arguments)
    assert callable(validate.run)


def test_good_files_print_ok_and_exit_0(capsys):
    paths = [str(SCENARIOS / f"{name}.toml") for name in sorted(SHIPPED)]
    assert cli.main(["validate", *paths]) == 0
    out, err = capsys.readouterr()
    ok_lines = [line for line in out.splitlines() if line.startswith("ok ")]
    assert len(ok_lines) == len(SHIPPED)
    assert err == ""
    assert any("paper_n6_f2" in line and "F = 2" in line for line in ok_lines)


def test_a_directory_means_its_toml_files(capsys):
    assert cli.main(["validate", str(SCENARIOS)]) == 0
    out, _ = capsys.readouterr()
    assert len(out.splitlines()) == len(SHIPPED)


@pytest.mark.parametrize(("name", "fragment"), sorted(MALFORMED_CASES.items()))
def test_bad_file_exits_2_with_the_message_on_stderr(name, fragment, capsys):
    path = MALFORMED / name
    assert cli.main(["validate", str(path)]) == 2
    out, err = capsys.readouterr()
    assert out == ""
    assert re.search(fragment, err), err
    problem_lines = [line for line in err.splitlines() if line.startswith(f"{path}: ")]
    assert problem_lines  # each problem on its own line, prefixed by the file


def test_every_problem_of_every_file_is_printed(capsys):
    good = SCENARIOS / "quickstart.toml"
    multi = MALFORMED / "multiple_errors.toml"
    typo = MALFORMED / "typo_key.toml"
    assert cli.main(["validate", str(multi), str(good), str(typo)]) == 2
    out, err = capsys.readouterr()
    assert out.splitlines() == [line for line in out.splitlines() if line.startswith("ok ")]
    assert f"ok {good}" in out
    multi_lines = [line for line in err.splitlines() if line.startswith(f"{multi}: ")]
    assert len(multi_lines) == len(MULTIPLE_ERRORS)
    for fragment in MULTIPLE_ERRORS:
        assert any(re.search(fragment, line) for line in multi_lines), fragment
    assert any(line.startswith(f"{typo}: radio.shadowing_sd") for line in err.splitlines())
    assert "2 bad scenario files" in err


def test_missing_file_is_reported_not_raised(tmp_path, capsys):
    missing = tmp_path / "nope.toml"
    assert cli.main(["validate", str(missing), str(SCENARIOS / "walls.toml")]) == 2
    out, err = capsys.readouterr()
    assert f"{missing}: cannot read" in err
    assert "ok " in out


def test_empty_directory_is_bad(tmp_path, capsys):
    assert cli.main(["validate", str(tmp_path)]) == 2
    assert "no .toml scenario files" in capsys.readouterr().err


def test_problem_output_is_bounded_then_counted(tmp_path, capsys):
    path = tmp_path / "many.toml"
    path.write_text("".join(
        f"[[world.obstacles]]\ncentre = 'c{i}'\nhalf_extents = 'h{i}'\n" for i in range(300)
    ))
    assert cli.main(["validate", str(path)]) == 2
    _, err = capsys.readouterr()
    lines = [line for line in err.splitlines() if line.startswith(f"{path}: ")]
    assert 10 <= len(lines) <= 40
    assert lines[-1] == f"{path}: ... and {600 - len(lines) + 1} more problems"


def test_a_huge_list_is_one_line(tmp_path, capsys):
    path = tmp_path / "long.toml"
    path.write_text("[team]\nstarts = [" + "1," * 400_000 + "]\n")
    assert cli.main(["validate", str(path)]) == 2
    _, err = capsys.readouterr()
    assert err.splitlines() == [
        f"{path}: team.starts: an array of 400000 entries; at most 1000 are allowed",
        "1 bad scenario file",
    ]
