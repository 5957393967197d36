"""Tests for sim.world: Box validation, obstacle_mask, World lifecycle and count_obstacles."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rmipp.sim.physics.world import Box, World, obstacle_mask


def _steps(world, seconds: float) -> int:
    """World steps in ``seconds`` of simulated time (the step is the world's)."""
    return round(seconds / world.time_step)



def _segment_hits_box(a: np.ndarray, b: np.ndarray, box: Box) -> np.ndarray:
    """Liang-Barsky clipping of segments a->b against a rotated rectangle (the oracle)."""
    c, s = math.cos(box.yaw), math.sin(box.yaw)
    rot = np.array([[c, s], [-s, c]])  # world -> box frame
    la = (a - np.asarray(box.centre)) @ rot.T
    lb = (b - np.asarray(box.centre)) @ rot.T
    d = lb - la
    t0 = np.zeros(len(a))
    t1 = np.ones(len(a))
    ok = np.ones(len(a), dtype=bool)
    for axis, h in enumerate(box.half_extents):
        for sign in (-1.0, 1.0):
            # constraint: sign * (la + t d) <= h
            pk = sign * d[:, axis]
            qk = h - sign * la[:, axis]
            parallel = np.abs(pk) < 1e-15
            ok &= ~(parallel & (qk < 0))
            with np.errstate(divide="ignore", invalid="ignore"):
                t = qk / pk
            enter = ~parallel & (pk < 0)
            leave = ~parallel & (pk > 0)
            t0 = np.where(enter, np.maximum(t0, t), t0)
            t1 = np.where(leave, np.minimum(t1, t), t1)
    return ok & (t0 <= t1)


def _random_boxes(rng: np.random.Generator, n: int, extent: float) -> list[Box]:
    return [
        Box(
            centre=(rng.uniform(1, extent - 1), rng.uniform(1, extent - 1)),
            half_extents=(rng.uniform(0.1, 1.0), rng.uniform(0.1, 1.0)),
            height=rng.uniform(1.0, 3.0),
            yaw=rng.uniform(-math.pi, math.pi),
        )
        for _ in range(n)
    ]


# --------------------------------------------------------------------------- Box
def test_box_normalises_fields() -> None:
    box = Box(centre=np.array([1, 2]), half_extents=[0.5, 0.25], height=2, yaw=0.3)
    assert box.centre == (1.0, 2.0)
    assert box.half_extents == (0.5, 0.25)
    assert isinstance(box.height, float)
    corners = box.corners()
    # every corner is at distance |(hx, hy)| from the centre, and the footprint area is right
    assert np.allclose(np.hypot(*(corners - box.centre).T), math.hypot(0.5, 0.25))
    x, y = corners.T
    area = 0.5 * abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))
    assert area == pytest.approx(4 * 0.5 * 0.25)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"centre": (0, math.nan), "half_extents": (1, 1)}, "centre"),
        ({"centre": (0, 0, 0), "half_extents": (1, 1)}, "centre"),
        ({"centre": (0, 0), "half_extents": (1, 0)}, "half_extents"),
        ({"centre": (0, 0), "half_extents": (1, 1), "height": -1}, "height"),
        ({"centre": (0, 0), "half_extents": (1, 1), "yaw": math.inf}, "yaw"),
    ],
)
def test_box_rejects_bad_values(kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        Box(**kwargs)


# --------------------------------------------------------------------------- obstacle_mask
def test_obstacle_mask_rotated_box_against_sampling_oracle() -> None:
    rng = np.random.default_rng(1)
    box = Box((2.0, 3.0), (1.0, 0.4), yaw=0.7)
    pts = rng.uniform(0, 5, (5000, 2))
    # oracle: point is inside the convex polygon iff it is left of every CCW edge
    corners = box.corners()
    edges = np.roll(corners, -1, axis=0) - corners
    rel = pts[:, None, :] - corners[None]
    cross = edges[None, :, 0] * rel[..., 1] - edges[None, :, 1] * rel[..., 0]
    expected = np.all(cross >= 0, axis=1)
    assert np.array_equal(obstacle_mask(pts, [box]), expected)


@settings(max_examples=60, deadline=None)
@given(
    x=st.floats(-5, 5),
    y=st.floats(-5, 5),
    yaw=st.floats(-math.pi, math.pi),
    clearance=st.floats(0, 2),
)
def test_obstacle_mask_clearance_is_distance_to_rectangle(
    x: float, y: float, yaw: float, clearance: float
) -> None:
    box = Box((0.5, -0.5), (1.0, 0.5), yaw=yaw)
    # oracle: distance from the point to a dense sampling of the (filled) footprint
    u, v = np.meshgrid(np.linspace(-1, 1, 201), np.linspace(-0.5, 0.5, 101))
    c, s = math.cos(yaw), math.sin(yaw)
    fx = 0.5 + c * u - s * v
    fy = -0.5 + s * u + c * v
    dist = np.min(np.hypot(fx - x, fy - y))
    got = bool(obstacle_mask([[x, y]], [box], clearance)[0])
    if abs(dist - clearance) > 0.01:  # sampling resolution
        assert got == (dist <= clearance)


def test_obstacle_mask_validation() -> None:
    with pytest.raises(ValueError, match=r"shape \(k, 2\)"):
        obstacle_mask(np.zeros((3, 3)), [])
    with pytest.raises(ValueError, match="clearance"):
        obstacle_mask(np.zeros((3, 2)), [], clearance=-1)
    with pytest.raises(ValueError, match="Box"):
        obstacle_mask(np.zeros((3, 2)), ["wall"])  # type: ignore[list-item]
    assert obstacle_mask(np.zeros((0, 2)), []).shape == (0,)


# --------------------------------------------------------------------------- World
def test_world_lifecycle_and_time() -> None:
    world = World([Box((1, 1), (0.5, 0.5))], time_step=0.01)
    assert world.time == 0.0
    world.step(7)
    assert world.steps == 7
    assert world.time == pytest.approx(0.07)
    world.close()
    world.close()  # idempotent
    assert world.closed
    with pytest.raises(ValueError, match="closed"):
        world.step()
    with World() as w2:
        assert not w2.closed
    assert w2.closed


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"size": (0, 3)}, "size"),
        ({"time_step": 0.0}, "time_step"),
        ({"solver_iterations": 0}, "solver_iterations"),
        ({"ray_height": -1.0}, "ray_height"),
        ({"obstacles": [(1, 2)]}, "Box"),
    ],
)
def test_world_rejects_bad_values(kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        World(**kwargs)


def _grown(box: Box, eps: float) -> Box:
    return Box(
        box.centre, (box.half_extents[0] + eps, box.half_extents[1] + eps), box.height, box.yaw
    )


def test_count_obstacles_matches_analytic_oracle_on_2000_segments() -> None:
    rng = np.random.default_rng(2024)
    boxes = _random_boxes(rng, 15, 12.0)
    a = rng.uniform(0, 12, (2000, 2))
    b = rng.uniform(0, 12, (2000, 2))
    expected = sum(_segment_hits_box(a, b, box).astype(int) for box in boxes)
    with World(boxes, size=(12, 12)) as world:
        got = world.count_obstacles(a, b)
    # endpoints inside boxes are included on purpose (the start box is added analytically)
    assert np.mean(obstacle_mask(np.vstack([a, b]), boxes)) > 0.02
    assert got.dtype == np.int64
    assert expected.max() >= 3  # the sample exercises multiple crossings
    # Bullet's ray-box test decides grazing segments with about 1 mm tolerance: the count
    # must lie between the oracle on boxes shrunk and grown by 1 mm, and equal it elsewhere
    eps = 1e-3
    low = sum(_segment_hits_box(a, b, _grown(box, -eps)).astype(int) for box in boxes)
    high = sum(_segment_hits_box(a, b, _grown(box, eps)).astype(int) for box in boxes)
    assert np.all((low <= got) & (got <= high))
    clear = low == high
    assert clear.mean() > 0.99
    assert np.array_equal(got[clear], expected[clear])


def test_count_obstacles_symmetric_and_3d() -> None:
    rng = np.random.default_rng(7)
    boxes = _random_boxes(rng, 8, 8.0)
    a = rng.uniform(0, 8, (500, 2))
    b = rng.uniform(0, 8, (500, 2))
    with World(boxes, size=(8, 8)) as world:
        ab = world.count_obstacles(a, b)
        assert np.array_equal(ab, world.count_obstacles(b, a))
        # a 3D segment above every box crosses nothing
        high = np.column_stack([a, np.full(len(a), 5.0)])
        assert not world.count_obstacles(high, np.column_stack([b, np.full(len(b), 5.0)])).any()
        # degenerate segments count the boxes their point lies in
        inside = sum(obstacle_mask(a, [bx]).astype(int) for bx in boxes)
        assert np.array_equal(world.count_obstacles(a, a), inside)


def test_count_obstacles_large_batch_and_touching_boxes() -> None:
    # three boxes in a row, two of them overlapping: a long ray crosses all three
    boxes = [Box((1, 0), (0.5, 0.5)), Box((2, 0), (0.5, 0.5)), Box((2.2, 0), (0.5, 0.5))]
    n = 20_000  # more than one ray batch
    a = np.column_stack([np.full(n, -1.0), np.linspace(-0.4, 0.4, n)])
    b = np.column_stack([np.full(n, 4.0), np.linspace(0.4, -0.4, n)])
    with World(boxes) as world:
        assert np.all(world.count_obstacles(a, b) == 3)
        with pytest.raises(ValueError, match="as many points"):
            world.count_obstacles(a, b[:-1])
        with pytest.raises(ValueError, match=r"\(k, 2\) or \(k, 3\)"):
            world.count_obstacles(np.zeros((2, 4)), np.zeros((2, 4)))
        assert world.count_obstacles(np.zeros((0, 2)), np.zeros((0, 2))).shape == (0,)


def test_two_worlds_do_not_share_obstacles() -> None:
    a = np.array([[0.0, 0.0]])
    b = np.array([[4.0, 0.0]])
    with World([Box((2, 0), (0.5, 0.5))]) as w1, World() as w2:
        assert w1.client != w2.client
        assert w1.count_obstacles(a, b)[0] == 1
        assert w2.count_obstacles(a, b)[0] == 0


def test_robots_are_bodies_that_touch_and_push() -> None:
    """Robots collide with each other as with obstacles: a robot driven into a parked one
    pushes it (never passes through), PyBullet reports the pair's contact points, and the
    wall still stops them both."""
    from rmipp.sim.physics.robot import PhysicsRobot

    with World([Box((3.5, 0.0), (0.1, 2.0), 1.0)], size=(10.0, 10.0)) as world:
        parked = PhysicsRobot(world, (1.0, 0.0, 0.0))
        mover = PhysicsRobot(world, (0.0, 0.0, 0.0))
        assert world.robot_bodies == (parked.body_id, mover.body_id)
        world.step(_steps(world, 0.25))  # settle on the ground
        assert world.robot_contact_pairs() == set()
        before = parked.true_pose()
        mover.command(0.4, 0.0)
        parked.set_wheel_speeds(0.0, 0.0)
        touched = False
        for _ in range(60):  # 6 s at 0.4 m/s
            world.step(_steps(world, 0.1))
            touched |= world.robot_contact_pairs() == {(0, 1)}
            assert mover.true_pose()[0] < parked.true_pose()[0] - 0.3  # never through it
        assert touched
        assert parked.true_pose()[0] > before[0] + 0.5  # pushed along
        assert parked.true_pose()[0] < 3.4 - 0.17  # and the wall at x = 3.4 stopped it
