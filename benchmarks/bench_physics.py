"""Real-time factor of a team of 7 robots in a world with 20 obstacles, both backends.

Targets: physics backend (240 Hz, 20 Hz control) at least 10x real time; kinematic backend at
least 100x. The measured factors (wall clock, and per CPU second, which is less sensitive to
other load on the machine) are stored in the benchmark's ``extra_info``.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Iterator

import numpy as np
from filterpy.kalman import ExtendedKalmanFilter

import rmipp.sim.physics.localization as localization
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


# ---------------------------------------------------------------------- one mission area
#: The mission's motion setup (scenarios/paper_n7_f2.toml with the defaults of [motion] and
#: [localization], sim.mission.setup): 240 Hz world steps, 20 Hz control, odometry noise
#: alphas (0.02, 0.005, 0.02, 0.005), the filter's model with its floors (1e-4, slip 0.01),
#: one position fix per second of std 0.2 m, pure pursuit with look-ahead 0.6 m.
AREA_NOISE = OdometryNoise(0.02, 0.005, 0.02, 0.005)
AREA_MODEL = OdometryNoise(0.0201, 0.0051, 0.0201, 0.0051, wheel_slip=0.01)
AREA_MOVES = ((1, 0), (0, 1), (-1, 0), (0, -1), (1, 1), (1, -1), (-1, 1), (-1, -1))


def _area_team(seed: int) -> tuple:
    """A world and 7 robots with planner-like paths: 30 cells of a 1 m grid each."""
    rng = np.random.default_rng(seed)
    streams = np.random.SeedSequence(seed).spawn(2 * N_ROBOTS)
    world = World((), size=(25.0, 25.0), time_step=1.0 / 240.0)
    robots, ests, paths = [], [], []
    for i in range(N_ROBOTS):
        cell = np.array([0.5, 2.5 + 3.0 * i])
        path = [cell.copy()]
        while len(path) < 30:  # a self-avoiding-ish walk that keeps inside the world
            step = np.array(AREA_MOVES[rng.integers(0, 8)], dtype=float)
            if np.all((path[-1] + step > 0) & (path[-1] + step < 25)):
                path.append(path[-1] + step)
        pose = (cell[0], cell[1], 0.0)
        robots.append(
            make_robot(
                "kinematic", world, pose, odometry_noise=AREA_NOISE,
                rng=np.random.default_rng(streams[2 * i]),
            )
        )
        ests.append(
            PoseEstimator(
                pose, 1e-4, odometry_noise=AREA_MODEL, fix_rate=1.0, fix_std=0.2,
                rng=np.random.default_rng(streams[2 * i + 1]),
            )
        )
        paths.append(np.array(path))
    return world, robots, ests, paths


_H = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
_EKF = ExtendedKalmanFilter(dim_x=3, dim_z=2)


def _filterpy_update(x, P, z, R):
    """The fix update as it was: filterpy's ExtendedKalmanFilter.update (same numbers)."""
    _EKF.x, _EKF.P = x, P
    _EKF.update(z, HJacobian=lambda s: _H, Hx=lambda s: _H @ s, R=R, residual=np.subtract)
    return _EKF.x, _EKF.P


@contextlib.contextmanager
def _filterpy_fixes() -> Iterator[None]:
    saved = localization.position_update
    localization.position_update = _filterpy_update
    try:
        yield
    finally:
        localization.position_update = saved


def _drive_area(fused: bool, seed: int = 5) -> tuple[float, list]:
    """CPU seconds of one area's drive, and its reports."""
    world, robots, ests, paths = _area_team(seed)
    with world:
        c0 = time.process_time()
        reports = drive(
            world, robots, ests, paths,
            params=PursuitParams(lookahead=0.6, arrival_tolerance=0.25),
            on_waypoint=lambda *args: None, on_tick=lambda *args: None, tick_every=0.2,
            fused=fused,
        )
        return time.process_time() - c0, reports


def test_drive_area_fused_against_per_robot(benchmark) -> None:
    """One mission-like area driven three ways in one run: as before this driver (the
    per-robot loop with filterpy's update at every fix), by the per-robot loop as it is now,
    and fused. The reports are equal bit for bit; the CPU-time ratios (target >= 2 against
    the former)."""
    times: dict[str, list[float]] = {"before": [], "per_robot": [], "fused": []}

    def runs() -> None:
        with _filterpy_fixes():
            t_old, old = _drive_area(fused=False)
        t_ref, ref = _drive_area(fused=False)
        t_new, new = _drive_area(fused=True)
        times["before"].append(t_old)
        times["per_robot"].append(t_ref)
        times["fused"].append(t_new)
        for a, b, c in zip(old, ref, new, strict=True):
            assert a.true_trajectory.tobytes() == b.true_trajectory.tobytes()
            assert a.true_trajectory.tobytes() == c.true_trajectory.tobytes()
            assert a.est_trajectory.tobytes() == c.est_trajectory.tobytes()
            assert (a.status, a.time, a.waypoints_passed) == (c.status, c.time, c.waypoints_passed)

    benchmark.pedantic(runs, rounds=3, iterations=1)
    best = {k: min(v) for k, v in times.items()}
    ratio = best["before"] / best["fused"]
    benchmark.extra_info.update(
        before_cpu_s=best["before"], per_robot_cpu_s=best["per_robot"],
        fused_cpu_s=best["fused"], ratio=ratio,
        ratio_per_robot=best["per_robot"] / best["fused"], target=2.0,
    )
    print(
        f"\none area, 7 robots, CPU s: before {best['before']:.3f}, per-robot loop now "
        f"{best['per_robot']:.3f}, fused {best['fused']:.3f}: {ratio:.2f}x against before "
        f"({best['per_robot'] / best['fused']:.2f}x against the loop; target >= 2x)"
    )
