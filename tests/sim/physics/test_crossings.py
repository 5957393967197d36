"""The numpy wall count (sim.physics.crossings) against PyBullet's rays."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rmipp import scenarios as shipped
from rmipp.sim.mission import setup
from rmipp.sim.mission.scenario import load_scenario
from rmipp.sim.physics.crossings import count_crossings
from rmipp.sim.physics.obstacles import Box
from rmipp.sim.physics.world import World

BOXES = [
    Box((5.0, 5.0), (0.1, 4.0), height=2.0),
    Box((12.0, 8.0), (2.0, 1.0), height=2.0, yaw=0.6),
    Box((4.0, 14.0), (1.5, 0.3), height=1.0, yaw=-1.1),
    Box((15.0, 15.0), (1.0, 1.0), height=0.3),  # below the rays: never counted
]


def test_random_segments_match_the_ray_casts():
    rng = np.random.default_rng(3)
    a = rng.uniform(0.0, 20.0, (4000, 2))
    b = rng.uniform(0.0, 20.0, (4000, 2))
    b[:50] = a[:50]  # degenerate segments: the boxes holding the point
    with World(BOXES, size=(20.0, 20.0)) as world:
        expected = world.count_obstacles(a, b)
    got = count_crossings(a, b, BOXES, ray_height=world.ray_height)
    assert np.bincount(expected).size >= 3  # segments crossing 0, 1 and 2+ boxes
    np.testing.assert_array_equal(got, expected)


def _resized(boxes, delta):
    return [Box(b.centre, (b.half_extents[0] + delta, b.half_extents[1] + delta), b.height,
                b.yaw) for b in boxes]


@pytest.mark.parametrize("name", ["walls", "quickstart"])
def test_links_between_cell_centres_match_but_for_tangent_ones(name):
    # walls on cell centres make links tangent to wall ends, which Bullet decides by its
    # numerics: there its count lies between those of the boxes shrunk and grown by 1 um,
    # and every other link gets its count
    sc = load_scenario(shipped.path(name))
    grid = sc.grid()
    free = grid.free_indices[::2]
    a = np.repeat(grid.centres[free], len(free), axis=0)
    b = np.tile(grid.centres[free], (len(free), 1))
    boxes = [o.to_box() for o in sc.world.obstacles]
    with setup.new_world(sc) as world:
        expected = world.count_obstacles(a, b)
    got = count_crossings(a, b, boxes)
    low, high = count_crossings(a, b, _resized(boxes, -1e-6)), count_crossings(
        a, b, _resized(boxes, 1e-6))
    assert (low <= expected).all()
    assert (expected <= high).all()
    tangent = low != high
    np.testing.assert_array_equal(got[~tangent], expected[~tangent])
    assert tangent.mean() < 0.02


def test_hand_cases():
    wall = [Box((5.0, 5.0), (0.1, 4.0), height=2.0)]
    a = np.array([[0.0, 5.0], [0.0, 5.0], [5.0, 5.0], [0.0, 9.5], [4.9, 0.0]])
    b = np.array([[10.0, 5.0], [4.0, 5.0], [5.0, 5.0], [10.0, 9.5], [4.9, 10.0]])
    # across, short of it, inside it (degenerate), above its end, along its face (tangent)
    np.testing.assert_array_equal(count_crossings(a, b, wall), [1, 0, 1, 0, 0])
    turned = [Box((0.0, 0.0), (1.0, 0.1), height=2.0, yaw=math.pi / 2)]  # now along y
    np.testing.assert_array_equal(
        count_crossings([[-1.0, 0.5], [-1.0, 1.5]], [[1.0, 0.5], [1.0, 1.5]], turned), [1, 0])


def test_bad_input_names_the_value():
    with pytest.raises(ValueError, match="a and b must hold as many points"):
        count_crossings(np.zeros((2, 2)), np.zeros((3, 2)), BOXES)
    with pytest.raises(ValueError, match="boxes must be Box instances"):
        count_crossings(np.zeros((1, 2)), np.ones((1, 2)), ["wall"])
