"""Offline products built once and handed to other processes give the same missions."""

from __future__ import annotations

import pickle
from pathlib import Path

import numpy as np
import pytest

from rmipp.planning.gp import se_kernel, se_kernel_from_sqdist, squared_distances
from rmipp.sim.mission import cache, setup
from rmipp.sim.mission.loop import run_mission
from rmipp.sim.mission.scenario import load_scenario, with_overrides

ROOT = Path(__file__).resolve().parents[3]


@pytest.fixture
def scenario(tmp_path, monkeypatch):
    monkeypatch.setenv("RMIPP_CACHE", str(tmp_path))
    return with_overrides(
        load_scenario(ROOT / "scenarios" / "quickstart.toml"), {"motion.backend": "kinematic"}
    )


def test_kernel_from_cached_distances_is_bit_identical():
    rng = np.random.default_rng(4)
    x = rng.uniform(0, 25, size=(60, 2))
    d2 = squared_distances(x)
    for signal, length in [(0.7, 2.3), (1.4, 4.9), (1.0, 1.0)]:
        expected = se_kernel(x, x, signal, length)
        assert np.array_equal(se_kernel_from_sqdist(d2, signal, length), expected)
    # an independent oracle: the kernel's definition, point pair by point pair
    k = se_kernel_from_sqdist(d2, 1.3, 2.0)
    i, j = 3, 17
    assert k[i, j] == pytest.approx(1.3**2 * np.exp(-np.sum((x[i] - x[j]) ** 2) / 8.0), rel=1e-14)
    with pytest.raises(ValueError, match="length"):
        se_kernel_from_sqdist(d2, 1.0, 0.0)


def test_preloaded_products_replace_the_build_and_change_no_number(scenario, monkeypatch):
    cache.clear()
    fresh = run_mission(scenario, seed=3).numbers()
    cache.clear()
    items = pickle.loads(pickle.dumps(setup.offline_products(scenario)))  # as a worker gets them
    assert {kind for kind, _ in items} == {"grid", "comm_map", "meetings"}
    cache.clear()
    cache.preload(items)

    def refuse(*args, **kwargs):
        raise AssertionError("the meeting plan was built again")

    monkeypatch.setattr(setup, "select_meetings", refuse)
    assert run_mission(scenario, seed=3).numbers() == fresh
    cache.clear()


def test_the_process_cache_forgets_the_least_recently_used_first(monkeypatch):
    """Against a model: an ordered list where a hit moves the entry to the end."""
    monkeypatch.setattr(cache, "_OFFLINE_CACHE", {})
    monkeypatch.setattr(cache, "_OFFLINE_CACHE_SIZE", 3)
    builds: list[str] = []
    model: list[str] = []
    for key in ["a", "b", "a", "c", "d", "a", "b", "e", "a", "c"]:
        value = cache.offline("kind", key, lambda key=key: builds.append(key) or key.upper())
        assert value == key.upper()
        if key in model:
            model.remove(key)
        model.append(key)
        del model[:-3]
        assert [k for _, k in cache.entries()] == model
    assert builds == ["a", "b", "c", "d", "b", "e", "c"]
