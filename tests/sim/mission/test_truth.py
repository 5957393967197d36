"""The true field at the free cells, shared by the runs of a seed (sim.mission.truth).

Oracle: the field evaluated directly; the cache must give its bytes, load them without
evaluating the field, and treat a damaged or foreign file as a miss.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from rmipp.sim.mission import cache, truth
from rmipp.sim.mission.scenario import load_scenario, with_overrides
from rmipp.sim.mission.setup import draw_field, world_grid
from rmipp.sim.mission.state import Streams
from rmipp.sim.physics.field import GaussianField

ROOT = Path(__file__).resolve().parents[3]


@pytest.fixture
def setting(tmp_path, monkeypatch):
    monkeypatch.setenv("RMIPP_CACHE", str(tmp_path))
    monkeypatch.setattr(cache, "_OFFLINE_CACHE", {})
    sc = with_overrides(load_scenario(ROOT / "scenarios" / "quickstart.toml"),
                        {"motion.backend": "kinematic"})
    return sc, world_grid(sc), tmp_path


def _evaluations(monkeypatch) -> list[int]:
    calls: list[int] = []
    value = GaussianField.value

    def counting(self, points):
        calls.append(len(points))
        return value(self, points)

    monkeypatch.setattr(GaussianField, "value", counting)
    return calls


def test_the_truth_is_the_field_at_the_free_cells_and_is_loaded_from_disk(setting, monkeypatch):
    sc, grid, directory = setting
    field, _, _ = draw_field(sc, Streams(7))
    expected = field.value(grid.centres[grid.free_indices])
    calls = _evaluations(monkeypatch)
    first = truth.free_truth(sc, 7, field, grid)
    assert first.tobytes() == expected.tobytes()
    assert not first.flags.writeable
    assert len(list(directory.glob("truth-*.npz"))) == 1
    assert len(calls) == 1
    again = truth.free_truth(sc, 7, field, grid)  # in this process
    assert again is first
    cache.clear()  # another process, another configuration of the seed: from disk
    loaded = truth.free_truth(sc, 7, field, grid)
    assert loaded.tobytes() == expected.tobytes()
    assert len(calls) == 1


def test_a_damaged_or_foreign_file_is_recomputed_and_replaced(setting, monkeypatch):
    sc, grid, directory = setting
    field, _, _ = draw_field(sc, Streams(8))
    expected = truth.free_truth(sc, 8, field, grid).tobytes()
    (path,) = directory.glob("truth-*.npz")
    for damage in (b"not a zip file", None):
        if damage is None:  # a file of another key at this name
            np.savez(path, key=np.array("another"), values=np.zeros(3))
        else:
            path.write_bytes(damage)
        cache.clear()
        calls = _evaluations(monkeypatch)
        assert truth.free_truth(sc, 8, field, grid).tobytes() == expected
        assert len(calls) == 1
        monkeypatch.undo()
        monkeypatch.setenv("RMIPP_CACHE", str(directory))
        with np.load(path) as data:
            assert str(data["key"][()]) != "another"


def test_the_key_covers_the_seed_the_field_table_and_the_cells(setting):
    sc, grid, _ = setting
    cells = grid.centres[grid.free_indices]
    key = truth.truth_key(sc, 1, cells)
    assert key == truth.truth_key(sc, 1, cells.copy())
    assert key != truth.truth_key(sc, 2, cells)
    assert key != truth.truth_key(with_overrides(sc, {"field.features": 100}), 1, cells)
    assert key != truth.truth_key(sc, 1, cells[1:])
    # settings the field does not depend on do not change it
    assert key == truth.truth_key(with_overrides(sc, {"team.speed": 0.4}), 1, cells)


def test_without_the_survey_cache_nothing_is_stored(setting):
    sc, grid, directory = setting
    sc = with_overrides(sc, {"survey.cache": False})
    field, _, _ = draw_field(sc, Streams(9))
    truth.free_truth(sc, 9, field, grid)
    assert not list(directory.glob("truth-*.npz"))


def _raster_scenario(folder: Path, values: np.ndarray, crop_shape: str = "[12, 12]"):
    """quickstart on the raster ``values``, saved as ``field.npy`` beside the scenario file."""
    folder.mkdir(parents=True, exist_ok=True)
    np.save(folder / "field.npy", values)
    text = (ROOT / "scenarios" / "quickstart.toml").read_text()
    text = text.replace("[field]\n", "[field]\nsource = \"raster\"\nfile = \"field.npy\"\n"
                        f"crop_shape = {crop_shape}\n")
    text = text.replace("signal = [0.8, 1.2]\nlength = [1.5, 3.0]\n", "")
    text = text.replace('backend = "physics"', 'backend = "kinematic"')
    (folder / "raster.toml").write_text(text)
    return load_scenario(folder / "raster.toml")


def test_a_raster_window_per_seed_is_never_served_another_seeds_truth(setting):
    """Every seed draws its own window: its truth, computed, kept in the process and loaded
    from disk in another order, is always its own window's values at the free cells."""
    _, _, directory = setting
    values = np.random.default_rng(0).standard_normal((30, 30)).cumsum(0).cumsum(1)
    sc = _raster_scenario(directory / "a", values)
    grid = world_grid(sc)
    cells = grid.centres[grid.free_indices]
    seeds = range(5)
    fields = {s: draw_field(sc, Streams(s))[0] for s in seeds}
    assert len({f.crop for f in fields.values()}) >= 4  # the windows differ
    own = {s: fields[s].value(cells) for s in seeds}
    for s in seeds:
        assert truth.free_truth(sc, s, fields[s], grid).tobytes() == own[s].tobytes()
    assert len(list(directory.glob("truth-*.npz"))) == len(seeds)
    cache.clear()
    for s in reversed(seeds):  # from disk
        assert truth.free_truth(sc, s, fields[s], grid).tobytes() == own[s].tobytes()


def test_two_rasters_of_one_name_have_their_own_truth(setting):
    """``file = "field.npy"`` is found beside the scenario file: two folders, two rasters, the
    same scenario tables. Neither the process cache nor the disk may mix them up."""
    _, _, directory = setting
    rng = np.random.default_rng(1)
    first = _raster_scenario(directory / "a", rng.standard_normal((30, 30)), "[30, 30]")
    second = _raster_scenario(directory / "b", rng.standard_normal((30, 30)), "[30, 30]")
    grid = world_grid(first)
    cells = grid.centres[grid.free_indices]
    assert truth.truth_key(first, 0, cells) != truth.truth_key(second, 0, cells)
    for sc in (first, second, first):
        field = draw_field(sc, Streams(0))[0]
        assert truth.free_truth(sc, 0, field, grid).tobytes() == field.value(cells).tobytes()


def test_a_rasters_key_covers_the_world_it_is_stretched_over(setting):
    _, _, directory = setting
    sc = _raster_scenario(directory / "a", np.random.default_rng(2).standard_normal((30, 30)))
    cells = world_grid(sc).centres[world_grid(sc).free_indices]
    # the same free cells (a blocked east column would leave them) in a wider world
    wider = with_overrides(sc, {"world.size": [sc.world.size[0] + 1.0, sc.world.size[1]]})
    assert truth.truth_key(sc, 0, cells) != truth.truth_key(wider, 0, cells)
