"""Recording overhead: a synthetic 7-robot mission logged to an .rrd file vs ``NullObserver``.

Mission: 3 areas, 2000 pose samples per robot, 625-cell mean and variance maps per robot per
area, 30 communication rounds and 50 consensus iterations per meeting, measurements every 10
pose samples (or, ``timed``, an area's readings sent at its end with their own times, as the
mission does), metrics per area. The arrays are prepared beforehand, so the timings are the
observer's cost alone.

Run with ``python -m pytest benchmarks/bench_recording.py --benchmark-enable -p no:cacheprovider``.
"""

from __future__ import annotations

import numpy as np
import pytest

from rmipp.sim.mission.observer import NullObserver
from rmipp.sim.mission.recording import RerunRecorder

N, AREAS, POSES, SIDE, ROUNDS, ITERATIONS = 7, 3, 2000, 25, 30, 50


def _mission(seed: int = 0) -> dict:
    rng = np.random.default_rng(seed)
    centres = np.array([[c + 0.5, r + 0.5] for r in range(SIDE) for c in range(SIDE)])
    idx = np.arange(SIDE * SIDE).reshape(SIDE, SIDE)
    cols = np.array_split(np.arange(SIDE), AREAS)
    areas = [idx[:, c].ravel() for c in cols]
    subareas = [[idx[:12, c].ravel(), idx[12:, c].ravel()] for c in cols]
    t = np.arange(POSES) * 0.2
    xy = np.stack([np.column_stack([SIDE * t / t[-1], 2 + 3 * j + np.sin(t / 7)])
                   for j in range(N)], axis=1)
    yaw = rng.uniform(-np.pi, np.pi, (POSES, N, 1))
    true = np.concatenate([xy, yaw], axis=2)
    return dict(
        setup=dict(
            world_size=(float(SIDE), float(SIDE)),
            obstacles=[(rng.uniform(2, 23, 2), np.array([0.5, 1.0]), 1.0, 0.2) for _ in range(8)],
            cell_size=1.0, grid_shape=(SIDE, SIDE), centres=centres,
            blocked=rng.random(SIDE * SIDE) < 0.05, areas=areas, subareas=subareas,
            meeting_subareas=[1, 0, None], subarea_scores=[rng.random(2) for _ in range(AREAS)],
            true_field=rng.normal(size=SIDE * SIDE), robot_names=[f"r{j}" for j in range(N)],
            attacked=[j < 2 for j in range(N)], starts=xy[0], goals=xy[-1]),
        t=t, true=true, est=true + rng.normal(0, 0.05, true.shape),
        maps=rng.random((AREAS, N, 2, SIDE * SIDE)),
        prob=rng.random((ROUNDS, N, N)),
        consensus=rng.normal(size=(AREAS, ITERATIONS + 1, N, 2)),
    )


def _drive(observer, m: dict, *, timed: bool = False) -> None:
    """The mission; ``timed`` sends each area's readings at its end with their own times."""
    observer.on_setup(**m["setup"])
    per_area = POSES // AREAS
    for k in range(POSES):
        t = float(m["t"][k])
        observer.on_poses(t=t, true_poses=m["true"][k], est_poses=m["est"][k])
        if k % 10 == 0 and not timed:
            for j in range(N):
                observer.on_measurements(t=t, robot=j, positions=m["est"][k, j:j + 1, :2],
                                         values=m["est"][k, j, 2:3], attacked=j < 2)
        if timed and k % per_area == per_area - 1:
            rows = np.arange(k - per_area + 1, k + 1, 10)
            for j in range(N):
                observer.on_measurements(t=t, robot=j, positions=m["est"][rows, j, :2],
                                         values=m["est"][rows, j, 2], attacked=j < 2,
                                         times=m["t"][rows])
        if k % per_area == 0 and k // per_area < AREAS:
            a = k // per_area
            for j in range(N):
                observer.on_plan(t=t, area=a, robot=j, path=m["true"][k:k + 40:4, j, :2],
                                 q=m["true"][k + 20, j, :2], gain=1.0)
        if k % per_area == per_area - 1 and k // per_area < AREAS:
            a = k // per_area
            for j in range(N):
                observer.on_maps(t=t, robot=j, mean=m["maps"][a, j, 0],
                                 variance=m["maps"][a, j, 1])
                observer.on_robot_metrics(t=t, robot=j, metrics={"err_signal": 0.1, "rmse": 0.2})
            for r in range(ROUNDS):
                observer.on_comm_round(t=t, meeting=a, round=r, positions=m["true"][k, :, :2],
                                       probabilities=m["prob"][r], realised=m["prob"][r] > 0.5,
                                       union=m["prob"][: r + 1].max(axis=0) > 0.5,
                                       robust=r == ROUNDS - 1)
            observer.on_consensus(t=t, meeting=a, values=m["consensus"][a], rule="W-MSR",
                                  converged=True)
            observer.on_metrics(t=t, metrics={"rmse": 0.3, "err_field": 0.2})
            observer.on_event(t=t, text=f"area {a} done")
    observer.close()


@pytest.fixture(scope="module")
def mission() -> dict:
    return _mission()


def test_null_observer(benchmark, mission):
    benchmark.pedantic(_drive, args=(NullObserver(), mission), rounds=5, iterations=1)


@pytest.mark.parametrize(("flush_every", "timed"), [(64, False), (512, False), (512, True)])
def test_rerun_recorder(benchmark, mission, tmp_path, flush_every, timed):
    path = tmp_path / "mission.rrd"

    def record() -> None:
        _drive(RerunRecorder(path, flush_every=flush_every), mission, timed=timed)

    benchmark.pedantic(record, rounds=3, iterations=1)
    benchmark.extra_info["rrd_bytes"] = path.stat().st_size
    assert path.stat().st_size > 0
