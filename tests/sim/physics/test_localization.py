"""Tests for sim.localization: Jacobians, EKF/UKF prediction and fix updates."""

from __future__ import annotations

import math

import numpy as np
import pytest
from filterpy.kalman import ExtendedKalmanFilter
from hypothesis import given, settings
from hypothesis import strategies as st

from rmipp.sim.physics import kernel
from rmipp.sim.physics.localization import PoseEstimator, motion_jacobians
from rmipp.sim.physics.robot import OdometryIncrement, OdometryNoise, wrap_angle


def test_jacobians_match_finite_differences() -> None:
    pose = np.array([1.0, -2.0, 0.7])
    inc = OdometryIncrement(0.2, 0.5, -0.1)
    G, V = motion_jacobians(pose, inc)
    h = 1e-6
    for j in range(3):
        dp = np.zeros(3)
        dp[j] = h
        num = (inc.apply(pose + dp) - inc.apply(pose - dp)) / (2 * h)
        assert np.allclose(G[:, j], num, atol=1e-7)
    u = np.array([inc.rot1, inc.trans, inc.rot2])
    for j in range(3):
        du = np.zeros(3)
        du[j] = h
        plus = OdometryIncrement(*(u + du)).apply(pose)
        minus = OdometryIncrement(*(u - du)).apply(pose)
        assert np.allclose(V[:, j], (plus - minus) / (2 * h), atol=1e-7)


@pytest.mark.parametrize("kind", ["ekf", "ukf", "odometry"])
def test_prediction_composes_increments(kind: str) -> None:
    est = PoseEstimator((0, 0, 3.0), kind=kind)  # type: ignore[arg-type]
    pose = np.array([0.0, 0.0, 3.0])
    for k in range(30):
        inc = OdometryIncrement(0.05, 0.1, 0.05 * math.cos(k))
        est.predict(inc)
        pose = inc.apply(pose)
    assert np.allclose(est.pose[:2], pose[:2], atol=1e-9)
    assert wrap_angle(est.pose[2] - pose[2]) == pytest.approx(0.0, abs=1e-9)
    assert -math.pi <= est.pose[2] < math.pi


@settings(max_examples=60, deadline=None)
@given(
    theta=st.floats(-4.0, 4.0),
    motion=st.tuples(st.floats(-0.5, 0.5), st.floats(-1.0, 1.0), st.floats(-0.5, 0.5)),
    wheels=st.tuples(st.floats(-0.3, 0.3), st.floats(-0.3, 0.3)),
    slip=st.sampled_from([0.0, 0.05]),
    seed=st.integers(0, 2**16),
)
def test_closed_form_prediction_equals_filterpy_predict(
    theta: float, motion: tuple, wheels: tuple, slip: float, seed: int
) -> None:
    # oracle: filterpy's own EKF predict, P = F P F^T + Q with F = G and Q = V M V^T
    noise = OdometryNoise(alpha1=0.01, alpha2=0.02, alpha3=0.005, alpha4=0.003, wheel_slip=slip)
    A = np.random.default_rng(seed).standard_normal((3, 3))
    P0 = A @ A.T + 1e-3 * np.eye(3)
    start = np.array([0.3, -1.2, theta])
    inc = OdometryIncrement(*motion, *wheels)
    est = PoseEstimator(start, P0, odometry_noise=noise)
    est.predict(inc)
    G, V = motion_jacobians(start, inc)
    ref = ExtendedKalmanFilter(dim_x=3, dim_z=2)
    ref.x = start.reshape(3, 1)
    ref.P = P0.copy()
    ref.F = G
    ref.Q = V @ noise.covariance(inc) @ V.T
    ref.predict()
    assert np.allclose(est.covariance, ref.P, rtol=1e-12, atol=1e-14)
    assert np.allclose(est.pose[:2], inc.apply(start)[:2], rtol=0, atol=1e-12)
    assert wrap_angle(est.pose[2] - inc.apply(start)[2]) == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("kind", ["ekf", "ukf"])
def test_predicted_covariance_matches_monte_carlo(kind: str) -> None:
    noise = OdometryNoise(alpha1=0.002, alpha2=0.001, alpha3=0.0005, alpha4=0.0005)
    P0 = np.diag([0.01, 0.02, 0.005])
    start = np.array([1.0, 2.0, 0.4])
    est = PoseEstimator(start, P0, odometry_noise=noise, kind=kind)  # type: ignore[arg-type]
    incs = [OdometryNoise().corrupt(0.1, 0.12, np.random.default_rng(0)) for _ in range(10)]
    for inc in incs:
        est.predict(inc)
    rng = np.random.default_rng(9)
    m = 20000
    poses = rng.multivariate_normal(start, P0, size=m)
    for inc in incs:
        for i in range(m):
            wheel = noise.corrupt(inc.d_left, inc.d_right, rng)
            poses[i] = wheel.apply(poses[i])
    mc_cov = np.cov(poses.T)
    assert np.allclose(est.covariance, mc_cov, rtol=0.1, atol=2e-4)


def test_fix_update_equals_closed_form_kalman_update() -> None:
    P0 = np.array([[0.04, 0.01, 0.0], [0.01, 0.09, 0.02], [0.0, 0.02, 0.05]])
    mu = np.array([1.0, 1.0, 0.2])
    est = PoseEstimator(mu, P0, fix_std=0.3)
    z = np.array([1.2, 0.7])
    est.update_fix(z)
    H = np.array([[1, 0, 0], [0, 1, 0]], float)
    R = 0.09 * np.eye(2)
    K = P0 @ H.T @ np.linalg.inv(H @ P0 @ H.T + R)
    assert np.allclose(est.pose, mu + K @ (z - mu[:2]))
    assert np.allclose(est.covariance, (np.eye(3) - K @ H) @ P0)
    dead = PoseEstimator(mu, P0, kind="odometry")
    dead.update_fix(z)
    assert np.allclose(dead.pose, mu)
    assert dead.fixes_used == 0


def test_fix_schedule_and_seed() -> None:
    est = PoseEstimator((0, 0, 0), fix_rate=2.0, fix_std=0.1, rng=5)
    got = [est.maybe_fix((1.0, 1.0, 0.0), k * 0.05) is not None for k in range(201)]
    assert sum(got) == 21  # t = 0, 0.5, ..., 10
    assert est.fixes_used == 21
    a = PoseEstimator((0, 0, 0), fix_rate=1.0, rng=8).maybe_fix((0, 0, 0), 0.0)
    b = PoseEstimator((0, 0, 0), fix_rate=1.0, rng=8).maybe_fix((0, 0, 0), 0.0)
    assert a is not None
    assert np.array_equal(a, b)
    assert PoseEstimator((0, 0, 0)).maybe_fix((0, 0, 0), 5.0) is None


def test_fixes_pull_a_drifted_estimate_back() -> None:
    rng = np.random.default_rng(1)
    noise = OdometryNoise(alpha1=0.01, alpha3=0.01, wheel_slip=0.05)
    true = np.zeros(3)
    kinds = {
        k: PoseEstimator(true, odometry_noise=noise, fix_rate=1.0, fix_std=0.2, rng=3, kind=k)
        for k in ("ekf", "ukf", "odometry")
    }
    errors = {k: [] for k in kinds}
    for step in range(600):
        t = step * 0.05
        inc = OdometryNoise().corrupt(0.02, 0.021, rng)
        true = inc.apply(true)
        noisy = noise.corrupt(inc.d_left, inc.d_right, rng)
        for kind, est in kinds.items():
            est.predict(noisy)
            est.maybe_fix(true, t)
            errors[kind].append(math.hypot(*(est.pose[:2] - true[:2])))
    mean = {k: np.mean(v) for k, v in errors.items()}
    assert mean["ekf"] < mean["odometry"]
    assert mean["ukf"] < mean["odometry"]


def test_validation() -> None:
    with pytest.raises(ValueError, match="initial_pose"):
        PoseEstimator((0, 0))
    with pytest.raises(ValueError, match="initial_cov"):
        PoseEstimator((0, 0, 0), np.ones((2, 2)))
    with pytest.raises(ValueError, match="semi-definite"):
        PoseEstimator((0, 0, 0), -np.eye(3))
    with pytest.raises(ValueError, match="kind"):
        PoseEstimator((0, 0, 0), kind="pf")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="fix_rate"):
        PoseEstimator((0, 0, 0), fix_rate=-1)
    with pytest.raises(ValueError, match="fix_std"):
        PoseEstimator((0, 0, 0), fix_std=0)
    est = PoseEstimator((0, 0, 0))
    with pytest.raises(ValueError, match="OdometryIncrement"):
        est.predict((0, 1, 0))  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="fix"):
        est.update_fix((1.0,))


@settings(max_examples=200, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), scale=st.sampled_from([1e-6, 1e-2, 1.0, 30.0]))
def test_kernel_fix_update_is_filterpys_update(seed: int, scale: float) -> None:
    """The closed form of the kernel against filterpy's ExtendedKalmanFilter.update (Joseph
    form, numpy and scipy products), R = r I_2: equal to rounding, symmetric exactly."""
    rng = np.random.default_rng(seed)
    x = rng.normal(0.0, 5.0, size=(3, 1))
    x[2] = rng.uniform(-3.0, 3.0)
    a = rng.normal(size=(3, 3)) * math.sqrt(scale)
    P = a @ a.T + 1e-9 * np.eye(3)
    z = x[:2] + rng.normal(0.0, 1.0, size=(2, 1))
    r = float(rng.uniform(1e-3, 1.0))
    ekf = ExtendedKalmanFilter(dim_x=3, dim_z=2)
    ekf.x, ekf.P = x.copy(), P.copy()
    H = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    ekf.update(z, HJacobian=lambda s: H, Hx=lambda s: H @ s, R=r * np.eye(2),
               residual=np.subtract)
    iu = np.triu_indices(3)
    out = kernel.ekf_fix(*x[:, 0].tolist(), *P[iu].tolist(), *z[:, 0].tolist(), r)
    np.testing.assert_allclose(out[:2], ekf.x[:2, 0], rtol=1e-12, atol=1e-12)
    assert math.isclose(math.remainder(out[2] - ekf.x[2, 0], 2 * math.pi), 0.0, abs_tol=1e-12)
    assert -math.pi <= out[2] < math.pi
    np.testing.assert_allclose(out[3:], ekf.P[iu], rtol=1e-9, atol=1e-12 * np.abs(P).max())
    assert not np.array_equal(out[:2], x[:2, 0])  # the fix moved the estimate
