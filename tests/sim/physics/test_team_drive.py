"""The fused kinematic driver against the per-robot reference loop, bit for bit.

Oracle: ``drive(..., fused=False)``, the per-robot loop through the robots', estimators' and
controllers' own methods. Every report field, every callback argument, the final robot,
estimator and random-stream states and the world clock must be identical.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rmipp.sim.physics.control import PursuitParams, drive
from rmipp.sim.physics.localization import PoseEstimator
from rmipp.sim.physics.robot import DriveParams, KinematicWorld, OdometryNoise, make_robot
from rmipp.sim.physics.team_drive import fused_applies
from rmipp.sim.physics.world import World

MOVES = [(1, 0), (-1, 0), (0, 1), (0, -1), (1, 1), (1, -1), (-1, 1), (-1, -1), (0, 0)]


#: every vertex sharp (corner_angle tiny), tolerances far below the fixes' 0.2 m noise
HOVER = PursuitParams(
    lookahead=0.6, corner_angle=1e-3, waypoint_tolerance=0.02, arrival_tolerance=0.02,
    stuck_time=3.0, stuck_reach=0.3,
)

def _paths(rng: np.random.Generator, n: int, max_len: int) -> list[np.ndarray]:
    """Random walks on a 1 m grid (8-neighbour moves, some repeated points)."""
    paths = []
    for _ in range(n):
        k = int(rng.integers(1, max_len + 1))
        start = rng.integers(0, 10, size=2).astype(float) + 0.5
        steps = np.array([MOVES[j] for j in rng.integers(0, len(MOVES), size=k - 1)], float)
        paths.append(np.vstack([start, start + np.cumsum(steps.reshape(-1, 2), axis=0)]))
    return paths


def _build(case: dict) -> tuple:
    rng = np.random.default_rng(case["seed"])
    n = case["n"]
    paths = _paths(rng, n, case.get("max_len", 12))
    streams = np.random.SeedSequence(case["seed"]).spawn(2 * n)
    noise = case.get("noise", OdometryNoise(0.02, 0.005, 0.02, 0.005, wheel_slip=0.01))
    believed = case.get("believed", OdometryNoise(0.03, 0.01, 0.03, 0.01, wheel_slip=0.02))
    if case.get("world") == "pybullet":
        world = World((), size=(20.0, 20.0), time_step=1.0 / 240.0)
    else:
        world = KinematicWorld(case.get("time_step", 0.05))
    robots, ests = [], []
    for i, path in enumerate(paths):
        pose = (path[0, 0] + 0.1, path[0, 1] - 0.05, float(rng.uniform(-math.pi, math.pi)))
        robots.append(
            make_robot(
                "kinematic",
                world,
                pose,
                params=DriveParams(max_speed=case.get("speed", 0.5)),
                odometry_noise=noise,
                rng=np.random.default_rng(streams[2 * i]),
                actuation_noise=case.get("actuation", 0.0),
            )
        )
        ests.append(
            PoseEstimator(
                pose,
                1e-4,
                odometry_noise=believed,
                fix_rate=case.get("fix_rate", 1.0),
                fix_std=0.2,
                rng=np.random.default_rng(streams[2 * i + 1]),
                kind=case.get("kind", "ekf"),
            )
        )
    if case.get("pre_steps"):  # the world clock does not start at 0 (a later area)
        world.step(case["pre_steps"])
    return world, robots, ests, paths


def _run(case: dict, fused: bool) -> dict:
    world, robots, ests, paths = _build(case)
    log: list = []
    kwargs = dict(
        params=case.get("params", PursuitParams(lookahead=0.6, arrival_tolerance=0.25)),
        control_rate=case.get("control_rate", 20.0),
        max_time=case.get("max_time", 120.0),
        on_waypoint=lambda i, wp, tp, ep, t: log.append(
            ("wp", i, wp, tp.tobytes(), ep.tobytes(), t)
        ),
        on_tick=lambda t, tp, ep: log.append(("tick", t, tp.tobytes(), ep.tobytes())),
        tick_every=case.get("tick_every"),
        record_every=case.get("record_every"),
    )
    assert fused_applies(world, robots, ests)
    reports = drive(world, robots, ests, paths, fused=fused, **kwargs)
    out = {
        "log": log,
        "steps": world.steps,
        "robots": [(r.kinematic_state(), r.rng.bit_generator.state) for r in robots],
        "ests": [
            (e.filter_values(), e.next_fix, e.fixes_used, e.rng.bit_generator.state) for e in ests
        ],
        "reports": [
            {
                f: (getattr(rep, f).tobytes(), getattr(rep, f).shape)
                if isinstance(getattr(rep, f), np.ndarray)
                else getattr(rep, f)
                for f in rep.__dataclass_fields__
            }
            for rep in reports
        ],
    }
    if isinstance(world, World):
        world.close()
    return out


CASES = {
    "one robot": dict(seed=1, n=1),
    "team of seven": dict(seed=2, n=7, max_len=20),
    "dead reckoning": dict(seed=3, n=3, kind="odometry"),
    "no fixes, no noise": dict(seed=4, n=3, fix_rate=0.0, noise=OdometryNoise()),
    "frequent fixes, no slip in the model": dict(
        seed=5, n=3, fix_rate=4.0, believed=OdometryNoise(0.03, 0.01, 0.03, 0.01)
    ),
    "actuation noise": dict(seed=6, n=4, actuation=0.05),
    "timeout": dict(seed=7, n=4, max_time=3.0, max_len=20),
    "stuck": dict(
        seed=8, n=4, params=PursuitParams(lookahead=0.6, stuck_time=0.3, stuck_distance=0.5)
    ),
    "decimated records and ticks": dict(seed=9, n=3, record_every=0.2, tick_every=0.35),
    "single-point paths": dict(seed=10, n=4, max_len=1),
    "later area, slow control": dict(seed=11, n=3, pre_steps=37, control_rate=5.0),
    "pybullet world, 240 Hz steps": dict(seed=12, n=3, world="pybullet"),
    "fast robots, wheel limit": dict(seed=13, n=3, speed=0.2),
    # every vertex sharp with a tolerance far below the fixes' noise: robots hover at their
    # waypoints and pass them by the stuck_reach rule
    "hovering at waypoints": dict(seed=14, n=4, params=HOVER),
}


@pytest.mark.parametrize("name", sorted(CASES))
def test_fused_drive_matches_per_robot_loop(name: str) -> None:
    case = CASES[name]
    ref, got = _run(case, fused=False), _run(case, fused=True)
    assert got["reports"] == ref["reports"]
    assert got["log"] == ref["log"]
    assert got["robots"] == ref["robots"]
    assert got["ests"] == ref["ests"]
    assert got["steps"] == ref["steps"]


def test_hovering_case_passes_waypoints_by_reach() -> None:
    # with every vertex sharp, a waypoint passed while the estimate is outside its tolerance
    # was passed by the stuck_reach rule
    world, robots, ests, paths = _build(CASES["hovering at waypoints"])
    by_reach = []

    def on_waypoint(i, wp, tp, ep, t):
        tol = HOVER.arrival_tolerance if wp == len(paths[i]) - 1 else HOVER.waypoint_tolerance
        if wp > 0 and math.dist(ep[:2], paths[i][wp]) > tol:
            by_reach.append((i, wp))

    reps = drive(world, robots, ests, paths, fused=True, params=HOVER, max_time=120.0,
                 on_waypoint=on_waypoint)
    assert len(by_reach) >= 5
    assert {rep.status for rep in reps} == {"arrived"}  # none gave up


def test_cases_reach_every_outcome() -> None:
    # the cases above are only an oracle if they drive through every branch
    statuses = set()
    for name in ("timeout", "stuck", "one robot", "team of seven"):
        statuses |= {rep["status"] for rep in _run(CASES[name], fused=True)["reports"]}
    assert statuses == {"arrived", "stuck", "timeout"}


@settings(max_examples=12, deadline=None)
@given(
    seed=st.integers(0, 10_000),
    n=st.integers(1, 4),
    fix_rate=st.sampled_from([0.0, 1.0, 2.5]),
    actuation=st.sampled_from([0.0, 0.02]),
    kind=st.sampled_from(["ekf", "odometry"]),
)
def test_fused_drive_matches_on_random_teams(seed, n, fix_rate, actuation, kind) -> None:
    case = dict(seed=seed, n=n, fix_rate=fix_rate, actuation=actuation, kind=kind, max_len=8)
    assert _run(case, fused=True) == _run(case, fused=False)


def test_states_are_written_back_when_a_callback_raises() -> None:
    def run(fused: bool) -> tuple:
        world, robots, ests, paths = _build(dict(seed=21, n=4, max_len=10))
        calls = []

        def on_waypoint(i, wp, tp, ep, t) -> None:
            calls.append(i)
            if len(calls) == 9:
                raise RuntimeError("stop")

        with pytest.raises(RuntimeError, match="stop"):
            drive(world, robots, ests, paths, on_waypoint=on_waypoint, fused=fused)
        return (
            world.steps,
            [(r.kinematic_state(), r.rng.bit_generator.state) for r in robots],
            [(e.filter_values(), e.next_fix, e.rng.bit_generator.state) for e in ests],
        )

    assert run(True) == run(False)


def test_fused_driver_is_not_used_where_it_would_differ() -> None:
    world = KinematicWorld(0.05)
    shared = np.random.default_rng(0)
    a = make_robot("kinematic", world, (0, 0, 0), rng=shared)
    b = make_robot("kinematic", world, (1, 0, 0), rng=shared)
    ests = [PoseEstimator((0, 0, 0)), PoseEstimator((1, 0, 0))]
    assert not fused_applies(world, [a, b], ests)  # one stream for two robots
    world2 = KinematicWorld(0.05)
    c = make_robot("kinematic", world2, (0, 0, 0), rng=1)
    make_robot("kinematic", world2, (1, 0, 0), rng=2)  # in the world, not in the drive
    assert not fused_applies(world2, [c], [PoseEstimator((0, 0, 0))])
    assert not fused_applies(world2, [c], [PoseEstimator((0, 0, 0), kind="ukf")])
    world3 = KinematicWorld(0.05)
    d = make_robot("kinematic", world3, (0, 0, 0), rng=1)
    assert fused_applies(world3, [d], [PoseEstimator((0, 0, 0), rng=2)])
    assert not fused_applies(world3, [d], [PoseEstimator((0, 0, 0), rng=d.rng)])
    # a shared stream falls back to the per-robot loop: same result as fused=False
    paths = [np.array([[0.0, 0.0], [2.0, 0.0]]), np.array([[1.0, 0.0], [1.0, 2.0]])]
    rep = drive(world, [a, b], ests, paths, max_time=10.0)
    assert [r.status for r in rep] == ["arrived", "arrived"]


def test_physics_robots_use_the_per_robot_loop() -> None:
    with World((), size=(5.0, 5.0)) as world:
        robot = make_robot("physics", world, (0.5, 0.5, 0.0), rng=0)
        est = PoseEstimator((0.5, 0.5, 0.0), rng=1)
        assert not fused_applies(world, [robot], [est])
        (rep,) = drive(world, [robot], [est], [np.array([[0.5, 0.5], [1.5, 0.5]])], max_time=10)
        assert rep.status == "arrived"


def test_replaced_methods_send_the_team_to_the_per_robot_loop(monkeypatch) -> None:
    """A stub that replaces an inlined method (on the class or the object) must be called:
    the team then runs in the per-robot loop, which calls it."""
    case = dict(seed=31, n=2, max_len=6)
    world, robots, ests, paths = _build(case)
    assert fused_applies(world, robots, ests)
    original = PoseEstimator.pose_values
    bias = (0.3, -0.2, 0.0)

    def biased(self):
        x, y, th = original(self)
        return x + bias[0], y + bias[1], th

    with monkeypatch.context() as mp:
        mp.setattr(PoseEstimator, "pose_values", biased)
        assert not fused_applies(world, robots, ests)
        seen = []
        drive(world, robots, ests, paths,
              on_waypoint=lambda i, wp, tp, ep, t: seen.append(ep[:2] - tp[:2]))
        assert seen
        # the drive followed the biased estimate: readings are offset by about the bias
        assert np.allclose(np.mean(seen, axis=0), bias[:2], atol=0.15)
    world, robots, ests, paths = _build(case)
    monkeypatch.setattr(robots[1], "step", lambda dt=None: None)
    assert not fused_applies(world, robots, ests)
    world, robots, ests, paths = _build(case)
    monkeypatch.setattr(KinematicWorld, "step", lambda self, n=1: None)
    assert not fused_applies(world, robots, ests)
