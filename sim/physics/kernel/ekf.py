"""The kernel's EKF: the prediction with the odometry model and the update with a position fix.

Thrun et al. 2005, Tables 7.2 and 3.3, written out on the floats of the mean and the
covariance's upper triangle (:func:`ekf_predict`, :func:`ekf_fix`)."""

from __future__ import annotations

import math

from rmipp.sim.physics.kernel.jit import kernel_jit as _jit

_PI = math.pi
_TWO_PI = 2.0 * math.pi


@_jit
def ekf_predict(
    mx: float, my: float, mth: float,
    p11: float, p12: float, p13: float, p22: float, p23: float, p33: float,
    rot1: float, trans: float, rot2: float,
    m11: float, m12: float, m13: float, m22: float, m23: float, m33: float,
) -> tuple[float, float, float, float, float, float, float, float, float]:
    """EKF prediction with the odometry model (Thrun et al. 2005, Table 7.2): the mean
    ``g(mu, u)`` and ``G P G^T + V M V^T`` written out with the sparsity of
    ``G = [[1, 0, ga], [0, 1, gb], [0, 0, 1]]`` and ``V = [[ga, c, 0], [gb, s, 0], [1, 0, 1]]``.
    Returns the mean (heading wrapped) and the covariance's upper triangle."""
    heading = mth + rot1
    c, s = math.cos(heading), math.sin(heading)
    ga, gb = -trans * s, trans * c
    q13 = p13 + ga * p33  # G P G^T
    q23 = p23 + gb * p33
    n11 = p11 + ga * p13 + ga * q13
    n12 = p12 + ga * p23 + gb * q13
    n22 = p22 + gb * p23 + gb * q23
    w1a, w1b = m11 * ga + m12 * c, m12 * ga + m22 * c  # the columns of M V^T
    w2a, w2b = m11 * gb + m12 * s, m12 * gb + m22 * s
    w3a, w3b, w3c = m11 + m13, m12 + m23, m13 + m33
    th = (heading + rot2 + _PI) % _TWO_PI - _PI
    return (
        mx + trans * c, my + trans * s, (th + _PI) % _TWO_PI - _PI,
        n11 + (ga * w1a + c * w1b), n12 + (ga * w2a + c * w2b), q13 + (ga * w3a + c * w3b),
        n22 + (gb * w2a + s * w2b), q23 + (gb * w3a + s * w3b), p33 + (w3a + w3c),
    )


@_jit
def ekf_fix(
    mx: float, my: float, mth: float,
    p11: float, p12: float, p13: float, p22: float, p23: float, p33: float,
    zx: float, zy: float, r: float,
) -> tuple[float, float, float, float, float, float, float, float, float]:
    """EKF update with a position fix ``z = (zx, zy)`` of variance ``r`` per coordinate
    (Thrun et al. 2005, Table 3.3, ``H = [I_2 0]``): ``K = P H^T (H P H^T + R)^-1``, the mean
    ``mu + K (z - H mu)`` (heading wrapped) and the Joseph form ``(I - K H) P (I - K H)^T +
    K R K^T`` (filterpy's ``ExtendedKalmanFilter.update``), written out; its upper triangle is
    computed, so the result is symmetric by construction."""
    s11, s12, s22 = p11 + r, p12, p22 + r  # S = H P H^T + R
    det = s11 * s22 - s12 * s12
    i11, i12, i22 = s22 / det, -s12 / det, s11 / det
    k11, k12 = p11 * i11 + p12 * i12, p11 * i12 + p12 * i22  # K = P H^T S^-1, (3, 2)
    k21, k22 = p12 * i11 + p22 * i12, p12 * i12 + p22 * i22
    k31, k32 = p13 * i11 + p23 * i12, p13 * i12 + p23 * i22
    y1, y2 = zx - mx, zy - my
    th = mth + (k31 * y1 + k32 * y2)
    a11, a12, a21, a22, a31, a32 = 1.0 - k11, -k12, -k21, 1.0 - k22, -k31, -k32  # I - K H
    b11, b12, b13 = a11 * p11 + a12 * p12, a11 * p12 + a12 * p22, a11 * p13 + a12 * p23
    b21, b22, b23 = a21 * p11 + a22 * p12, a21 * p12 + a22 * p22, a21 * p13 + a22 * p23
    b31 = a31 * p11 + a32 * p12 + p13  # the rows of (I - K H) P
    b32, b33 = a31 * p12 + a32 * p22 + p23, a31 * p13 + a32 * p23 + p33
    return (
        mx + (k11 * y1 + k12 * y2), my + (k21 * y1 + k22 * y2), (th + _PI) % _TWO_PI - _PI,
        b11 * a11 + b12 * a12 + r * (k11 * k11 + k12 * k12),
        b11 * a21 + b12 * a22 + r * (k11 * k21 + k12 * k22),
        b11 * a31 + b12 * a32 + b13 + r * (k11 * k31 + k12 * k32),
        b21 * a21 + b22 * a22 + r * (k21 * k21 + k22 * k22),
        b21 * a31 + b22 * a32 + b23 + r * (k21 * k31 + k22 * k32),
        b31 * a31 + b32 * a32 + b33 + r * (k31 * k31 + k32 * k32),
    )
