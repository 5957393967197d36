"""Tests for sim.robot: geometry, kinematics, both backends, the odometry noise model."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rmipp.sim.physics.robot import (
    TRACK_WIDTH,
    URDF_PATH,
    WHEEL_RADIUS,
    DriveParams,
    KinematicRobot,
    KinematicWorld,
    OdometryIncrement,
    OdometryNoise,
    PhysicsRobot,
    make_robot,
    wrap_angle,
)
from rmipp.sim.physics.world import World, p


def _steps(world, seconds: float) -> int:
    """World steps in ``seconds`` of simulated time (the step is the world's)."""
    return round(seconds / world.time_step)


def test_geometry_constants_match_what_pybullet_loads() -> None:
    with World() as world:
        robot = PhysicsRobot(world, (0, 0, 0))
        cid = world.client
        ys = [p.getJointInfo(robot.body_id, j, physicsClientId=cid)[14][1] for j in robot._wheels]
        assert abs(ys[0] - ys[1]) == pytest.approx(TRACK_WIDTH)
        shapes = p.getCollisionShapeData(robot.body_id, robot._wheels[0], physicsClientId=cid)
        assert shapes[0][2] == p.GEOM_SPHERE
        assert shapes[0][3][0] == pytest.approx(WHEEL_RADIUS)
    assert URDF_PATH.is_file()


@settings(max_examples=50, deadline=None)
@given(v=st.floats(-0.8, 0.8), omega=st.floats(-4.0, 4.0))
def test_command_then_forward_kinematics_round_trip(v: float, omega: float) -> None:
    robot = KinematicRobot((0, 0, 0), params=DriveParams(max_wheel_speed=20.0))
    left, right = robot.command(v, omega)
    got_v = WHEEL_RADIUS * (left + right) / 2
    got_w = WHEEL_RADIUS * (right - left) / TRACK_WIDTH
    peak = max(abs(left), abs(right))
    assert peak <= 20.0 + 1e-9
    if peak < 20.0 - 1e-9:  # not limited: exact
        assert got_v == pytest.approx(v, abs=1e-12)
        assert got_w == pytest.approx(omega, abs=1e-12)
    else:  # limited: same curvature, same direction
        assert got_v * v >= 0
        assert got_w * omega >= 0
        assert got_v * omega == pytest.approx(got_w * v, abs=1e-9)


def test_set_wheel_speeds_clips_each_wheel() -> None:
    robot = KinematicRobot((0, 0, 0), params=DriveParams(max_wheel_speed=5.0))
    robot.set_wheel_speeds(9.0, -1.0)
    assert np.array_equal(robot.wheel_speeds, [5.0, -1.0])
    with pytest.raises(ValueError, match="finite"):
        robot.set_wheel_speeds(math.nan, 0.0)


def test_kinematic_arc_integration_is_exact() -> None:
    v, omega, T = 0.4, 0.7, 3.0
    one = KinematicRobot((1.0, 2.0, 0.3))
    many = KinematicRobot((1.0, 2.0, 0.3))
    one.command(v, omega)
    many.command(v, omega)
    one.step(T)
    for _ in range(300):
        many.step(T / 300)
    assert np.allclose(one.true_pose(), many.true_pose(), atol=1e-12)
    # closed form: circle of radius v / omega about the instantaneous centre
    r = v / omega
    th0 = 0.3
    cx, cy = 1.0 - r * math.sin(th0), 2.0 + r * math.cos(th0)
    th = th0 + omega * T
    expected = [cx + r * math.sin(th), cy - r * math.cos(th), wrap_angle(th)]
    assert np.allclose(one.true_pose(), expected, atol=1e-12)


def test_zero_noise_odometry_reproduces_the_kinematic_pose() -> None:
    robot = KinematicRobot((0.5, -1.0, 2.0), dt=0.05)
    est = robot.true_pose()
    rng = np.random.default_rng(3)
    robot.read_odometry()
    for _ in range(200):
        robot.command(rng.uniform(-0.5, 0.5), rng.uniform(-2, 2))
        robot.step()
        est = robot.read_odometry().apply(est)
    true = robot.true_pose()
    assert np.allclose(est[:2], true[:2], atol=1e-9)
    assert wrap_angle(est[2] - true[2]) == pytest.approx(0.0, abs=1e-9)


def test_physics_robot_tracks_commands_within_3_percent() -> None:
    with World() as world:
        robot = PhysicsRobot(world, (0, 0, 0))
        world.step(_steps(world, 0.25))
        for v, omega in [(0.4, 0.0), (0.3, 0.8), (0.0, 1.5)]:
            robot.command(v, omega)
            world.step(_steps(world, 0.5))  # reach steady state
            a = robot.true_pose()
            world.step(_steps(world, 1.0))
            b = robot.true_pose()
            dth = wrap_angle(b[2] - a[2])
            chord = math.hypot(*(b[:2] - a[:2]))
            half = dth / 2
            arc = chord if abs(half) < 1e-9 else chord * half / math.sin(half)
            # (at the 1/60 s default step a robot turning on the spot drifts about 1.2 cm/s;
            # at 1/240 s it was below 1 cm/s)
            assert arc == pytest.approx(v, rel=0.03, abs=0.015)
            assert dth == pytest.approx(omega, rel=0.03, abs=0.01)


def test_physics_robot_odometry_follows_the_body_closely() -> None:
    # wheel encoders without noise: small systematic slip only (about 1 %)
    with World() as world:
        robot = PhysicsRobot(world, (1.0, 1.0, 0.5))
        world.step(_steps(world, 0.125))
        est = robot.true_pose()
        robot.read_odometry()
        for _ in range(100):
            robot.command(0.4, 0.5)
            world.step(_steps(world, 0.05))
            est = robot.read_odometry().apply(est)
        true = robot.true_pose()
        assert math.hypot(*(est[:2] - true[:2])) < 0.04  # 3.6 cm at 1/60 s, < 3 at 1/240 s
        assert abs(wrap_angle(est[2] - true[2])) < 0.05


def test_odometry_noise_validation_and_scale() -> None:
    with pytest.raises(ValueError, match="alpha3"):
        OdometryNoise(alpha3=-1.0)
    with pytest.raises(ValueError, match="scale"):
        OdometryNoise(scale=math.nan)
    assert OdometryNoise().is_zero
    assert OdometryNoise(alpha1=1, scale=0).is_zero
    base = OdometryNoise(alpha1=0.01, alpha2=0.02, alpha3=0.03, alpha4=0.04, wheel_slip=0.1)
    doubled = OdometryNoise(**{**base.__dict__, "scale": 2.0})
    inc = OdometryIncrement(0.1, 0.5, -0.05, 0.48, 0.52)
    assert np.allclose(doubled.covariance(inc), 2 * base.covariance(inc))


def test_odometry_noise_monte_carlo_matches_covariance() -> None:
    rng = np.random.default_rng(11)
    noise = OdometryNoise(alpha1=0.02, alpha2=0.01, alpha3=0.004, alpha4=0.003)
    d_left, d_right = 0.09, 0.11  # a gentle arc
    samples = np.array(
        [
            [i.rot1, i.trans, i.rot2]
            for i in (noise.corrupt(d_left, d_right, rng) for _ in range(20000))
        ]
    )
    nominal = noise.corrupt(d_left, d_right, np.random.default_rng(0))
    clean = OdometryNoise().corrupt(d_left, d_right, rng)
    assert np.allclose(samples.mean(axis=0), [clean.rot1, clean.trans, clean.rot2], atol=3e-3)
    cov = np.cov(samples.T)
    assert np.allclose(np.diag(cov), np.diag(noise.covariance(clean)), rtol=0.05)
    assert isinstance(nominal, OdometryIncrement)


def test_wheel_slip_monte_carlo_matches_linearised_covariance() -> None:
    rng = np.random.default_rng(12)
    noise = OdometryNoise(wheel_slip=0.05)
    clean = OdometryNoise().corrupt(0.2, 0.2, rng)
    samples = np.array(
        [[i.rot1, i.trans, i.rot2] for i in (noise.corrupt(0.2, 0.2, rng) for _ in range(20000))]
    )
    assert np.allclose(np.cov(samples.T), noise.covariance(clean), rtol=0.06, atol=2e-5)


def test_noise_does_not_depend_on_the_read_rate() -> None:
    # variance over a 1 m straight run is the same read once or in 20 pieces
    noise = OdometryNoise(alpha3=0.01, wheel_slip=0.05)
    rng = np.random.default_rng(5)

    def total(pieces: int) -> float:
        return sum(noise.corrupt(1 / pieces, 1 / pieces, rng).trans for _ in range(pieces))

    once = np.array([total(1) for _ in range(4000)])
    twenty = np.array([total(20) for _ in range(4000)])
    expected = 0.01 + 0.05**2 / 2  # alpha3 * 1 m + slip variance of the mean of two wheels
    assert once.var() == pytest.approx(expected, rel=0.08)
    assert twenty.var() == pytest.approx(expected, rel=0.08)


@pytest.mark.parametrize("backend", ["kinematic", "physics"])
def test_same_seed_same_odometry(backend: str) -> None:
    noise = OdometryNoise(alpha1=0.01, alpha3=0.01, wheel_slip=0.02)

    def run(seed: int) -> np.ndarray:
        world = World() if backend == "physics" else KinematicWorld(0.05)
        with world:
            robot = make_robot(backend, world, (0, 0, 0), odometry_noise=noise, rng=seed)
            out = []
            for k in range(40):
                robot.command(0.3, 0.4 * math.sin(k / 5))
                world.step(_steps(world, 0.05))
                inc = robot.read_odometry()
                out.append([inc.rot1, inc.trans, inc.rot2, *robot.true_pose()])
            return np.array(out)

    a, b, c = run(1), run(1), run(2)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)


def test_actuation_noise_is_seeded_and_perturbs_the_motion() -> None:
    def run(noise: float, seed: int) -> np.ndarray:
        robot = KinematicRobot((0, 0, 0), rng=seed, actuation_noise=noise)
        robot.command(0.4, 0.2)
        for _ in range(50):
            robot.step(0.1)
        return robot.true_pose()

    assert np.array_equal(run(0.1, 4), run(0.1, 4))
    assert not np.allclose(run(0.1, 4), run(0.0, 4))


def test_make_robot_and_validation() -> None:
    kw = KinematicWorld(0.1)
    robot = make_robot("kinematic", kw, (0, 0, 0))
    assert kw.robots == [robot]
    assert robot.dt == 0.1
    robot.command(0.5, 0.0)
    kw.step(10)
    assert kw.time == pytest.approx(1.0)
    assert robot.true_pose()[0] == pytest.approx(0.5)
    with World() as world:
        assert isinstance(make_robot("physics", world, (0, 0, 0)), PhysicsRobot)
        kin = make_robot("kinematic", world, (0, 0, 0))
        kin.command(0.5, 0.0)
        world.step(_steps(world, 1.0))  # no physics robots: only the kinematic ones move
        assert kin.true_pose()[0] == pytest.approx(0.5)
    with pytest.raises(ValueError, match="KinematicWorld or a World"):
        make_robot("kinematic", object(), (0, 0, 0))  # type: ignore[arg-type]
    assert DriveParams(max_speed=0.5).max_wheel_speed == pytest.approx(0.5 / WHEEL_RADIUS)
    assert DriveParams(max_wheel_speed=10.0).max_speed == pytest.approx(10.0 * WHEEL_RADIUS)
    with pytest.raises(ValueError, match="max_speed"):
        DriveParams(max_speed=-1.0)
    with pytest.raises(ValueError, match="needs a World"):
        make_robot("physics", kw, (0, 0, 0))
    with pytest.raises(ValueError, match="backend"):
        make_robot("wheels", kw, (0, 0, 0))  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="pose"):
        KinematicRobot((0, 0))
    with pytest.raises(ValueError, match="max_wheel_speed"):
        DriveParams(max_wheel_speed=0)
    with pytest.raises(ValueError, match="rng"):
        KinematicRobot((0, 0, 0), rng="seed")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="n must be"):
        kw.step(-1)
