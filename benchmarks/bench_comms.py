"""Communication GPs for every location of the paper's 25 x 25 grid (625 cells, 1 m each).

Target: a full build (pilot survey, shared hyperparameter fit, 625 GP solves and predictions)
under 10 s, with an analytic obstacle counter and with a PyBullet World; rebuilding the same
world is a cache hit (memory, or disk with ``cache_dir``). The mean absolute error against the
true radio is recorded in ``extra_info`` and printed.

Run: ``.venv/bin/python -m pytest benchmarks/bench_comms.py --benchmark-enable -p no:cacheprovider
-s``.
"""

from __future__ import annotations

import numpy as np
import pytest
from tests.sim.test_comms import box_counter

from rmipp.sim.physics.comms import CommunicationMap, RadioModel, clear_memory_cache
from rmipp.sim.physics.world import Box, World, obstacle_mask

SIDE = 25
BOXES = (
    Box(centre=(8.5, 8.0), half_extents=(0.5, 8.0), height=2.0),
    Box(centre=(16.5, 17.0), half_extents=(0.5, 8.0), height=2.0),
    Box(centre=(12.5, 12.5), half_extents=(2.0, 0.5), height=2.0),
)


def _centres() -> np.ndarray:
    xs, ys = np.meshgrid(np.arange(SIDE) + 0.5, np.arange(SIDE) + 0.5)
    return np.column_stack([xs.ravel(), ys.ravel()])


def _analytic():
    rects = [
        (np.subtract(b.centre, b.half_extents), np.add(b.centre, b.half_extents)) for b in BOXES
    ]
    return box_counter(rects)


@pytest.fixture(scope="module")
def world():
    w = World(BOXES, size=(SIDE, SIDE))
    yield w
    w.close()


@pytest.fixture(scope="module")
def setting():
    centres = _centres()
    free = ~obstacle_mask(centres, BOXES)
    return centres, free, RadioModel()


def _report(benchmark, cmap, true, label):
    mae = cmap.mean_absolute_error(true)
    benchmark.extra_info["mae"] = round(mae, 4)
    benchmark.extra_info["hyper"] = repr(cmap.hyper)
    print(f"\n{label}: MAE vs true radio = {mae:.4f}, shared hyper {cmap.hyper}")
    return mae


@pytest.mark.parametrize("counter", ["analytic", "world"])
def test_build_625_locations(benchmark, setting, world, counter):
    centres, free, radio = setting
    count = _analytic() if counter == "analytic" else world.count_obstacles
    cmap = benchmark.pedantic(
        lambda: CommunicationMap.build(centres, radio, count, free=free, seed=1),
        setup=clear_memory_cache,
        rounds=3,
        iterations=1,
    )
    true = radio.probability_matrix(centres, count)
    mae = _report(benchmark, cmap, true, f"625 locations, {counter} counter")
    assert mae < 0.1
    assert benchmark.stats.stats.mean < 10.0


@pytest.mark.parametrize("counter", ["analytic", "world"])
def test_rebuild_from_memory_cache(benchmark, setting, world, counter):
    centres, free, radio = setting
    count = _analytic() if counter == "analytic" else world.count_obstacles
    clear_memory_cache()
    first = CommunicationMap.build(centres, radio, count, free=free, seed=1)
    again = benchmark(lambda: CommunicationMap.build(centres, radio, count, free=free, seed=1))
    assert again is first


def test_rebuild_from_disk_cache(benchmark, setting, world, tmp_path):
    centres, free, radio = setting
    count = world.count_obstacles
    first = CommunicationMap.build(
        centres, radio, count, free=free, seed=1, cache_dir=tmp_path
    )
    again = benchmark.pedantic(
        lambda: CommunicationMap.build(
            centres, radio, count, free=free, seed=1, cache_dir=tmp_path
        ),
        setup=clear_memory_cache,
        rounds=5,
        iterations=1,
    )
    np.testing.assert_array_equal(again.p, first.p)


def test_true_probability_matrix_world(benchmark, setting, world):
    """The true 625 x 625 radio matrix (194,700 rays through PyBullet): the MAE reference."""
    centres, _, radio = setting
    prob = benchmark.pedantic(
        lambda: radio.probability_matrix(centres, world.count_obstacles), rounds=1, iterations=1
    )
    analytic = radio.probability_matrix(centres, _analytic())
    # Bullet and the slab test agree except for segments grazing a box edge or corner
    agree = np.mean(np.isclose(prob, analytic))
    benchmark.extra_info["agreement_with_analytic"] = round(float(agree), 5)
    print(f"\ntrue matrix: world and analytic counters agree on {agree:.5f} of pairs")
    assert agree > 0.99
