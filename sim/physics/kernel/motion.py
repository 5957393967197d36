"""The kernel's scalar equations of motion: wheel commands, the arc of the kinematic twin, odometry.

The wheel commands and their limits (:func:`wheel_command`), the exact arc integration of the
kinematic twin (:func:`arc_step`), odometry and its noise (:func:`odometry_increment`,
:func:`odometry_covariance`, Thrun et al. 2005, sec. 5.4), and :func:`hypot`, CPython's algorithm
for ``math.hypot`` (which differs from the C library's in the last bit), on plain floats. No
fast-math: every operation is IEEE double in the order written, so the numbers equal those of
the same expressions evaluated by CPython, bit for bit."""

from __future__ import annotations

import math

from rmipp.sim.physics.kernel.jit import kernel_jit as _jit

_PI = math.pi
_TWO_PI = 2.0 * math.pi
_DBL_MIN = 2.2250738585072014e-308


@_jit
def _two_product(x: float, y: float) -> tuple[float, float]:
    """x * y as an unevaluated sum hi + lo (Dekker 1971, mul12, with Veltkamp's split)."""
    t = x * 134217729.0
    xh = t - (t - x)
    xl = x - xh
    t = y * 134217729.0
    yh = t - (t - y)
    yl = y - yh
    p = xh * yh
    q = xh * yl + xl * yh
    z = p + q
    return z, p - z + q + xl * yl


@_jit
def hypot(a: float, b: float) -> float:
    """sqrt(a^2 + b^2) as CPython 3.11's ``math.hypot`` computes it, bit for bit.

    Lossless scaling by a power of two, the squares as double-length products (Dekker 1971),
    a compensated sum, the square root and one differential correction (Borges 2019, "An
    improved algorithm for hypot(a, b)"). The C library's ``hypot`` (what numba's
    ``math.hypot`` calls) differs from it in the last bit in about 0.2 % of cases; checked
    against ``math.hypot`` on random pairs in ``tests/sim/physics/test_kernel.py``.
    """
    a, b = abs(a), abs(b)
    if math.isinf(a) or math.isinf(b):
        return math.inf
    if math.isnan(a) or math.isnan(b):
        return math.nan
    big = a if a > b else b
    if big == 0.0:
        return big
    post = 1.0
    _, e = math.frexp(big)
    if e < -1023:  # subnormal: scale to normal numbers first
        a, b, big, post = a / _DBL_MIN, b / _DBL_MIN, big / _DBL_MIN, _DBL_MIN
        _, e = math.frexp(big)
    scale = math.ldexp(1.0, -e)
    csum, frac1, frac2 = 1.0, 0.0, 0.0
    for v in (a * scale, b * scale):
        hi, lo = _two_product(v, v)
        s = csum + hi
        frac2 += (csum - s) + hi
        csum = s
        frac1 += lo
    h = math.sqrt(csum - 1.0 + (frac1 + frac2))
    hi, lo = _two_product(-h, h)
    s = csum + hi
    frac2 += (csum - s) + hi
    frac1 += lo
    h += (s - 1.0 + (frac1 + frac2)) / (2.0 * h)
    return post * (h / scale)


@_jit
def wheel_command(
    v: float, omega: float, lim: float, radius: float, track: float
) -> tuple[float, float]:
    """Wheel rates for speed ``v`` and turn rate ``omega`` (inverse kinematics
    ``w = (v -+ omega b / 2) / r``), both scaled down by one factor when a wheel would exceed
    ``lim`` (the curvature is kept), then clipped to ``[-lim, lim]``."""
    half = 0.5 * omega * track
    left = (v - half) / radius
    right = (v + half) / radius
    al, ar = abs(left), abs(right)
    peak = ar if ar > al else al
    if peak > lim:
        factor = lim / peak
        left *= factor
        right *= factor
    left = -lim if -lim > left else left
    left = lim if lim < left else left
    right = -lim if -lim > right else right
    right = lim if lim < right else right
    return left, right


@_jit
def arc_step(
    x: float, y: float, th: float, wl: float, wr: float, dt: float, radius: float, track: float
) -> tuple[float, float, float]:
    """The pose after ``dt`` at constant wheel rates: exact integration along the circular
    arc of ``v = r (w_l + w_r) / 2``, ``omega = r (w_r - w_l) / b`` (a straight line when the
    turn is below 1e-9 rad); the heading wrapped to [-pi, pi)."""
    v = radius * 0.5 * (wl + wr)
    omega = radius * (wr - wl) / track
    dth = omega * dt
    if abs(dth) < 1e-9:
        x += v * dt * math.cos(th + 0.5 * dth)
        y += v * dt * math.sin(th + 0.5 * dth)
    else:
        r = v / omega
        x += r * (math.sin(th + dth) - math.sin(th))
        y -= r * (math.cos(th + dth) - math.cos(th))
    return x, y, (th + dth + _PI) % _TWO_PI - _PI


@_jit
def odometry_increment(
    d_left: float, d_right: float, z0: float, z1: float, z2: float, z3: float, z4: float,
    slip: float, a1: float, a2: float, a3: float, a4: float, track: float,
) -> tuple[float, float, float, float, float]:
    """Noisy ``(rot1, trans, rot2, d_left, d_right)`` for true wheel travels (m), from five
    standard normals (:class:`~rmipp.sim.physics.odometry.OdometryNoise`): slip on each wheel
    (``slip sqrt|d| z``), the arc they trace as rot1 = rot2 = half the turn and the chord,
    then Thrun et al. 2005 (Table 5.6) with variances linear in the motion."""
    dl = d_left + slip * math.sqrt(abs(d_left)) * z0
    dr = d_right + slip * math.sqrt(abs(d_right)) * z1
    half = 0.5 * ((dr - dl) / track)
    ds = 0.5 * (dl + dr)
    sinc = 1.0 - half * half / 6.0 if abs(half) < 1e-6 else math.sin(half) / half
    rot1, trans, rot2 = half, ds * sinc, half
    r1, tr, r2 = abs(rot1), abs(trans), abs(rot2)
    rot1 += math.sqrt(a1 * r1 + a2 * tr) * z2
    trans += math.sqrt(a3 * tr + a4 * (r1 + r2)) * z3
    rot2 += math.sqrt(a1 * r2 + a2 * tr) * z4
    return rot1, trans, rot2, dl, dr


@_jit
def odometry_covariance(
    rot1: float, trans: float, rot2: float, d_left: float, d_right: float,
    b1: float, b2: float, b3: float, b4: float, slip_k: float, has_slip: bool, track: float,
) -> tuple[float, float, float, float, float, float]:
    """Upper triangle ``(M11, M12, M13, M22, M23, M33)`` of the covariance of (rot1, trans,
    rot2): Thrun's diagonal, plus the wheel-slip variances ``slip_k |d|`` mapped through the
    linearised arc kinematics when ``has_slip``."""
    r1, tr, r2 = abs(rot1), abs(trans), abs(rot2)
    v_r1 = b1 * r1 + b2 * tr
    v_tr = b3 * tr + b4 * (r1 + r2)
    v_r2 = b1 * r2 + b2 * tr
    if not has_slip:
        return v_r1, 0.0, 0.0, v_tr, 0.0, v_r2
    vl, vr = slip_k * abs(d_left), slip_k * abs(d_right)
    hb = 0.5 / track
    c_rr = hb * hb * (vl + vr)
    c_rt = 0.5 * hb * (vr - vl)
    return v_r1 + c_rr, c_rt, c_rr, v_tr + 0.25 * (vl + vr), c_rt, v_r2 + c_rr
