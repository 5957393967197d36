"""Tests of the scenario loader's limits: safe names, empty and oversized files, bounded problem
lists, numpy values in overrides."""

from __future__ import annotations

import numpy as np
import pytest

from rmipp.sim.mission.scenario import (
    ScenarioError,
    load_scenario,
    parse_scenario,
    with_overrides,
)
from rmipp.sim.mission.scenario.errors import MAX_PROBLEMS
from rmipp.sim.mission.scenario.loading import MAX_ARRAY, MAX_FILE_BYTES

BASE = parse_scenario({})


@pytest.mark.parametrize(
    "name",
    ["", "../../x", "/tmp/x", "a/b", "..", ".hidden", "a..b", "-x", "x" * 101, "a b", "a\\b",
     "a\x00b", "é"],
)
def test_unsafe_names_are_refused(name):
    with pytest.raises(ScenarioError, match=r"^<string>: name: expected a file-name-safe name"):
        parse_scenario({"name": name})


@pytest.mark.parametrize(
    "name", ["quickstart", "paper_n4_f1", "a.b", "run-1+2", "_x", "9", "x" * 100]
)
def test_safe_names_are_accepted(name):
    assert parse_scenario({"name": name}).name == name


def test_an_override_cannot_turn_the_name_into_a_path():
    with pytest.raises(ScenarioError, match=r"name: expected a file-name-safe name"):
        with_overrides(BASE, {"name": "../outside"})


def test_default_name_from_an_unsafe_file_stem_is_made_safe(tmp_path):
    path = tmp_path / "my scenario (2).toml"
    path.write_text("seed = 1\n")
    scenario = load_scenario(path)
    assert scenario.name == "my_scenario__2_"
    assert parse_scenario({"name": scenario.name}).name == scenario.name


@pytest.mark.parametrize("text", ["", "\n\n", "# nothing here\n"])
def test_an_empty_file_is_refused_not_run_with_defaults(tmp_path, text):
    path = tmp_path / "blank.toml"
    path.write_text(text)
    with pytest.raises(ScenarioError, match=r"blank\.toml: the file sets nothing"):
        load_scenario(path)


def test_a_file_that_only_names_itself_is_accepted(tmp_path):
    path = tmp_path / "named.toml"
    path.write_text('name = "named"\n')
    assert load_scenario(path).name == "named"


def test_an_oversized_file_is_refused_unread(tmp_path):
    path = tmp_path / "huge.toml"
    path.write_text('name = "huge"\n' + "# padding\n" * (MAX_FILE_BYTES // 10 + 1))
    with pytest.raises(ScenarioError, match=r"huge\.toml: the file is larger than 1024 KiB"):
        load_scenario(path)


def test_a_long_array_gives_one_problem_line():
    starts = [[0.5, 0.5]] * 4_000_001
    with pytest.raises(ScenarioError) as info:
        parse_scenario({"team": {"starts": starts}})
    assert info.value.problems == [
        f"team.starts: an array of 4000001 entries; at most {MAX_ARRAY} are allowed"
    ]


def test_deep_nesting_is_refused():
    deep: list = [1.0]
    for _ in range(20):
        deep = [deep]
    with pytest.raises(ScenarioError, match=r"nested deeper than"):
        parse_scenario({"world": {"size": deep}})


def test_problem_lines_are_bounded_with_a_count():
    obstacles = [{"centre": "x", "half_extents": "y"} for _ in range(200)]
    with pytest.raises(ScenarioError) as info:
        parse_scenario({"world": {"obstacles": obstacles}})
    err = info.value
    assert err.count == 400
    assert len(err.problems) == MAX_PROBLEMS + 1
    assert err.problems[-1] == f"... and {400 - MAX_PROBLEMS} more problems"
    assert str(err).startswith("<string>: 400 problems:\n")
    assert len(str(err).splitlines()) == MAX_PROBLEMS + 2


def test_a_few_problems_are_all_shown():
    with pytest.raises(ScenarioError) as info:
        parse_scenario({"seed": -1, "team": {"n": 1}})
    assert info.value.count == 2
    assert len(info.value.problems) == 2
    assert not any(p.startswith("...") for p in info.value.problems)


@pytest.mark.parametrize(
    ("key", "value", "shown"),
    [
        ("motion.noise_scale", np.float64(-1.3), "got -1.3"),
        ("team.n", np.float32(2.5), "got float 2.5"),
        ("world.size", np.array([-1.0, 5.0]), "got -1.0"),
        ("attack.injection", (np.float64(4.0), np.float64(2.0)), "got [4, 2]"),
    ],
)
def test_numpy_values_never_show_their_repr(key, value, shown):
    with pytest.raises(ScenarioError) as info:
        with_overrides(BASE, {key: value})
    message = str(info.value)
    assert shown in message, message
    for fragment in ("np.", "float64", "array("):
        assert fragment not in message


def test_numpy_integers_are_integers_in_overrides():
    s = with_overrides(BASE, {"team.n": np.int64(5), "seed": np.int32(3),
                              "motion.noise_scale": np.float64(0.5)})
    assert (s.team.n, s.seed, s.motion.noise_scale) == (5, 3, 0.5)
    assert type(s.team.n) is int
    assert type(s.motion.noise_scale) is float


def test_the_team_limit_mirrors_the_robustness_checks():
    from rmipp.resilience import robustness
    from rmipp.sim.mission.scenario import team

    assert team.MAX_NODES == robustness.MAX_NODES


def test_the_schema_imports_without_numpy():
    import subprocess
    import sys

    probe = "import sys, rmipp.sim.mission.scenario; print('numpy' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
