"""Real-time factor of a team of 7 robots in a world with 20 obstacles, both backends.

Targets: physics backend (240 Hz, 20 Hz control) at least 10x real time; kinematic backend at
least 100x. The measured factors (wall clock, and per CPU second, which is less sensitive to
other load on the machine) are stored in the benchmark's ``extra_info``.
"""

from __future__ import annotations

import time

import numpy as np

from rmipp.sim.physics.control import PursuitParams, drive
from rmipp.sim.physics.localization import PoseEstimator
from rmipp.sim.physics.robot import KinematicWorld, OdometryNoise, make_robot
from rmipp.sim.physics.world import Box, World

N_ROBOTS = 7
N_OBSTACLES = 20
SIM_SECONDS = 20.0
NOISE = OdometryNoise(alpha1=0.001, alpha2=0.0005, alpha3=0.0005, alpha4=0.0005, wheel_slip=0.01)


def _obstacles(rng: np.random.Generator) -> list[Box]:
    # boxes in the upper half of a 20 m x 20 m world; robots drive in the free lower half
    return [
        Box((rng.uniform(1, 19), rng.uniform(11, 19)), (rng.uniform(0.2, 0.8),) * 2, 1.5)
        for _ in range(N_OBSTACLES)
    ]


def _mission(backend: str) -> tuple[float, float]:
    """(wall-clock, CPU-time) real-time factors of one 20 s team drive."""
    rng = np.random.default_rng(0)
    boxes = _obstacles(rng)
    world = World(boxes, size=(20, 20)) if backend == "physics" else KinematicWorld(0.05)
    streams = np.random.SeedSequence(1).spawn(2 * N_ROBOTS)
    with world:
        robots, ests, paths = [], [], []
        for i in range(N_ROBOTS):
            x0 = 1.0 + 2.5 * i
            start = (x0, 1.0, np.pi / 2)
            robots.append(
                make_robot(backend, world, start, odometry_noise=NOISE, rng=streams[2 * i])  # type: ignore[arg-type]
            )
            ests.append(
                PoseEstimator(
                    start, odometry_noise=NOISE, fix_rate=1.0, fix_std=0.2, rng=streams[2 * i + 1]
                )
            )
            paths.append(np.array([[x0, 1.0], [x0, 9.0], [x0 + 1.0, 9.0], [x0 + 1.0, 1.0]]))
        t0, c0 = time.perf_counter(), time.process_time()
        drive(world, robots, ests, paths, params=PursuitParams(), max_time=SIM_SECONDS)
        wall = time.perf_counter() - t0
        cpu = time.process_time() - c0
        sim = world.time
        if backend == "physics":
            assert len(world.count_obstacles(np.zeros((1, 2)), np.ones((1, 2)))) == 1
    return sim / wall, sim / cpu


def test_physics_real_time_factor(benchmark) -> None:
    factors: list[tuple[float, float]] = []
    benchmark.pedantic(lambda: factors.append(_mission("physics")), rounds=3, iterations=1)
    wall, cpu = max(f[0] for f in factors), max(f[1] for f in factors)
    benchmark.extra_info["real_time_factor"] = wall
    benchmark.extra_info["real_time_factor_cpu"] = cpu
    benchmark.extra_info["target"] = 10.0
    print(f"\nphysics backend: {wall:.1f}x real time ({cpu:.1f}x per CPU second; target >= 10x)")


def test_kinematic_real_time_factor(benchmark) -> None:
    factors: list[tuple[float, float]] = []
    benchmark.pedantic(lambda: factors.append(_mission("kinematic")), rounds=3, iterations=1)
    wall, cpu = max(f[0] for f in factors), max(f[1] for f in factors)
    benchmark.extra_info["real_time_factor"] = wall
    benchmark.extra_info["real_time_factor_cpu"] = cpu
    benchmark.extra_info["target"] = 100.0
    print(f"\nkinematic backend: {wall:.1f}x real time ({cpu:.1f}x per CPU second; target >= 100x)")


def test_count_obstacles_throughput(benchmark) -> None:
    rng = np.random.default_rng(3)
    with World(_obstacles(rng), size=(20, 20)) as world:
        a = rng.uniform(0, 20, (20_000, 2))
        b = rng.uniform(0, 20, (20_000, 2))
        counts = benchmark(world.count_obstacles, a, b)
    assert counts.shape == (20_000,)


# The driving stage before and after the compiled kernel, in one run: benchmarks/bench_driver.py.
