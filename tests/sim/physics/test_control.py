"""Tests for sim.control: pure pursuit, stuck detection and the team driver."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rmipp.sim.physics.control import (
    DriveReport,
    PurePursuit,
    PursuitParams,
    drive,
    polyline_distance,
)
from rmipp.sim.physics.localization import PoseEstimator
from rmipp.sim.physics.robot import KinematicWorld, OdometryNoise, PhysicsRobot, make_robot
from rmipp.sim.physics.world import Box, World


def _steps(world, seconds: float) -> int:
    """World steps in ``seconds`` of simulated time (the step is the world's)."""
    return round(seconds / world.time_step)


SQUARE = np.array([[0, 0], [4, 0], [4, 4], [0, 4], [0, 0]], dtype=float)
NOISE = OdometryNoise(alpha1=0.001, alpha2=0.0005, alpha3=0.0005, alpha4=0.0005, wheel_slip=0.01)


def _run(
    backend: str,
    path: np.ndarray,
    *,
    noise: OdometryNoise = NOISE,
    seed: int = 0,
    kind: str = "odometry",
    fix_rate: float = 0.0,
    fix_std: float = 0.2,
    obstacles: tuple[Box, ...] = (),
    params: PursuitParams | None = None,
    max_time: float = 120.0,
    start: tuple[float, float, float] = (0.0, 0.0, 0.0),
    est_noise: OdometryNoise | None = None,
    **kwargs: object,
) -> DriveReport:
    streams = np.random.SeedSequence(seed).spawn(2)
    world = World(obstacles) if backend == "physics" else KinematicWorld(0.05)
    with world:
        robot = make_robot(
            backend,  # type: ignore[arg-type]
            world,
            start,
            odometry_noise=noise,
            rng=np.random.default_rng(streams[0]),
        )
        est = PoseEstimator(
            start,
            odometry_noise=noise if est_noise is None else est_noise,
            fix_rate=fix_rate,
            fix_std=fix_std,
            rng=np.random.default_rng(streams[1]),
            kind=kind,  # type: ignore[arg-type]
        )
        (report,) = drive(world, [robot], [est], [path], params=params, max_time=max_time, **kwargs)
    return report


@settings(max_examples=40, deadline=None)
@given(
    pts=st.lists(st.tuples(st.floats(-5, 5), st.floats(-5, 5)), min_size=1, max_size=5),
    q=st.tuples(st.floats(-6, 6), st.floats(-6, 6)),
)
def test_polyline_distance_against_dense_sampling(pts: list, q: tuple) -> None:
    path = np.array(pts)
    if len(path) == 1:
        dense = path
    else:
        t = np.linspace(0, 1, 2001)[:, None]
        dense = np.vstack([a + t * (b - a) for a, b in itertools.pairwise(path)])
    brute = np.min(np.hypot(*(dense - np.array(q)).T))
    got = polyline_distance(np.array([q]), path)[0]
    assert got <= brute + 1e-12
    seg = np.max(np.hypot(*np.diff(path, axis=0).T)) if len(path) > 1 else 0.0
    assert got >= brute - seg / 2000 - 1e-12


def test_kinematic_square_zero_noise() -> None:
    report = _run("kinematic", SQUARE, noise=OdometryNoise())
    prm = PursuitParams()
    assert report.status == "arrived"
    assert report.waypoints_passed == (0, 1, 2, 3, 4)
    assert report.cross_track_mean < 0.05
    assert np.hypot(*report.true_trajectory[-1, :2]) <= prm.arrival_tolerance + 1e-9
    assert report.distance == pytest.approx(16.0, rel=0.03)
    assert report.localization_error_final == pytest.approx(0.0, abs=1e-9)


def test_physics_square_zero_noise() -> None:
    # encoders without added noise; fixes remove the physics' small systematic slip, which
    # the filter is told about through its (nonzero) odometry noise model
    report = _run(
        "physics",
        SQUARE,
        noise=OdometryNoise(),
        est_noise=NOISE,
        kind="ekf",
        fix_rate=2.0,
        fix_std=0.01,
    )
    prm = PursuitParams()
    assert report.status == "arrived"
    assert report.waypoints_passed == (0, 1, 2, 3, 4)
    assert report.cross_track_mean < 0.05
    assert np.hypot(*report.true_trajectory[-1, :2]) <= prm.arrival_tolerance + 0.02
    assert report.distance == pytest.approx(16.0, rel=0.03)


def test_error_grows_with_motion_noise_kinematic() -> None:
    means = []
    for scale in (0.0, 1.0, 4.0, 16.0):
        noise = OdometryNoise(**{**NOISE.__dict__, "scale": scale})
        runs = [_run("kinematic", SQUARE, noise=noise, seed=s) for s in range(4)]
        means.append(np.mean([r.cross_track_mean for r in runs]))
    assert all(a < b for a, b in itertools.pairwise(means)), means


def test_error_grows_with_motion_noise_physics() -> None:
    path = SQUARE[:3]
    quiet = _run("physics", path, noise=OdometryNoise(), seed=1)
    noisy = _run("physics", path, noise=OdometryNoise(**{**NOISE.__dict__, "scale": 16.0}), seed=1)
    assert quiet.cross_track_mean < noisy.cross_track_mean
    assert quiet.localization_error_final < noisy.localization_error_final


def test_ekf_beats_dead_reckoning_with_fixes() -> None:
    noise = OdometryNoise(**{**NOISE.__dict__, "scale": 4.0})
    errs = {}
    for kind in ("odometry", "ekf"):
        reports = [
            _run("kinematic", SQUARE, noise=noise, seed=s, kind=kind, fix_rate=1.0, fix_std=0.2)
            for s in range(3)
        ]
        errs[kind] = np.mean([r.localization_error_mean for r in reports])
    assert errs["ekf"] < errs["odometry"]


@pytest.mark.parametrize("backend", ["kinematic", "physics"])
def test_same_seed_bit_identical(backend: str) -> None:
    path = SQUARE[:3]
    a = _run(backend, path, seed=3, kind="ekf", fix_rate=1.0)
    b = _run(backend, path, seed=3, kind="ekf", fix_rate=1.0)
    c = _run(backend, path, seed=4, kind="ekf", fix_rate=1.0)
    assert np.array_equal(a.true_trajectory, b.true_trajectory)
    assert np.array_equal(a.est_trajectory, b.est_trajectory)
    assert a.time == b.time
    assert not np.array_equal(a.est_trajectory, c.est_trajectory)


def test_two_worlds_interleaved_equal_each_alone() -> None:
    boxes = (Box((1.0, 1.5), (0.3, 0.3)),)
    commands = [(0.4, 0.6 * math.sin(k / 7)) for k in range(60)]

    def solo() -> np.ndarray:
        with World(boxes) as world:
            robot = PhysicsRobot(world, (0, 0, 0))
            out = []
            for v, w in commands:
                robot.command(v, w)
                world.step(_steps(world, 0.05))
                out.append(robot.true_pose())
            return np.array(out)

    alone = solo()
    with World(boxes) as w1, World(boxes) as w2:
        r1 = PhysicsRobot(w1, (0, 0, 0))
        PhysicsRobot(w2, (0.5, 0.5, 1.0))  # a different robot in the other world
        r2 = PhysicsRobot(w2, (0, 0, 0))
        out1 = []
        for v, w in commands:
            r1.command(v, w)
            r2.command(-v, w)
            w2.step(1)
            w1.step(_steps(w1, 0.05))
            w2.step(_steps(w2, 0.05) - 1)
            out1.append(r1.true_pose())
    assert np.array_equal(np.array(out1), alone)


def test_stuck_against_a_wall() -> None:
    """Without recoveries (max_recoveries = 0) a robot held by a wall gives up at once."""
    wall = (Box((2.0, 0.0), (0.1, 1.5)),)
    params = PursuitParams(stuck_time=2.0, max_recoveries=0)
    report = _run("physics", np.array([[0.0, 0.0], [4.0, 0.0]]), obstacles=wall, params=params)
    assert report.status == "stuck"
    # it reaches the wall after about 1.7 m at <= 0.5 m/s, then gives up stuck_time later
    assert report.time <= 1.9 / 0.4 + params.stuck_time
    assert report.true_trajectory[-1, 0] < 1.9  # never passed the wall


def _hover(ctrl: PurePursuit, poses, until: float) -> list[tuple[float, list[int], str]]:
    """Feed ``poses`` in turn every 0.05 s until ``until``; what each update passed."""
    out, t = [], 0.0
    for pose in itertools.cycle(poses):
        if t > until or ctrl.status != "driving":
            break
        ctrl.update_values(*pose, t=t)
        out.append((t, list(ctrl.newly_passed), ctrl.status))
        t += 0.05
    return out


def test_hovering_at_a_sharp_waypoint_counts_it_as_passed() -> None:
    """The estimate hovers 0.15 m from a right-angle vertex (tolerance 0.1 m): no progress, so
    after stuck_time the vertex counts as passed (it is within stuck_reach) and the robot goes
    on to the next one instead of giving up."""
    prm = PursuitParams(stuck_time=2.0, max_recoveries=0)
    ctrl = PurePursuit(prm)
    ctrl.reset(np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]]))
    hover = [(0.85, 0.0, 0.0), (0.88, 0.05, 0.3), (0.86, -0.03, -0.2)]  # 0.12-0.15 m away
    steps = _hover(ctrl, hover, until=6.0)
    passed = [(t, p) for t, p, _ in steps if p]
    assert passed[0][1] == [0]  # the start, at once
    assert passed[1][1] == [1]
    assert passed[1][0] == pytest.approx(prm.stuck_time, abs=0.06)
    assert passed[1][0] < steps[-1][0]  # it drove on after the pass
    # the last vertex is 1 m away: that one is not within reach, so it ends stuck
    assert steps[-1][2] == "stuck"
    # (the jitter resets the clock once more: a 0.05 m better distance counts as progress)
    assert 2 * prm.stuck_time <= steps[-1][0] <= 2 * prm.stuck_time + 0.3


def test_hovering_beyond_reach_is_still_stuck() -> None:
    prm = PursuitParams(stuck_time=1.0, stuck_reach=0.3, max_recoveries=0)
    ctrl = PurePursuit(prm)
    ctrl.reset(np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]]))
    steps = _hover(ctrl, [(0.6, 0.0, 0.0), (0.62, 0.02, 0.1)], until=3.0)  # 0.38-0.4 m away
    assert ctrl.status == "stuck"
    assert ctrl.passed == 1
    assert steps[-1][0] == pytest.approx(prm.stuck_time, abs=0.06)


def test_hovering_at_the_last_waypoint_arrives() -> None:
    ctrl = PurePursuit(PursuitParams(stuck_time=1.0))
    ctrl.reset(np.array([[0.0, 0.0], [1.0, 0.0]]))
    _hover(ctrl, [(0.8, 0.0, 0.0), (0.82, 0.05, 0.0)], until=3.0)  # 0.18-0.2 m short
    assert ctrl.status == "arrived"
    assert ctrl.passed == 2


def test_timeout() -> None:
    report = _run("kinematic", SQUARE, max_time=3.0)
    assert report.status == "timeout"
    assert report.time == pytest.approx(3.0)


def test_kinematic_and_physics_agree_open_loop() -> None:
    commands = [(0.4, 0.8 * math.sin(k / 10)) for k in range(100)]
    with World() as world:
        phys = PhysicsRobot(world, (0, 0, 0.3))
        kw = KinematicWorld(0.05)
        kin = make_robot("kinematic", kw, (0, 0, 0.3))
        gap = []
        for v, w in commands:
            phys.command(v, w)
            kin.command(v, w)
            world.step(_steps(world, 0.05))
            kw.step(1)
            gap.append(np.hypot(*(phys.true_pose()[:2] - kin.true_pose()[:2])))
    assert max(gap) < 0.05  # 5 s, about 2 m driven


def test_kinematic_and_physics_agree_on_a_path() -> None:
    path = np.array([[0, 0], [2, 0], [3, 1], [3, 3]], float)
    kwargs = {
        "noise": OdometryNoise(),
        "est_noise": NOISE,
        "kind": "ekf",
        "fix_rate": 2.0,
        "fix_std": 0.01,
    }
    kin = _run("kinematic", path, **kwargs)
    phys = _run("physics", path, **kwargs)
    assert kin.status == phys.status == "arrived"
    assert phys.time == pytest.approx(kin.time, rel=0.05)
    assert phys.distance == pytest.approx(kin.distance, rel=0.03)
    assert np.max(polyline_distance(phys.true_trajectory[:, :2], kin.true_trajectory[:, :2])) < 0.1


def test_callbacks() -> None:
    waypoints: list[tuple] = []
    ticks: list[float] = []
    report = _run(
        "kinematic",
        SQUARE,
        on_waypoint=lambda i, w, true, est, t: waypoints.append((i, w, true, est, t)),
        on_tick=lambda t, true, est: ticks.append(t),
        tick_every=0.5,
        record_every=0.2,
    )
    assert [w[1] for w in waypoints] == [0, 1, 2, 3, 4]
    assert all(w[0] == 0 for w in waypoints)
    for _, w, true, est, _t in waypoints[1:]:
        assert true.shape == est.shape == (3,)
        # within the acceptance radius: the covariance's, at most acceptance_cap
        assert np.hypot(*(est[:2] - SQUARE[w])) <= PursuitParams().acceptance_cap + 1e-9
    assert np.allclose(np.diff(ticks), 0.5)
    assert len(report.times) == len(report.true_trajectory) == len(report.est_trajectory)
    assert np.allclose(np.diff(report.times)[:-1], 0.2)
    assert ticks[0] == 0.0
    assert waypoints[-1][4] == pytest.approx(report.time)
    assert np.array_equal(report.final_pose, report.true_trajectory[-1])
    assert np.array_equal(report.final_est_pose, report.est_trajectory[-1])
    assert report.localization_mean == report.localization_error_mean


def test_kinematic_robots_on_a_world_match_a_kinematic_world() -> None:
    # the same mission code runs both backends on one World
    a = _run("kinematic", SQUARE, seed=2)
    streams = np.random.SeedSequence(2).spawn(2)
    with World() as world:
        robot = make_robot(
            "kinematic",
            world,
            (0, 0, 0),
            odometry_noise=NOISE,
            rng=np.random.default_rng(streams[0]),
        )
        est = PoseEstimator(
            (0, 0, 0), odometry_noise=NOISE, rng=np.random.default_rng(streams[1]), kind="odometry"
        )
        (b,) = drive(world, [robot], [est], [SQUARE], max_time=120.0)
    assert b.status == a.status == "arrived"
    assert np.allclose(b.final_pose, a.final_pose, atol=1e-9)
    assert b.time == pytest.approx(a.time)


def test_turns_in_place_when_facing_away() -> None:
    ctrl = PurePursuit()
    ctrl.reset(np.array([[0, 0], [-2, 0]], float))
    v, w = ctrl.update(np.array([0.0, 0.0, 0.0]))
    assert v == 0.0
    assert abs(w) == pytest.approx(PursuitParams().max_turn_rate)
    v, w = ctrl.update(np.array([0.0, 0.0, math.pi]))
    assert v > 0
    assert w == pytest.approx(0.0, abs=1e-9)


def test_pure_pursuit_curvature_is_coulters() -> None:
    prm = PursuitParams(lookahead=1.0, max_turn_rate=10.0, slow_distance=0.1)
    ctrl = PurePursuit(prm)
    ctrl.reset(np.array([[0, 0.0], [10, 0.0]]))
    v, w = ctrl.update(np.array([0.0, -0.3, 0.0]))  # 0.3 m right of the path, parallel
    # goal point at arc length 1 -> (1, 0); in the robot frame (1, 0.3): kappa = 2 y / L^2
    assert w / v == pytest.approx(2 * 0.3 / (1 + 0.09))
    assert v == pytest.approx(prm.max_speed)


def test_validation() -> None:
    with pytest.raises(ValueError, match="lookahead"):
        PursuitParams(lookahead=0)
    with pytest.raises(ValueError, match="min_speed"):
        PursuitParams(min_speed=2.0, max_speed=1.0)
    with pytest.raises(ValueError, match="reset"):
        PurePursuit().update(np.zeros(3))
    with pytest.raises(ValueError, match="path"):
        PurePursuit().reset(np.zeros((0, 2)))
    kw = KinematicWorld(0.05)
    robot = make_robot("kinematic", kw, (0, 0, 0))
    est = PoseEstimator((0, 0, 0))
    with pytest.raises(ValueError, match="same length"):
        drive(kw, [robot], [est, est], [SQUARE])
    with pytest.raises(ValueError, match="whole number"):
        drive(kw, [robot], [est], [SQUARE], control_rate=30.0)


def _reference_drive(world, robots, estimators, paths, *, control_rate, max_time):  # type: ignore[no-untyped-def]
    """The driver's loop written with the public, array-based API only (the oracle)."""
    substeps = round(1.0 / (control_rate * world.time_step))
    period = substeps * world.time_step
    ctrls = []
    for path, est in zip(paths, estimators, strict=True):
        ctrls.append(PurePursuit(PursuitParams(dt=period), fix_rate=est.fix_rate))
        ctrls[-1].reset(path)
    n = len(robots)
    status = ["driving"] * n
    true_tr: list[list[np.ndarray]] = [[] for _ in range(n)]
    est_tr: list[list[np.ndarray]] = [[] for _ in range(n)]
    passed: list[list[int]] = [[] for _ in range(n)]
    t0, tick = world.time, 0
    max_ticks = math.floor(max_time / period + 1e-9)
    while True:
        t = world.time - t0
        for i, (robot, est, ctrl) in enumerate(zip(robots, estimators, ctrls, strict=True)):
            if status[i] != "driving":
                continue
            true = robot.true_pose()
            est.predict(robot.read_odometry())
            est.maybe_fix(true, world.time)
            true_tr[i].append(true)
            est_tr[i].append(est.pose)
            if tick >= max_ticks:
                status[i] = "timeout"
                robot.command(0.0, 0.0)
                continue
            v, omega = ctrl.update(est.pose, t, est.covariance)
            passed[i] += ctrl.newly_passed
            if ctrl.status != "driving":
                status[i] = ctrl.status
                robot.command(0.0, 0.0)
            else:
                robot.command(v, omega)
        if "driving" not in status:
            return status, true_tr, est_tr, passed
        world.step(substeps)
        tick += 1


def test_drive_equals_the_plain_public_api_loop() -> None:
    # the driver works on plain floats internally; it must give exactly the numbers of the
    # loop written with read_odometry / predict / maybe_fix / update / command
    noise = OdometryNoise(**{**NOISE.__dict__, "scale": 4.0})
    paths = [SQUARE[:3], SQUARE + 1.0, np.array([[0.0, 3.0], [6.0, 3.5], [6.0, 0.0]])]
    kinds = ("ekf", "odometry", "ukf")

    def team(seed: int):  # type: ignore[no-untyped-def]
        world = KinematicWorld(1.0 / 240.0)
        streams = np.random.SeedSequence(seed).spawn(6)
        robots = [
            make_robot(
                "kinematic",
                world,
                (*path[0], 0.3 * i),
                odometry_noise=noise,
                rng=np.random.default_rng(streams[2 * i]),
                actuation_noise=0.02 * (i == 1),
            )
            for i, path in enumerate(paths)
        ]
        ests = [
            PoseEstimator(
                (*path[0], 0.3 * i),
                odometry_noise=noise,
                fix_rate=1.0,
                fix_std=0.2,
                rng=np.random.default_rng(streams[2 * i + 1]),
                kind=kind,  # type: ignore[arg-type]
            )
            for i, (path, kind) in enumerate(zip(paths, kinds, strict=True))
        ]
        return world, robots, ests

    # (the per-robot API has no collision avoidance: the team's ORCA is off)
    reports = drive(*team(5), paths, max_time=25.0, params=PursuitParams(avoidance=False))
    status, true_tr, est_tr, passed = _reference_drive(
        *team(5), paths, control_rate=20.0, max_time=25.0
    )
    assert [r.status for r in reports] == status
    assert "arrived" in status
    assert "timeout" in status
    for i, rep in enumerate(reports):
        assert np.array_equal(rep.true_trajectory, np.array(true_tr[i]))
        assert np.array_equal(rep.est_trajectory, np.array(est_tr[i]))
        assert list(rep.waypoints_passed) == passed[i]
