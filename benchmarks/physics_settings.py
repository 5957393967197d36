"""Physics step rate and solver iterations chosen by measurement: tracking error and CPU time.

Usage: ``OPENBLAS_NUM_THREADS=1 python benchmarks/physics_settings.py [--seeds 3]``

A mission-like area (7 robots along 30-cell random walks of a 1 m grid, the mission's odometry
noise, fixes and pursuit parameters; ``bench_driver.py``'s team) is driven on PyBullet at each
world step (1/240 s, the former default, down to 1/40 s) and solver iteration count, and on the
kinematic twin. Reported per setting: the mean cross-track error of the true positions (m,
averaged over robots and seeds), its largest difference to the 1/240 s, 10-iteration reference
over the paired runs, the localisation error, the robots that did not arrive, and CPU seconds.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from rmipp.sim.physics.control import PursuitParams, drive
from rmipp.sim.physics.localization import PoseEstimator
from rmipp.sim.physics.robot import OdometryNoise, make_robot
from rmipp.sim.physics.world import World

MOVES = ((1, 0), (0, 1), (-1, 0), (0, -1), (1, 1), (1, -1), (-1, 1), (-1, -1))
SETTINGS = [(240, 10), (240, 4), (120, 10), (120, 4), (60, 10), (60, 4), (60, 2), (40, 4)]


def run(seed: int, backend: str, rate: int, iterations: int) -> tuple[list, float]:
    rng = np.random.default_rng(seed)
    streams = np.random.SeedSequence(seed).spawn(14)
    world = World((), size=(25.0, 25.0), time_step=1.0 / rate, solver_iterations=iterations)
    robots, ests, paths = [], [], []
    for i in range(7):
        path = [np.array([0.5, 2.5 + 3.0 * i])]
        while len(path) < 30:
            step = np.array(MOVES[rng.integers(0, 8)], dtype=float)
            if np.all((path[-1] + step > 0) & (path[-1] + step < 25)):
                path.append(path[-1] + step)
        pose = (path[0][0], path[0][1], 0.0)
        robots.append(make_robot(backend, world, pose,
                                 odometry_noise=OdometryNoise(0.02, 0.005, 0.02, 0.005),
                                 rng=np.random.default_rng(streams[2 * i])))
        ests.append(PoseEstimator(
            pose, 1e-4, odometry_noise=OdometryNoise(0.0201, 0.0051, 0.0201, 0.0051,
                                                     wheel_slip=0.01),
            fix_rate=1.0, fix_std=0.2, rng=np.random.default_rng(streams[2 * i + 1])))
        paths.append(np.array(path))
    c0 = time.process_time()
    reps = drive(world, robots, ests, paths, params=PursuitParams(lookahead=0.6,
                                                                    arrival_tolerance=0.25))
    cpu = time.process_time() - c0
    world.close()
    return reps, cpu


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=3)
    args = parser.parse_args()
    seeds = range(1, args.seeds + 1)
    rows = {}
    for setting in [*SETTINGS, ("kinematic", 0)]:
        xte, loc, bad, cpu = [], [], 0, 0.0
        for seed in seeds:
            if setting[0] == "kinematic":
                reps, c = run(seed, "kinematic", 20, 1)
            else:
                reps, c = run(seed, "physics", *setting)
            xte.append([r.cross_track_mean for r in reps])
            loc.append(np.mean([r.localization_error_mean for r in reps]))
            bad += sum(r.status != "arrived" for r in reps)
            cpu += c
        rows[setting] = (np.array(xte), float(np.mean(loc)), bad, cpu / len(seeds))
    ref = rows[SETTINGS[0]][0]
    print("step rate (Hz), iterations | cross-track mean (m) | max |diff| to 240/10 (m) | "
          "localisation (m) | not arrived | CPU s per drive")
    for (rate, it), (xte, loc, bad, cpu) in rows.items():
        diff = np.abs(xte.mean(axis=1) - ref.mean(axis=1)).max()
        print(f"{rate!s:>9} {it:>3} | {xte.mean():.4f} | {diff:.4f} | {loc:.4f} | {bad} | "
              f"{cpu:.2f}")


if __name__ == "__main__":
    main()
