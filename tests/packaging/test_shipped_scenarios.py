"""The shipped scenarios, by name: the registry, the name resolution and ``rmipp scenarios``."""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest

from rmipp import scenarios as shipped
from rmipp.sim.commands import cli
from rmipp.sim.mission.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[2]


def test_registry_is_the_files_in_the_scenarios_folder():
    on_disk = sorted(p.stem for p in (ROOT / "scenarios").glob("*.toml"))
    assert shipped.names() == on_disk
    assert {"quickstart", "paper_n4_f1", "paper_n5_f1", "paper_n6_f1", "paper_n6_f2",
            "paper_n7_f2", "walls"} <= set(on_disk)


@pytest.mark.parametrize("name", shipped.names())
def test_every_shipped_scenario_loads_and_describes_itself(name):
    path = shipped.path(name)
    assert path == shipped.path(f"{name}.toml")
    scenario = load_scenario(path)
    assert scenario.name == name  # the file name is the scenario's name
    with path.open("rb") as handle:
        assert shipped.description(name) == tomllib.load(handle)["description"] != ""


def test_resolve_prefers_an_existing_path(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert shipped.resolve("quickstart") == shipped.path("quickstart")
    local = tmp_path / "quickstart"
    local.write_text('name = "mine"\n')
    assert shipped.resolve("quickstart") == Path("quickstart")  # a file shadows the name


@pytest.mark.parametrize("bad", ["quickstrat", "", "../scenarios/quickstart", "nope.toml"])
def test_unknown_name_lists_the_shipped_ones(bad):
    with pytest.raises(ValueError, match="neither a scenario file nor a shipped scenario") as info:
        shipped.path(bad)
    assert "paper_n4_f1" in str(info.value)


def test_typo_gets_a_suggestion():
    with pytest.raises(ValueError, match="did you mean 'quickstart'"):
        shipped.resolve("quickstrat")


def test_cli_lists_and_shows(capsys):
    assert cli.main(["scenarios"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [line.split()[0] for line in lines] == shipped.names()
    assert any("one-minute tour" in line for line in lines)
    assert cli.main(["scenarios", "show", "walls"]) == 0
    assert capsys.readouterr().out == shipped.path("walls").read_text()


@pytest.mark.parametrize("argv", [["scenarios", "show"], ["scenarios", "show", "nope"],
                                  ["scenarios", "list", "extra"], ["run", "nope"],
                                  ["montecarlo", "nope", "--runs", "1"], ["validate", "nope"]])
def test_cli_bad_names_exit_2(argv, capsys):
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert "nope" in err or "scenario name" in err or "extra" in err


def test_validate_takes_names(capsys):
    assert cli.main(["validate", "quickstart", "walls"]) == 0
    out = capsys.readouterr().out
    assert out.count("ok ") == 2


def test_every_package_folder_is_listed_for_the_wheel():
    """pyproject lists the packages by hand (package-dir maps the folders under rmipp.*): a
    new sub-package that is not listed would be missing from the wheel."""
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    found = set()
    for name, folder in config["package-dir"].items():
        for init in (ROOT / folder).rglob("__init__.py"):
            rel = init.parent.relative_to(ROOT / folder).parts
            found.add(".".join([name, *rel]))
    assert found == set(config["packages"])
