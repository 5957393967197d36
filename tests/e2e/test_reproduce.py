"""End to end: ``rmipp reproduce`` writes both tables and the figures; ``rmipp sweep`` too."""

from __future__ import annotations

import json
import re
from pathlib import Path

import matplotlib.image
import pytest

from rmipp.sim.commands import cli as rmipp_cli
from rmipp.sim.commands.sweep import grid_points, parse_param, parse_value, point_directory
from rmipp.sim.experiments.readings import READINGS
from rmipp.sim.experiments.tables import parse_markdown_tables, read_csv

ROOT = Path(__file__).resolve().parents[2]
QUICKSTART = (ROOT / "scenarios" / "quickstart.toml").read_text()
FAST_BACKEND = {"motion.backend": "kinematic"}
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.fixture
def cli(monkeypatch, tmp_path_factory):
    assert {"montecarlo", "reproduce", "sweep"} <= set(rmipp_cli.COMMANDS)
    monkeypatch.setenv("RMIPP_CACHE", str(tmp_path_factory.mktemp("cache")))
    return rmipp_cli.main


def small_copy(name: str, n: int) -> str:
    """quickstart (12 x 12 m, 2 areas) under a paper configuration's name."""
    text = re.sub(r'(?m)^name = ".*"$', f'name = "{name}"', QUICKSTART)
    return re.sub(r"(?m)^n = 4$", f"n = {n}", text)


def check_png(path: Path) -> None:
    data = path.read_bytes()
    assert data.startswith(PNG_MAGIC), path
    image = matplotlib.image.imread(path)
    assert image.shape[0] > 100
    assert image.shape[1] > 100


def check_reproduction(out: Path, configurations: list[str]) -> None:
    text = (out / "tables.md").read_text()
    tables = parse_markdown_tables(text)
    assert len(tables) == 4
    one, two, extra, readings = tables
    assert readings[0][-2:] == ["NR/R ours", "NR/R paper"]
    assert [row[1] for row in readings[1:11]] == [label for label, _ in READINGS.values()]
    assert len(read_csv(out / "readings.csv")) == len(READINGS) * len(configurations)
    assert [row[1] for row in extra[1:8]] == [
        "err(s_k) vs full-field fit", "err(l_k) vs full-field fit", "err(s_k) / s_k",
        "err(l_k) / l_k", "RMSE(y)", "SMSE(y)", "NLPD(y)",
    ]
    assert "not informative" in text  # 2 runs
    assert one[0][:3] == ["configuration", "metric", "R (ours)"]
    assert [row[0] for row in one[1:]] == [c for c in configurations for _ in range(3)]
    assert [row[1] for row in one[1:4]] == ["err(s_k)", "err(l_k)", "err(y)"]
    assert [row[1] for row in two[1:3]] == ["P_r", "#_t"]
    assert one[1][3] in ("0.072", "0.0135")  # the paper's R value of n4/n5
    t1 = read_csv(out / "table1.csv")
    t2 = read_csv(out / "table2.csv")
    assert len(t1) == 3 * len(configurations)
    assert len(t2) == 2 * len(configurations)
    assert {r["R_n"] for r in t1} == {2}
    assert all(r["R_mean"] >= 0 for r in t1)
    assert all(0.0 <= r["best_mean"] <= 1.0 for r in t2 if r["metric"] == "probability")
    for name in ("table1.png", "table2.png", "fig6.png"):
        check_png(out / name)
    for config in configurations:
        assert (out / config / "results.jsonl").is_file()


def test_reproduce_on_two_small_configurations(cli, tmp_path, capsys):
    scenarios = tmp_path / "scenarios"
    scenarios.mkdir()
    (scenarios / "paper_n4_f1.toml").write_text(small_copy("paper_n4_f1", 4))
    (scenarios / "paper_n5_f1.toml").write_text(small_copy("paper_n5_f1", 5))
    (scenarios / "other.toml").write_text(small_copy("other", 4))  # not a paper configuration
    out = tmp_path / "out"
    args = ["reproduce", "--runs", "2", "--scenarios", str(scenarios), "--out", str(out)]
    code = cli([*args, "--workers", "1", "--no-progress"])
    assert code == 0
    printed = capsys.readouterr().out
    assert "Table I" in printed
    assert "Table II" in printed
    check_reproduction(out, ["paper_n4_f1", "paper_n5_f1"])
    assert not (out / "other").exists()
    # Resuming a finished reproduction runs nothing and writes the same tables.
    before = (out / "tables.md").read_text()
    assert cli([*args, "--resume", "--no-figures", "--no-progress"]) == 0
    assert (out / "tables.md").read_text() == before


def test_reproduce_without_paper_scenarios_is_exit_2(cli, tmp_path, capsys):
    code = cli(["reproduce", "--scenarios", str(tmp_path), "--out", str(tmp_path / "o")])
    assert code == 2
    assert "no paper_*.toml" in capsys.readouterr().err


def test_reproduce_all_five_paper_configurations(cli, tmp_path):
    """``rmipp reproduce --runs 2``: the five paper configurations end to end (about 2 min)."""
    out = tmp_path / "out"
    assert cli(["reproduce", "--runs", "2", "--out", str(out), "--no-progress"]) == 0
    check_reproduction(
        out, ["paper_n4_f1", "paper_n5_f1", "paper_n6_f1", "paper_n6_f2", "paper_n7_f2"]
    )


# ------------------------------------------------------------------------------ sweep
def test_sweep_end_to_end(cli, tmp_path, capsys):
    scenario = tmp_path / "quick.toml"
    scenario.write_text(QUICKSTART)
    out = tmp_path / "sweep"
    code = cli(
        [
            "sweep",
            str(scenario),
            "--param",
            "motion.noise_scale=0,3",
            "--runs",
            "2",
            "--workers",
            "1",
            "--backend",
            "kinematic",
            "--out",
            str(out),
            "--no-progress",
        ]
    )
    assert code == 0
    rows = read_csv(out / "summary.csv")
    assert [(r["motion.noise_scale"], r["rule"]) for r in rows] == [
        (0, "linear"),
        (0, "wmsr"),
        (3, "linear"),
        (3, "wmsr"),
    ]
    assert all(r["runs"] == 2 for r in rows)
    # More odometry noise, larger localization error (same seeds, same fields).
    assert rows[2]["localization_error_mean"] > rows[0]["localization_error_mean"]
    assert (out / "motion.noise_scale=0" / "results.jsonl").is_file()
    assert (out / "motion.noise_scale=3" / "results.jsonl").is_file()
    check_png(out / "sweep.png")
    tables = parse_markdown_tables((out / "summary.md").read_text())
    assert len(tables[0]) == 1 + 4
    assert "Sweep of quickstart" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("param", "match"),
    [
        ("motion.noise_scal=0,1", "motion.noise_scal.*unknown key"),
        ("motion.noise_scale=0,-1", "motion.noise_scale"),
        ("motion.noise_scale", "expected KEY=V1,V2"),
        ("motion.noise_scale=[1],2", "motion.noise_scale: expected a number"),
        ("attack.injection=[[1]]", "not a scalar"),
    ],
)
def test_sweep_bad_parameters_are_exit_2(cli, tmp_path, capsys, param, match):
    scenario = tmp_path / "quick.toml"
    scenario.write_text(QUICKSTART)
    code = cli(["sweep", str(scenario), "--param", param, "--runs", "1", "--out", str(tmp_path)])
    assert code == 2
    err = capsys.readouterr().err
    assert re.search(match, err), err
    assert not (tmp_path / "summary.csv").exists()


def test_sweep_value_parsing():
    assert parse_value("0.5") == 0.5
    assert parse_value("2") == 2
    assert parse_value("true") is True
    assert parse_value('"ekf"') == "ekf"
    assert parse_value("kinematic") == "kinematic"
    assert parse_param("motion.backend=physics,kinematic") == (
        "motion.backend",
        ["physics", "kinematic"],
    )
    with pytest.raises(ValueError, match="repeated values"):
        parse_param("a.b=1,1")
    points = grid_points([("a.x", [1, 2]), ("b.y", [True, False])])
    assert points == [
        {"a.x": 1, "b.y": True},
        {"a.x": 1, "b.y": False},
        {"a.x": 2, "b.y": True},
        {"a.x": 2, "b.y": False},
    ]
    assert point_directory(points[0]) == "a.x=1__b.y=True"
    with pytest.raises(ValueError, match="given twice"):
        grid_points([("a.x", [1]), ("a.x", [2])])


def test_fig6_initial_map_matches_an_independent_computation(tmp_path, monkeypatch):
    """The mission's first map equals the prior GP conditioned on the pilot readings alone."""
    import numpy as np

    from rmipp.sim.experiments.figures import fig6_data, initial_knowledge, plot_fig6
    from rmipp.sim.mission.scenario import load_scenario, with_overrides

    monkeypatch.setenv("RMIPP_CACHE", str(tmp_path / "cache"))
    sc = with_overrides(load_scenario(ROOT / "scenarios" / "quickstart.toml"), FAST_BACKEND)
    data = fig6_data(sc, seed=3)
    assert data.robot == 1  # robot 0 is the attacker
    np.testing.assert_allclose(data.initial, initial_knowledge(sc, 3, 1), rtol=1e-12, atol=1e-12)
    assert data.true_field.shape == data.resilient.shape == data.non_resilient.shape
    # What the robots learned is closer to the truth than what they started with.
    start = np.abs(data.initial - data.true_field).mean()
    assert np.abs(data.resilient - data.true_field).mean() < start
    check_png(plot_fig6(data, tmp_path / "fig6.png"))


def test_reproduce_over_generated_worlds(cli, tmp_path, capsys):
    """``--worlds 2 --runs 3``: two small configurations, each in two generated worlds."""
    from rmipp.sim.experiments.worlds import split_world
    from rmipp.sim.mission.scenario import load_scenario

    scenarios = tmp_path / "scenarios"
    scenarios.mkdir()
    (scenarios / "paper_n4_f1.toml").write_text(small_copy("paper_n4_f1", 4))
    (scenarios / "paper_n5_f1.toml").write_text(small_copy("paper_n5_f1", 5))
    out = tmp_path / "out"
    args = ["reproduce", "--runs", "3", "--worlds", "2", "--scenarios", str(scenarios),
            "--out", str(out), "--workers", "1", "--no-progress"]
    assert cli(args) == 0
    assert "Tables I and II over generated worlds" in capsys.readouterr().out
    dirs = sorted(p.name for p in out.iterdir() if p.is_dir())
    assert dirs == ["paper_n4_f1+w0", "paper_n4_f1+w1", "paper_n5_f1+w0", "paper_n5_f1+w1"]
    # every world its own obstacles
    worlds = [load_scenario(scenarios / "paper_n4_f1.toml")]
    obstacles = set()
    for d in dirs[:2]:
        lines = [json.loads(x) for x in (out / d / "results.jsonl").read_text().splitlines()]
        assert {split_world(x["scenario"]) for x in lines} == {split_world(d)}
        assert len(lines) == 6
        manifest = json.loads((out / d / "manifest.json").read_text())
        world = manifest["scenario"]["world"]
        assert world["generator"] == "blocks"
        obstacles.add(world["generator_seed"])
    assert obstacles == {0, 1}
    assert worlds[0].world.obstacles  # the configuration's own world is not used
    rows = read_csv(out / "worlds.csv")
    assert {r["configuration"] for r in rows} == {"paper_n4_f1", "paper_n5_f1"}
    err = [r for r in rows if r["metric"] == "err_field" and r["quantity"] == "NR - R"]
    assert all(r["worlds"] == 2 and r["seeds"] == 6 for r in err)
    assert all(0 <= r["verdict_holds"] <= 2 for r in err)
    (table,) = parse_markdown_tables((out / "worlds.md").read_text())
    assert table[0][3] == "mean over worlds [two-level 95 %]"
