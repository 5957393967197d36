"""Reuse of PyBullet worlds across the runs of a worker (open_world, reuse_worlds, World.reset).

The oracle is a new world: a run in a released and reset world must give the numbers of the
same run in a world built for it, for a physics mission (bodies removed and loaded again) and a
kinematic one (which forks its first area into a second world).
"""

from __future__ import annotations

import json
import subprocess
import sys
from collections.abc import Iterator

import numpy as np
import pytest

from rmipp.scenarios import resolve
from rmipp.sim.mission.loop import run_mission
from rmipp.sim.mission.scenario import load_scenario, with_overrides
from rmipp.sim.physics import world as world_module
from rmipp.sim.physics.world import Box, World, bullet, open_world, reuse_worlds


@pytest.fixture
def reusing() -> Iterator[None]:
    reuse_worlds()
    try:
        yield
    finally:
        reuse_worlds(False)


def _bodies(world: World) -> int:
    return bullet().getNumBodies(physicsClientId=world.client)


def test_without_reuse_every_world_is_new_and_closing_disconnects() -> None:
    first = open_world([Box((1, 1), (0.5, 0.5))], size=(5.0, 5.0))
    first.close()
    assert first.closed
    second = open_world([Box((1, 1), (0.5, 0.5))], size=(5.0, 5.0))
    assert second is not first
    second.close()


def test_a_released_world_comes_back_reset_for_the_same_settings_only(reusing) -> None:
    from rmipp.sim.physics.robot import PhysicsRobot

    boxes = [Box((3.0, 0.0), (0.1, 2.0), 1.0)]
    world = open_world(boxes, size=(10.0, 10.0), time_step=1 / 60)
    built = _bodies(world)  # the ground and the box
    PhysicsRobot(world, (0.0, 0.0, 0.0))
    PhysicsRobot(world, (1.0, 0.0, 0.0))
    world.step(5)
    assert _bodies(world) == built + 2
    assert world.has_bodies
    world.close()
    assert not world.closed  # released, not disconnected
    other = open_world(boxes, size=(10.0, 12.0), time_step=1 / 60)  # other settings: new
    assert other is not world
    again = open_world(boxes, size=(10.0, 10.0), time_step=1 / 60)
    assert again is world
    assert again.steps == 0
    assert not again.has_bodies
    assert again.kinematic_robots == ()
    assert _bodies(again) == built
    # the ray casts still see the obstacles, and only them
    assert again.count_obstacles(np.array([[0.0, 0.0]]), np.array([[6.0, 0.0]])).tolist() == [1]
    other.close()
    again.close()
    reuse_worlds(False)  # closes the kept worlds
    assert world.closed
    assert other.closed
    assert world_module._POOL.idle == []


def test_at_most_a_few_worlds_are_kept(reusing) -> None:
    worlds = [open_world([Box((1.0 + i, 1.0), (0.2, 0.2))]) for i in range(6)]
    for w in worlds:
        w.close()
    kept = world_module._POOL.idle
    assert len(kept) == world_module._WorldPool.limit
    assert kept == worlds[::-1][: len(kept)]  # the most recently released first
    assert all(w.closed for w in worlds[: len(worlds) - len(kept)])


def _numbers(scenario, seed: int) -> str:
    return json.dumps(run_mission(scenario, seed=seed).numbers(), sort_keys=True, default=str)


@pytest.mark.parametrize("backend", ["physics", "kinematic"])
def test_a_reused_world_gives_the_records_of_a_new_one(backend, tmp_path, monkeypatch) -> None:
    monkeypatch.setenv("RMIPP_CACHE", str(tmp_path))
    sc = with_overrides(load_scenario(resolve("quickstart")), {"motion.backend": backend})
    fresh = _numbers(sc, 2)
    reuse_worlds()
    try:
        _numbers(sc, 1)  # leaves its world (robots, clock) to the next run
        assert len(world_module._POOL.idle) == 1
        kept = world_module._POOL.idle[0]
        reused = _numbers(sc, 2)
        assert world_module._POOL.idle == [kept]  # the run took that world and released it
    finally:
        reuse_worlds(False)
    assert reused == fresh


def test_importing_the_world_does_not_load_pybullet() -> None:
    code = ("import sys; import rmipp.sim.physics.world as w; "
            "assert 'pybullet' not in sys.modules; w.obstacle_mask([[0.0, 0.0]], []); "
            "assert 'pybullet' not in sys.modules; w.p; assert 'pybullet' in sys.modules")
    subprocess.run([sys.executable, "-c", code], check=True)
