"""The kernel's scalar equations against independent forms: CPython's hypot, the EKF's matrix
products, the arc integration by fine steps, the command limits' laws."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from rmipp.sim.physics import kernel
from rmipp.sim.physics.chassis import TRACK_WIDTH, WHEEL_RADIUS

finite = st.floats(-1e6, 1e6, allow_nan=False)


def test_hypot_is_cpythons_bit_for_bit() -> None:
    rng = np.random.default_rng(0)
    a = rng.normal(size=20_000) * 10.0 ** rng.integers(-8, 8, 20_000)
    b = rng.normal(size=20_000) * 10.0 ** rng.integers(-8, 8, 20_000)
    a[:50], b[50:100] = 0.0, 0.0
    for x, y in zip(a.tolist(), b.tolist(), strict=True):
        assert kernel.hypot(x, y) == math.hypot(x, y), (x, y)
    assert kernel.hypot(math.inf, math.nan) == math.inf
    assert math.isnan(kernel.hypot(1.0, math.nan))


@settings(max_examples=200, deadline=None)
@given(x=finite, y=finite)
def test_hypot_on_any_pair(x: float, y: float) -> None:
    assert kernel.hypot(x, y) == math.hypot(x, y)


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), slip=st.booleans())
def test_ekf_predict_equals_the_matrix_form(seed: int, slip: bool) -> None:
    """mu' = g(mu, u), P' = G P G^T + V M V^T (Thrun et al. 2005, Table 7.2)."""
    rng = np.random.default_rng(seed)
    mean = rng.normal(size=3)
    A = rng.normal(size=(3, 3))
    P = A @ A.T
    rot1, trans, rot2 = rng.normal(size=3) * (0.1, 0.05, 0.1)
    dl, dr = rng.normal(size=2) * 0.05
    b = rng.uniform(0, 0.05, 4)
    k = rng.uniform(0, 1e-3) if slip else 0.0
    M = np.array(kernel.odometry_covariance(rot1, trans, rot2, dl, dr, *b, k, slip, TRACK_WIDTH))
    # M from its definition: Thrun's diagonal plus J diag(k |dl|, k |dr|) J^T
    J = np.array([[-0.5 / TRACK_WIDTH, 0.5 / TRACK_WIDTH], [0.5, 0.5],
                  [-0.5 / TRACK_WIDTH, 0.5 / TRACK_WIDTH]])
    full = np.diag([b[0] * abs(rot1) + b[1] * abs(trans),
                    b[2] * abs(trans) + b[3] * (abs(rot1) + abs(rot2)),
                    b[0] * abs(rot2) + b[1] * abs(trans)])
    full += J @ np.diag([k * abs(dl), k * abs(dr)]) @ J.T
    iu = np.triu_indices(3)
    np.testing.assert_allclose(M, full[iu], rtol=1e-12, atol=1e-18)
    out = kernel.ekf_predict(*mean, *P[iu], rot1, trans, rot2, *M)
    h = mean[2] + rot1
    G = np.array([[1, 0, -trans * math.sin(h)], [0, 1, trans * math.cos(h)], [0, 0, 1]])
    V = np.array([[-trans * math.sin(h), math.cos(h), 0], [trans * math.cos(h), math.sin(h), 0],
                  [1, 0, 1]])
    want = G @ P @ G.T + V @ full @ V.T
    np.testing.assert_allclose(out[3:], want[iu], rtol=1e-10, atol=1e-14)
    np.testing.assert_allclose(out[:2], mean[:2] + trans * np.array([math.cos(h), math.sin(h)]))
    assert math.isclose(math.remainder(out[2] - (h + rot2), 2 * math.pi), 0.0, abs_tol=1e-12)
    assert -math.pi <= out[2] < math.pi


@settings(max_examples=60, deadline=None)
@given(wl=st.floats(-20, 20), wr=st.floats(-20, 20), th=st.floats(-3.1, 3.1))
def test_arc_step_equals_fine_integration(wl: float, wr: float, th: float) -> None:
    x, y, th2 = kernel.arc_step(1.0, 2.0, th, wl, wr, 0.05, WHEEL_RADIUS, TRACK_WIDTH)
    v, omega = WHEEL_RADIUS * (wl + wr) / 2, WHEEL_RADIUS * (wr - wl) / TRACK_WIDTH
    n = 20_000
    ts = (np.arange(n) + 0.5) * (0.05 / n)
    fx = 1.0 + np.sum(v * np.cos(th + omega * ts)) * 0.05 / n
    fy = 2.0 + np.sum(v * np.sin(th + omega * ts)) * 0.05 / n
    assert math.isclose(x, fx, abs_tol=1e-9)
    assert math.isclose(y, fy, abs_tol=1e-9)
    assert math.isclose(math.remainder(th2 - th - omega * 0.05, 2 * math.pi), 0, abs_tol=1e-12)


@settings(max_examples=100, deadline=None)
@given(v=st.floats(-5, 5), omega=st.floats(-20, 20), lim=st.floats(0.5, 30))
def test_wheel_command_keeps_the_curvature_within_the_limit(v, omega, lim) -> None:
    left, right = kernel.wheel_command(v, omega, lim, WHEEL_RADIUS, TRACK_WIDTH)
    assert abs(left) <= lim
    assert abs(right) <= lim
    want_l = (v - omega * TRACK_WIDTH / 2) / WHEEL_RADIUS
    want_r = (v + omega * TRACK_WIDTH / 2) / WHEEL_RADIUS
    scale = min(1.0, lim / max(abs(want_l), abs(want_r), 1e-300))
    assert math.isclose(left, want_l * scale, rel_tol=1e-12, abs_tol=1e-12)
    assert math.isclose(right, want_r * scale, rel_tol=1e-12, abs_tol=1e-12)
