"""``[field] source = "raster"`` in a scenario and a mission: the checks, the file's place, the
window per seed, the reference hyperparameters (the full-field fit, named in the record)."""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest

from rmipp.sim.mission.field_source import draw_truth, moment_start, raster_field
from rmipp.sim.mission.loop import run_mission
from rmipp.sim.mission.scenario import (
    ScenarioError,
    load_scenario,
    parse_scenario,
    scenario_to_dict,
    with_overrides,
)
from rmipp.sim.mission.state import Streams
from rmipp.sim.physics.field import GaussianField

ROOT = Path(__file__).resolve().parents[3]


def _raster(tmp_path: Path, rows: int = 30, cols: int = 30) -> Path:
    rng = np.random.default_rng(5)
    xs = np.linspace(0, 4 * np.pi, cols)
    values = np.sin(xs)[None, :] * np.cos(xs[:rows])[:, None] + 0.1 * rng.standard_normal(
        (rows, cols))
    path = tmp_path / "field.csv"
    np.savetxt(path, values, delimiter=",")
    return path


def _scenario(tmp_path: Path, **field) -> str:
    path = _raster(tmp_path)
    text = (ROOT / "scenarios" / "quickstart.toml").read_text()
    text = text.replace("[field]\n", "[field]\nsource = \"raster\"\nfile = \"field.csv\"\n"
                        + "".join(f"{k} = {v}\n" for k, v in field.items()))
    text = text.replace("signal = [0.8, 1.2]\nlength = [1.5, 3.0]\n", "")
    target = path.parent / "raster_quick.toml"
    target.write_text(text.replace('backend = "physics"', 'backend = "kinematic"'))
    return str(target)


def test_the_file_is_found_beside_the_scenario_and_the_scenario_round_trips(tmp_path):
    sc = load_scenario(_scenario(tmp_path, crop_shape="[12, 12]"))
    assert sc.field.is_raster
    assert sc.field.file == "field.csv"
    again = with_overrides(sc, {"seed": 3})
    assert again.field == sc.field
    assert "signal" in scenario_to_dict(sc)["field"]  # the GP keys keep their defaults


def test_every_seed_sees_its_own_window_deterministically(tmp_path):
    sc = load_scenario(_scenario(tmp_path, crop_shape="[12, 12]"))
    crops = []
    for seed in range(6):
        f1, s, length = draw_truth(sc, np.random.default_rng(Streams(seed).root("field")))
        f2, _, _ = draw_truth(sc, np.random.default_rng(Streams(seed).root("field")))
        assert math.isnan(s)
        assert math.isnan(length)
        assert f1.crop == f2.crop
        np.testing.assert_array_equal(f1.cells, f2.cells)
        crops.append(f1.crop)
    assert len(set(crops)) >= 5
    assert all(c[2:] == (12, 12) and c[0] + 12 <= 30 and c[1] + 12 <= 30 for c in crops)


def test_gp_fields_are_drawn_as_before():
    sc = load_scenario(ROOT / "scenarios" / "paper_n4_f1.toml")
    rng = np.random.default_rng(Streams(4).root("field"))
    field, s, length = draw_truth(sc, rng)
    ref_rng = np.random.default_rng(Streams(4).root("field"))
    rs, rl = sc.field.draw(ref_rng)
    ref = GaussianField(rs, rl, rng=ref_rng, n_features=sc.field.features)
    assert (s, length) == (rs, rl)
    pts = np.random.default_rng(0).uniform(0, 25, (50, 2))
    np.testing.assert_array_equal(field.value(pts), ref.value(pts))


def test_a_raster_mission_scores_against_the_full_field_fit(tmp_path, monkeypatch):
    monkeypatch.setenv("RMIPP_CACHE", str(tmp_path / "cache"))
    sc = load_scenario(_scenario(tmp_path, crop_shape="[12, 12]", std="0.8"))
    result = run_mission(sc, seed=1)
    data = result.to_dict()
    assert data["reference_hyperparameters"] == "full_field_fit"
    assert len(data["field_crop"]) == 4
    assert result.true_signal == result.oracle_signal
    assert result.true_length == result.oracle_length
    for robot in result.robots:
        assert robot.err_signal == pytest.approx(robot.err_signal_oracle)
    # the window's values are what the sensor measured: standardised to std 0.8
    field = raster_field(sc, np.random.default_rng(Streams(1).root("field")))
    assert list(field.crop) == data["field_crop"]
    assert field.cells.std() == pytest.approx(0.8)


def test_gp_records_name_the_drawn_hyperparameters(tmp_path, monkeypatch):
    monkeypatch.setenv("RMIPP_CACHE", str(tmp_path / "cache"))
    sc = with_overrides(load_scenario(ROOT / "scenarios" / "quickstart.toml"),
                        {"motion.backend": "kinematic"})
    result = run_mission(sc, seed=1)
    assert result.reference_hyperparameters == "drawn"
    data = result.to_dict()
    assert "reference_hyperparameters" not in data  # the record is as before
    assert "field_crop" not in data


@pytest.mark.parametrize(
    ("field", "message"),
    [
        ({"file": '"field.csv"'}, "field.file: set only with field.source = 'raster'"),
        ({"source": '"raster"'}, "field.file: missing: a raster field needs a file"),
        ({"source": '"raster"', "file": '"nope.npy"'}, "field.file: raster file .* does not"),
        ({"source": '"raster"', "file": '"field.csv"', "crop": "[20, 20, 20, 20]"},
         r"field.crop: crop .* must lie inside the 30 x 30 raster"),
        ({"source": '"raster"', "file": '"field.csv"', "crop_shape": "[40, 10]"},
         "field.crop_shape: a 40 x 10 window does not fit the 30 x 30 raster"),
        ({"source": '"raster"', "file": '"field.csv"', "crop_shape": "[4, 4]",
          "crop": "[0, 0, 4, 4]"}, "field.crop_shape: give field.crop .* not both"),
        ({"source": '"raster"', "file": '"field.csv"', "crop": "[0, 0, 3, 3]",
          "interpolation": '"cubic"'}, "field.interpolation: 'cubic' needs a window of at "
                                       "least 4 x 4"),
        ({"source": '"raster"', "file": '"field.csv"', "std": "0"},
         r"field.std: expected a number > 0"),
    ],
)
def test_bad_raster_settings_are_refused(tmp_path, field, message):
    _raster(tmp_path)
    text = "[field]\n" + "".join(f"{k} = {v}\n" for k, v in field.items())
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ScenarioError, match=message):
        load_scenario(path)


def test_the_shipped_raster_scenario_loads_from_anywhere(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    sc = load_scenario(ROOT / "scenarios" / "raster_terrain.toml")
    sc = parse_scenario(scenario_to_dict(sc))  # no file behind it: found among the shipped
    field = raster_field(sc, np.random.default_rng(0))
    assert field.cells.shape == (40, 40)


def test_the_shipped_raster_is_what_its_script_writes():
    spec = importlib.util.spec_from_file_location("make_terrain",
                                                  ROOT / "scripts" / "make_terrain_raster.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    shipped = np.load(ROOT / "scenarios" / "data" / "fractal_terrain.npz")["elevation"]
    np.testing.assert_allclose(module.terrain(), shipped, rtol=1e-6)


def test_moment_start_recovers_the_length_of_an_se_field():
    # Monte Carlo over GP samples: the lag-one moment estimate of l is close to the truth
    # (its spread over 20 fields of 60 x 60 cells is a few per cent)
    xs = (np.arange(60) + 0.5)
    centres = np.stack(np.meshgrid(xs, xs), axis=-1).reshape(-1, 2)
    estimates = []
    for seed in range(20):
        f = GaussianField(1.3, 3.0, seed=seed)
        s, length = moment_start(f.value(centres).reshape(60, 60), 1.0)
        estimates.append((s, length))
    s_hat, l_hat = np.mean(estimates, axis=0)
    assert l_hat == pytest.approx(3.0, rel=0.05)
    assert s_hat == pytest.approx(1.3, rel=0.15)
    with pytest.raises(ValueError, match="constant field"):
        moment_start(np.ones((4, 4)), 1.0)
