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
