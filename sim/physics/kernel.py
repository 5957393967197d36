"""The driving kernel: one robot's control tick, and the team's, compiled once (numba).

Every equation of the driving loop is written here once, as a scalar function on plain floats:
the wheel commands and their limits (:func:`wheel_command`), the exact arc integration of the
kinematic twin (:func:`arc_step`), odometry and its noise (:func:`odometry_increment`,
:func:`odometry_covariance`, Thrun et al. 2005, sec. 5.4), the EKF prediction
(:func:`ekf_predict`, Table 7.2), pure pursuit (:func:`pursue`, Coulter 1992) with the
acceptance radius from the covariance (:func:`acceptance_radius`) and the recovery
(:func:`_recover`), and reciprocal collision avoidance (:func:`orca_half_plane`,
:func:`lp_closest`, :func:`lp_least_violation`; van den Berg et al. 2011). The classes
of :mod:`rmipp.sim.physics.robot`, :mod:`~rmipp.sim.physics.odometry`,
:mod:`~rmipp.sim.physics.localization` and :mod:`~rmipp.sim.physics.pursuit` call them for one
robot; :func:`run_team` applies them to every row of the team's state arrays (``(n, k)``, as
VMAS keeps its agents' state), tick after tick, until the drive ends or needs the caller
(:mod:`rmipp.sim.physics.team_drive`).

All compiled code lives in this one file: numba's on-disk cache (``cache=True``) is keyed by
the source file of the function it compiled, and would not see a change in a callee defined
elsewhere. No fast-math: every operation is IEEE double in the order written, so the numbers
equal those of the same expressions evaluated by CPython, bit for bit (:func:`hypot` is
CPython's algorithm for ``math.hypot``, which differs from the C library's in the last bit).

State layout: the column indices below name the columns of ``F`` (floats, per robot), ``N``
(integers, per robot), ``C`` (constants, per robot), ``PF``/``PI`` (path tables, one row per
vertex of every robot's path), ``prm`` (pursuit parameters) and the loop registers ``L``/``G``.
"""

from __future__ import annotations

import math

from numba import njit

__all__ = [
    "acceptance_radius",
    "arc_step",
    "ekf_fix",
    "ekf_predict",
    "hypot",
    "lp_closest",
    "lp_least_violation",
    "odometry_covariance",
    "odometry_increment",
    "orca_half_plane",
    "pursue",
    "run_team",
    "wheel_command",
]

_jit = njit(cache=True, nogil=True)
_PI = math.pi
_TWO_PI = 2.0 * math.pi
_DBL_MIN = 2.2250738585072014e-308

# F: per-robot floats
X, Y, TH, AL, AR, LL, LR, CL, CR = range(9)  # true pose, wheel angles, last read, commands
MX, MY, MTH, P11, P12, P13, P22, P23, P33 = range(9, 18)  # estimate and covariance
PROG, REF_T, REF_PROG, REF_DIST, REF_CLOSE = range(18, 23)  # pursuit progress, stuck clock
LOC_SUM, LOC_LAST, END_T = range(23, 26)  # statistics
INC, ZX, ZY = 26, 31, 32  # odometry increment (5) and position fix for the caller's hooks
REC_T, BACK_X, BACK_Y = range(33, 36)  # recovery: phase start, where the back-off started
VCMD, WCMD, EPX, EPY, EVX, EVY = range(36, 42)  # pursuit's command; ORCA's effective centre
NF = 42
# N: per-robot integers
STATUS, PASSED, TURNING, REF_PASSED, HAS_READ, NEXT_FIX, FIXES, TICKS = range(8)
PATH0, NPTS, MSTREAM, FSTREAM, EST, HOOK, NPOS, NREC = range(8, 16)
RMODE, RCOUNT, RTOTAL, SKIPS = range(16, 20)  # recovery phase and counters
CONTACTS = 20  # robot-robot contacts begun (kinematic: body overlaps; physics: the driver's)
YIELDED = 21  # gave way (ORCA) after it had finished
NN = 22
# status codes (STATUS); PASSIVE: a robot of the world that is not driven, only integrated
DRIVING, ARRIVED, STUCK, TIMEOUT, PASSIVE, PARKED = range(6)
# recovery phases (RMODE): none, stop for a fix, back off, waiting for the caller's replan
NO_RECOVERY, STOP, BACK_OFF, REPLAN_DUE = range(4)
# waypoint events (EVI column 3): reached, or given up after the recoveries (skipped)
REACHED, SKIPPED = range(2)
# estimators (EST): dead reckoning and the EKF run here; EXTERNAL is the caller's object
DEAD_RECKONING, EKF, EXTERNAL = range(3)
# hooks (HOOK): what the caller must do for a robot before the control phase
NO_HOOK, ESTIMATE = range(2)
# C: per-robot constants
LIM, ACT, SLIP, O1, O2, O3, O4, B1, B2, B3, B4, SLIPK, MSLIP = range(13)
FIX_RATE, FIX_STD, RADIUS, TRACK = range(13, 17)
NC = 17
# PF: path tables (PI holds the first sharp vertex at or after each vertex, local index);
# WPK: the vertex's index in the planned path, -1 for a vertex a recovery inserted
PX, PY, ARC, SHARP, DX, DY, LEN, LEN2, WPK = range(9)
NPF = 9
# prm: pursuit parameters
(LOOKAHEAD, MAX_SPEED, RATE, MIN_SPEED, SLOW, ARRIVE_TOL, WP_TOL, TURN_ANGLE, ALIGN,
 TURN_GAIN, STUCK_TIME, STUCK_DIST, STUCK_REACH, WINDOW) = range(14)
ACC_K, ACC_CAP, MAX_RECOV, BACK_DIST, BACK_SPEED = range(14, 19)
ORCA_ON, ORCA_R, ORCA_TAU, ORCA_D, ORCA_RANGE, BODY_R, PARK_REACH = range(19, 26)
NPRM = 26
# L: loop registers (integers); G: loop constants (floats)
TICK, PHASE, MAX_TICKS, RECORD_N, TICK_N, STEPS0, SUBSTEPS, INTEGRATE = range(8)
N_DRIVE, NEV, NPUB, INTEGRATED, ERR_ROBOT, PUBLISH, REPLANS = range(8, 15)
NL = 15
TIME_STEP, T0, DT = range(3)
NG = 3
#: ORCA: the share of u a driving robot takes against a finished one (which takes all of it)
DRIVER_SHARE = 0.25
# exit codes of run_team
DONE, REFILL, FULL, HOOKS, STEP, NONFINITE, REPLAN = range(7)


# ----------------------------------------------------------------------- scalar equations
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


# ----------------------------------------------------------------------- pure pursuit
@_jit
def _bisect_right(PF, off, n, x):
    """First j in [0, n) with ``PF[off + j, ARC] > x`` (bisect.bisect_right)."""
    lo, hi = 0, n
    while lo < hi:
        mid = (lo + hi) // 2
        if x < PF[off + mid, ARC]:
            hi = mid
        else:
            lo = mid + 1
    return lo


@_jit
def _bisect_left(PF, off, n, x):
    """First j in [0, n) with ``PF[off + j, ARC] >= x`` (bisect.bisect_left)."""
    lo, hi = 0, n
    while lo < hi:
        mid = (lo + hi) // 2
        if PF[off + mid, ARC] < x:
            lo = mid + 1
        else:
            hi = mid
    return lo


@_jit
def _project(PF, off, npts, lo, s_max, window, px, py):
    """Arc length of the path point closest to (px, py) within [lo, min(s_max, lo +
    window)] (the window keeps a long path from costing a scan of every segment)."""
    cap = lo + window
    s_max = cap if cap < s_max else s_max
    j0 = _bisect_right(PF, off, npts, lo) - 1
    j0 = 0 if j0 < 0 else j0
    j1 = _bisect_left(PF, off, npts, s_max)
    j1 = npts - 1 if npts - 1 < j1 else j1
    stop = j0 + 1 if j0 + 1 > j1 else j1
    stop = npts - 1 if npts - 1 < stop else stop
    best_s, best_d = lo, math.inf
    for j in range(off + j0, off + stop):
        length = PF[j, LEN]
        if length <= 0:
            continue
        ax, ay, sx, sy, s0 = PF[j, PX], PF[j, PY], PF[j, DX], PF[j, DY], PF[j, ARC]
        u = ((px - ax) * sx + (py - ay) * sy) / PF[j, LEN2]
        u = 0.0 if u < 0.0 else u
        u = 1.0 if u > 1.0 else u
        sp = s0 + u * length
        sp = lo if lo > sp else sp
        sp = s_max if s_max < sp else sp
        frac = (sp - s0) / length  # sp clipped into this segment
        frac = 0.0 if frac < 0.0 else frac
        frac = 1.0 if frac > 1.0 else frac
        dist = hypot(ax + frac * sx - px, ay + frac * sy - py)
        if dist < best_d:
            best_s, best_d = sp, dist
    return best_s


@_jit
def _point_at(PF, off, npts, s):
    """The path point at arc length ``s`` (clipped to the path)."""
    if npts == 1:
        return PF[off, PX], PF[off, PY]
    end = PF[off + npts - 1, ARC]
    s = 0.0 if s < 0.0 else s
    s = end if end < s else s
    j = _bisect_right(PF, off, npts, s) - 1
    j = 0 if j < 0 else j
    j = npts - 2 if npts - 2 < j else j
    r = off + j
    frac = 0.0
    if PF[r, LEN] > 0:
        frac = (s - PF[r, ARC]) / PF[r, LEN]
        frac = 0.0 if frac < 0.0 else frac
        frac = 1.0 if frac > 1.0 else frac
    return PF[r, PX] + frac * PF[r, DX], PF[r, PY] + frac * PF[r, DY]


@_jit
def _log(F, N, PF, i, EVI, EVF, nev, tick, t, kind):
    """Log robot i's next vertex (tick, robot, planned waypoint, kind; true and estimated
    pose, t) at ``nev`` unless a recovery inserted it; returns the new event count."""
    wp = PF[N[i, PATH0] + N[i, PASSED], WPK]
    if wp < 0.0:
        return nev
    EVI[nev, 0], EVI[nev, 1], EVI[nev, 2], EVI[nev, 3] = tick, i, int(wp), kind
    for c in range(3):
        EVF[nev, c] = F[i, X + c]
        EVF[nev, 3 + c] = F[i, MX + c]
    EVF[nev, 6] = t
    return nev + 1


@_jit
def _pass(F, N, PF, i, EVI, EVF, nev, tick, t):
    """Count robot i's next vertex as passed and log it (a planned waypoint also restarts
    the count of recoveries); returns the new event count."""
    if PF[N[i, PATH0] + N[i, PASSED], WPK] >= 0.0:  # a planned waypoint: recoveries anew
        N[i, RCOUNT] = 0
    nev = _log(F, N, PF, i, EVI, EVF, nev, tick, t, REACHED)
    N[i, PASSED] += 1
    N[i, TURNING] = 0
    return nev


@_jit
def acceptance_radius(p11: float, p12: float, p22: float, base: float, k: float,
                      cap: float) -> float:
    """The distance within which the estimate accepts a waypoint: ``k`` standard deviations
    of the position estimate along its worst axis (the largest eigenvalue of the (x, y)
    block of the covariance), at most ``cap`` and at least the fixed tolerance ``base``.

    Inside ``k`` sigma the filter cannot tell whether the robot is nearer the waypoint:
    closing in further chases the noise of the next fix (each moves the estimate by its
    gain times the innovation). ``k = 0`` gives the fixed tolerance.
    """
    if k <= 0.0:
        return base
    half = 0.5 * (p11 - p22)
    lam = 0.5 * (p11 + p22) + math.sqrt(half * half + p12 * p12)
    r = k * math.sqrt(lam if lam > 0.0 else 0.0)
    r = cap if cap < r else r
    return base if base > r else r


@_jit
def _recover(F, N, prm, C, i, t):
    """The recovery behaviour's phases for robot i at time t; returns (v, omega).

    STOP: stand still for one fix period (``1 / fix_rate``; fixes fall on the world clock,
    so one arrives in it), so that a fix bounds the position error with no motion noise
    added. BACK_OFF: reverse straight at ``back_speed`` until the estimate has moved
    ``back_distance`` (or for twice the time that takes): away from what held the robot, on a
    straight line along which the next fixes observe the heading. Then REPLAN_DUE: the
    caller replaces the rest of the path by one from the estimate (:func:`run_team` returns
    REPLAN).
    """
    mode = N[i, RMODE]
    if mode == STOP:
        rate = C[i, FIX_RATE]
        if rate > 0.0 and t - F[i, REC_T] < 1.0 / rate - 1e-9:
            return 0.0, 0.0
        N[i, RMODE] = BACK_OFF
        F[i, REC_T], F[i, BACK_X], F[i, BACK_Y] = t, F[i, MX], F[i, MY]
    moved = hypot(F[i, MX] - F[i, BACK_X], F[i, MY] - F[i, BACK_Y])
    if moved < prm[BACK_DIST] and t - F[i, REC_T] < 2.0 * prm[BACK_DIST] / prm[BACK_SPEED]:
        return -prm[BACK_SPEED], 0.0
    N[i, RMODE] = REPLAN_DUE
    return 0.0, 0.0


@_jit
def _watch_progress(F, N, PF, prm, i, t, EVI, EVF, nev, tick):
    """Stuck detection: the clock restarts whenever the progress along the path or the
    distance to the next waypoint improved by ``stuck_distance`` or a waypoint was passed.
    After ``stuck_time`` without, a robot that came within ``stuck_reach`` of the waypoint
    counts it as passed (it hovers where the localisation error keeps it from closing in);
    any other starts a recovery (:func:`_recover`), at most ``max_recoveries`` times for one
    waypoint; after them it gives the waypoint up (a SKIPPED event) and drives on; at the last
    waypoint it parks where it is (PARKED, the waypoint SKIPPED) when its estimate is within
    ``park_reach`` of it (a teammate holds the goal, or the localisation error keeps it out),
    else, and always with ``max_recoveries = 0``, it is stuck. Returns the event count."""
    off, k = N[i, PATH0], N[i, PASSED]
    dist = hypot(PF[off + k, PX] - F[i, MX], PF[off + k, PY] - F[i, MY])
    if (
        math.isnan(F[i, REF_T])
        or k > N[i, REF_PASSED]
        or F[i, PROG] >= F[i, REF_PROG] + prm[STUCK_DIST]
        or dist <= F[i, REF_DIST] - prm[STUCK_DIST]
    ):
        F[i, REF_T], F[i, REF_PROG], F[i, REF_DIST], F[i, REF_CLOSE] = t, F[i, PROG], dist, dist
        N[i, REF_PASSED] = k
        return nev
    if dist < F[i, REF_CLOSE]:
        F[i, REF_CLOSE] = dist
    if t - F[i, REF_T] >= prm[STUCK_TIME]:
        F[i, REF_T] = math.nan  # the clock restarts at the next update
        last = k == N[i, NPTS] - 1
        if F[i, REF_CLOSE] <= prm[STUCK_REACH]:
            nev = _pass(F, N, PF, i, EVI, EVF, nev, tick, t)
        elif N[i, RCOUNT] < prm[MAX_RECOV]:
            N[i, RMODE], N[i, RCOUNT], F[i, REC_T] = STOP, N[i, RCOUNT] + 1, t
            N[i, RTOTAL] += 1
        elif prm[MAX_RECOV] > 0.0 and last and dist <= prm[PARK_REACH]:
            nev = _log(F, N, PF, i, EVI, EVF, nev, tick, t, SKIPPED)
            N[i, SKIPS] += 1
            N[i, STATUS] = PARKED
            return nev
        elif last or prm[MAX_RECOV] <= 0.0:
            N[i, STATUS] = STUCK
            return nev
        else:
            if PF[off + k, WPK] >= 0.0:
                N[i, RCOUNT] = 0
            nev = _log(F, N, PF, i, EVI, EVF, nev, tick, t, SKIPPED)
            N[i, PASSED] += 1
            N[i, TURNING] = 0
            N[i, SKIPS] += 1
        if N[i, PASSED] > N[i, NPTS] - 1:
            N[i, STATUS] = ARRIVED
    return nev


@_jit
def _steer(F, N, PF, PI, prm, i):
    """(v, omega) towards the goal point one look-ahead further along the path, not beyond
    the next sharp vertex: turn in place when it is more than ``turn_in_place_angle`` off
    the heading (until within ``align_angle``), else the pursuit arc of curvature
    ``2 y / L^2`` (Coulter 1992) at a speed that ramps down before the sharp vertex and
    keeps ``|v kappa| <= max_turn_rate``."""
    off, npts = N[i, PATH0], N[i, NPTS]
    mx, my, mth = F[i, MX], F[i, MY], F[i, MTH]
    limit = off + PI[off + N[i, PASSED]]
    ahead, limit_s = F[i, PROG] + prm[LOOKAHEAD], PF[limit, ARC]
    gx_w, gy_w = _point_at(PF, off, npts, limit_s if limit_s < ahead else ahead)
    if hypot(gx_w - mx, gy_w - my) < 1e-9:
        gx_w, gy_w = PF[limit, PX], PF[limit, PY]
    c, s = math.cos(mth), math.sin(mth)
    dx, dy = gx_w - mx, gy_w - my
    gx, gy = c * dx + s * dy, -s * dx + c * dy
    alpha = math.atan2(gy, gx)
    if abs(alpha) > prm[TURN_ANGLE]:
        N[i, TURNING] = 1
    elif abs(alpha) < prm[ALIGN]:
        N[i, TURNING] = 0
    rate = prm[RATE]
    if N[i, TURNING]:
        omega = prm[TURN_GAIN] * alpha
        omega = omega if omega < rate else rate
        omega = omega if omega > -rate else -rate
        return 0.0, omega
    kappa = 2.0 * gy / (gx * gx + gy * gy)
    ramp = hypot(PF[limit, PX] - mx, PF[limit, PY] - my) / prm[SLOW]
    v = prm[MAX_SPEED] * (ramp if ramp < 1.0 else 1.0)
    v = v if v > prm[MIN_SPEED] else prm[MIN_SPEED]
    if abs(kappa) * v > rate:
        v = rate / abs(kappa)
    return v, kappa * v


@_jit
def pursue(F, N, PF, PI, prm, C, i, t, EVI, EVF, nev, tick):
    """Pure pursuit (Coulter 1992) for robot i on its estimate at time t: pass waypoints,
    watch progress, steer, recover. Returns (v, omega, event count); sets ``N[i, STATUS]``.

    A waypoint is passed when the estimate comes within its acceptance radius
    (:func:`acceptance_radius` of the covariance, at least the fixed tolerance: the arrival
    tolerance for the last, the waypoint tolerance for the others), or, at a vertex that is
    not sharp, when the projection of the estimate on the path has gone beyond it; the
    progress never passes the next unpassed sharp vertex. A robot in a recovery runs its
    phases (:func:`_recover`) and passes nothing until the caller has replanned.
    """
    if N[i, RMODE] != NO_RECOVERY:
        if N[i, RMODE] == REPLAN_DUE:
            return 0.0, 0.0, nev
        v, omega = _recover(F, N, prm, C, i, t)
        return v, omega, nev
    off, npts = N[i, PATH0], N[i, NPTS]
    mx, my = F[i, MX], F[i, MY]
    while N[i, PASSED] <= npts - 1:
        k = off + N[i, PASSED]
        proj = _project(PF, off, npts, F[i, PROG], PF[off + PI[k], ARC], prm[WINDOW], mx, my)
        if proj > F[i, PROG]:
            F[i, PROG] = proj
        dist = hypot(PF[k, PX] - mx, PF[k, PY] - my)
        base = prm[ARRIVE_TOL] if k == off + npts - 1 else prm[WP_TOL]
        tol = acceptance_radius(F[i, P11], F[i, P12], F[i, P22], base, prm[ACC_K], prm[ACC_CAP])
        if not (dist <= tol or (PF[k, SHARP] == 0.0 and F[i, PROG] >= PF[k, ARC])):
            break
        nev = _pass(F, N, PF, i, EVI, EVF, nev, tick, t)
    if N[i, PASSED] > npts - 1:
        N[i, STATUS] = ARRIVED
        return 0.0, 0.0, nev
    nev = _watch_progress(F, N, PF, prm, i, t, EVI, EVF, nev, tick)
    if N[i, STATUS] != DRIVING:
        return 0.0, 0.0, nev
    if N[i, RMODE] != NO_RECOVERY:
        v, omega = _recover(F, N, prm, C, i, t)
        return v, omega, nev
    v, omega = _steer(F, N, PF, PI, prm, i)
    return v, omega, nev


# ----------------------------------------------------------------------- the team's tick
@_jit
def _draw(Z, ZK, s):
    k = ZK[s]
    ZK[s] = k + 1
    return Z[s, k]


@_jit
def _integrate(F, N, C, Z, ZK, i, dt):
    """Robot i (kinematic) moves for dt at its commanded wheel rates, each perturbed by a
    relative actuation noise ``act z`` when ``act > 0``."""
    wl, wr = F[i, CL], F[i, CR]
    act = C[i, ACT]
    if act > 0.0:
        z0 = _draw(Z, ZK, N[i, MSTREAM])
        z1 = _draw(Z, ZK, N[i, MSTREAM])
        wl = wl * (1.0 + act * z0)
        wr = wr * (1.0 + act * z1)
    F[i, X], F[i, Y], F[i, TH] = arc_step(
        F[i, X], F[i, Y], F[i, TH], wl, wr, dt, C[i, RADIUS], C[i, TRACK]
    )
    F[i, AL] += wl * dt
    F[i, AR] += wr * dt


@_jit
def _sense(F, N, C, Z, ZK, i, t_world):
    """Robot i reads its odometry and predicts its estimate, and draws a position fix when
    one is due (fix k at ``k / fix_rate`` s of world time, at most one per tick) and the EKF
    takes it. Returns 1 when the caller must act (``N[i, HOOK]``: an external estimator)."""
    radius = C[i, RADIUS]
    d_left = (F[i, AL] - F[i, LL]) * radius
    d_right = (F[i, AR] - F[i, LR]) * radius
    F[i, LL], F[i, LR] = F[i, AL], F[i, AR]
    N[i, HAS_READ] = 1
    s = N[i, MSTREAM]
    z0, z1, z2 = _draw(Z, ZK, s), _draw(Z, ZK, s), _draw(Z, ZK, s)
    z3, z4 = _draw(Z, ZK, s), _draw(Z, ZK, s)
    rot1, trans, rot2, dl, dr = odometry_increment(
        d_left, d_right, z0, z1, z2, z3, z4,
        C[i, SLIP], C[i, O1], C[i, O2], C[i, O3], C[i, O4], C[i, TRACK],
    )
    if N[i, EST] == EXTERNAL:
        F[i, INC], F[i, INC + 1], F[i, INC + 2], F[i, INC + 3], F[i, INC + 4] = (
            rot1, trans, rot2, dl, dr
        )
        N[i, HOOK] = ESTIMATE
        return 1
    m11, m12, m13, m22, m23, m33 = odometry_covariance(
        rot1, trans, rot2, dl, dr, C[i, B1], C[i, B2], C[i, B3], C[i, B4], C[i, SLIPK],
        C[i, MSLIP] > 0.0, C[i, TRACK],
    )
    (F[i, MX], F[i, MY], F[i, MTH], F[i, P11], F[i, P12], F[i, P13], F[i, P22], F[i, P23],
     F[i, P33]) = ekf_predict(
        F[i, MX], F[i, MY], F[i, MTH], F[i, P11], F[i, P12], F[i, P13], F[i, P22],
        F[i, P23], F[i, P33], rot1, trans, rot2, m11, m12, m13, m22, m23, m33,
    )
    rate = C[i, FIX_RATE]
    if rate > 0.0 and t_world * rate + 1e-9 >= N[i, NEXT_FIX]:
        N[i, NEXT_FIX] = math.floor(t_world * rate + 1e-9) + 1
        n0 = _draw(Z, ZK, N[i, FSTREAM])
        n1 = _draw(Z, ZK, N[i, FSTREAM])
        F[i, ZX] = F[i, X] + C[i, FIX_STD] * n0
        F[i, ZY] = F[i, Y] + C[i, FIX_STD] * n1
        if N[i, EST] == EKF:  # dead reckoning draws and discards the fix
            (F[i, MX], F[i, MY], F[i, MTH], F[i, P11], F[i, P12], F[i, P13], F[i, P22],
             F[i, P23], F[i, P33]) = ekf_fix(
                F[i, MX], F[i, MY], F[i, MTH], F[i, P11], F[i, P12], F[i, P13], F[i, P22],
                F[i, P23], F[i, P33], F[i, ZX], F[i, ZY], C[i, FIX_STD] * C[i, FIX_STD],
            )
            N[i, FIXES] += 1
    return 0


@_jit
def _cross_track(PF, off, npts, px, py):
    """Distance from (px, py) to the path polyline, as
    :func:`rmipp.sim.physics.pursuit.polyline_distance` computes it (the C library's hypot,
    numpy's)."""
    if npts == 1:
        return math.hypot(px - PF[off, PX], py - PF[off, PY])
    best = math.inf
    for j in range(off, off + npts - 1):
        ax, ay, dx, dy = PF[j, PX], PF[j, PY], PF[j, DX], PF[j, DY]
        len2 = dx * dx + dy * dy
        u = ((px - ax) * dx + (py - ay) * dy) / len2 if len2 > 0 else 0.0
        u = 0.0 if u < 0.0 else u
        u = 1.0 if u > 1.0 else u
        d = math.hypot(ax + u * dx - px, ay + u * dy - py)
        best = d if d < best else best
    return best


@_jit
def _control(F, N, C, PF, PI, prm, i, t, tick, L, EVI, EVF, POS, REC):
    """Robot i's statistics, pursuit (or timeout) and wheel command, and its record when due
    or finished. Returns the event count, or -1 when its estimate is not finite."""
    nev = L[NEV]
    x, y, _th, mx, my, mth = F[i, X], F[i, Y], F[i, TH], F[i, MX], F[i, MY], F[i, MTH]
    k = N[i, NPOS]
    POS[i, k, 0], POS[i, k, 1] = x, y
    POS[i, k, 2] = _cross_track(PF, N[i, PATH0], N[i, NPTS], x, y)
    N[i, NPOS] = k + 1
    F[i, LOC_LAST] = hypot(x - mx, y - my)
    F[i, LOC_SUM] += F[i, LOC_LAST]
    N[i, TICKS] += 1
    v = omega = 0.0
    if tick >= L[MAX_TICKS]:
        N[i, STATUS] = TIMEOUT
    else:
        if mx * 0.0 + my * 0.0 + mth * 0.0 != 0.0:  # inf or nan somewhere
            return -1
        v, omega, nev = pursue(F, N, PF, PI, prm, C, i, t, EVI, EVF, nev, tick)
        if N[i, RMODE] == REPLAN_DUE:
            L[REPLANS] += 1
    done = N[i, STATUS] != DRIVING
    if done:
        v = omega = 0.0
        F[i, END_T] = t
    F[i, VCMD], F[i, WCMD] = v, omega
    F[i, CL], F[i, CR] = wheel_command(v, omega, C[i, LIM], C[i, RADIUS], C[i, TRACK])
    if done or tick % L[RECORD_N] == 0:
        r = N[i, NREC]
        REC[i, r, 0] = t
        for c in range(3):
            REC[i, r, 1 + c] = F[i, X + c]
            REC[i, r, 4 + c] = F[i, MX + c]
        N[i, NREC] = r + 1
    return nev


# ----------------------------------------------------------------------- ORCA
@_jit
def orca_half_plane(px, py, vx, vy, r, tau, dt):
    """The ORCA half-plane of robot A induced by robot B (van den Berg, Guy, Lin, Manocha,
    "Reciprocal n-body collision avoidance", ISRR 2009, Springer STAR 70, 2011, sec. 4-5).

    ``(px, py) = p_B - p_A``, ``(vx, vy) = v_A - v_B`` (current velocities), ``r = r_A +
    r_B``, time horizon ``tau``. The velocity obstacle ``VO^tau_{A|B} = {v | exists t in
    [0, tau]: t v in D(p, r)}`` is the cone from the origin tangent to the disc ``D(p / tau,
    r / tau)``, cut off by that disc's arc. ``u`` is the vector from ``v`` to the closest
    point of the VO's boundary, ``n`` the outward normal there; ORCA_{A|B} is ``{x | (x - (v_A
    + u / 2)) . n >= 0}`` (each robot takes half of ``u``). When the robots already overlap
    (``|p| <= r``), the cut-off disc is that of one time step ``dt``: the robots separate
    within it. Returns ``(nx, ny, ux, uy)``.

    The closest boundary point lies on the cut-off arc when ``w = v - p / tau`` points into
    the arc's sector (``w . p < 0`` and ``(w . p)^2 > r^2 |w|^2``: the angle between ``w`` and
    ``-p`` is below the one between ``-p`` and the tangent points' radii, whose cosine is
    ``r / |p|``); else on the nearer leg (the side of ``v`` of the cone's axis), the tangent
    ray from the origin at ``+-asin(r / |p|)`` from ``p``, whose outward normal points away from
    the axis.
    """
    dist2 = px * px + py * py
    r2 = r * r
    if dist2 > r2:
        wx, wy = vx - px / tau, vy - py / tau
        w2 = wx * wx + wy * wy
        dot = wx * px + wy * py
        if dot < 0.0 and dot * dot > r2 * w2:  # the cut-off arc
            wl = math.sqrt(w2)
            nx, ny = wx / wl, wy / wl
            ul = r / tau - wl
            return nx, ny, nx * ul, ny * ul
        leg = math.sqrt(dist2 - r2)
        if px * wy - py * wx > 0.0:  # left leg: p turned anticlockwise by asin(r / |p|)
            dx, dy = (px * leg - py * r) / dist2, (px * r + py * leg) / dist2
            nx, ny = -dy, dx
        else:  # right leg: turned clockwise
            dx, dy = (px * leg + py * r) / dist2, (-px * r + py * leg) / dist2
            nx, ny = dy, -dx
        s = vx * dx + vy * dy  # the projection of v on the leg
        return nx, ny, s * dx - vx, s * dy - vy
    wx, wy = vx - px / dt, vy - py / dt  # overlapping: separate within one step
    wl = math.sqrt(wx * wx + wy * wy)
    if wl == 0.0:
        wx, wy, wl = -px, -py, math.sqrt(dist2)
        if wl == 0.0:
            wx, wy, wl = 1.0, 0.0, 1.0
    nx, ny = wx / wl, wy / wl
    ul = r / dt - wl
    return nx, ny, nx * ul, ny * ul


@_jit
def _lp_line(W, i, radius, ox, oy, direction):
    """The optimum on the boundary line ``n_i . x = c_i`` of half-plane i of ``W`` (rows
    ``(nx, ny, c)``, unit normals, allowed side ``n . x >= c``) subject to half-planes 0..i-1
    and ``|x| <= radius``: the point closest to ``(ox, oy)``, or, with ``direction``, the one
    furthest along the unit vector ``(ox, oy)``. Returns ``(feasible, x, y)``."""
    nx, ny, c = W[i, 0], W[i, 1], W[i, 2]
    qx, qy = c * nx, c * ny  # the line's point nearest the origin
    dx, dy = -ny, nx
    disc = radius * radius - c * c
    if disc < 0.0:
        return False, 0.0, 0.0
    root = math.sqrt(disc)
    lo, hi = -root, root
    for j in range(i):
        a = W[j, 0] * dx + W[j, 1] * dy
        h = W[j, 0] * qx + W[j, 1] * qy - W[j, 2]  # constraint j on the line: h + a t >= 0
        if abs(a) <= 1e-12:
            if h < 0.0:
                return False, 0.0, 0.0
            continue
        t0 = -h / a
        if a > 0.0:
            lo = t0 if t0 > lo else lo
        else:
            hi = t0 if t0 < hi else hi
        if lo > hi:
            return False, 0.0, 0.0
    if direction:
        t = hi if ox * dx + oy * dy > 0.0 else lo
    else:
        t = (ox - qx) * dx + (oy - qy) * dy
        t = lo if t < lo else t
        t = hi if t > hi else t
    return True, qx + t * dx, qy + t * dy


@_jit
def lp_closest(W, m, radius, ox, oy, direction):
    """The 2D linear program of ORCA (van den Berg et al. 2011, sec. 5.2; de Berg et al.,
    "Computational Geometry", ch. 4.3): the velocity in the half-planes 0..m-1 of ``W`` and the
    disc ``|x| <= radius`` closest to ``(ox, oy)`` (with ``direction``: furthest along it).

    Incremental: when the optimum of the first i constraints violates constraint i, the new
    optimum lies on its boundary line (the objective is convex), a 1D problem
    (:func:`_lp_line`). Returns ``(m, x, y)``, or ``(i, x, y)`` with the optimum of the first i
    constraints when constraint i makes the program infeasible.
    """
    if direction:
        x, y = ox * radius, oy * radius
    else:
        norm = math.sqrt(ox * ox + oy * oy)
        x, y = ox, oy
        if norm > radius:
            x, y = ox / norm * radius, oy / norm * radius
    for i in range(m):
        if W[i, 0] * x + W[i, 1] * y < W[i, 2]:
            ok, nx, ny = _lp_line(W, i, radius, ox, oy, direction)
            if not ok:
                return i, x, y
            x, y = nx, ny
    return m, x, y


@_jit
def lp_least_violation(W, m, start, radius, x, y, V):
    """When ORCA's half-planes leave no velocity (van den Berg et al. 2011, sec. 5.3): the
    velocity in ``|x| <= radius`` that minimises the largest violation ``max_i c_i - n_i .
    x``, a 3D linear program in ``(x, y, d)`` solved incrementally from constraint ``start``:
    when constraint i is violated by more than the current optimum's ``d``, the new optimum
    minimises i's violation subject to ``violation_j <= violation_i`` for ``j < i``, i.e. the
    half-planes ``(n_j - n_i) . x >= c_j - c_i`` (``V``, work rows), a 2D program in the
    direction ``n_i`` (:func:`lp_closest`). Returns ``(x, y)``."""
    worst = 0.0
    for i in range(start, m):
        if W[i, 2] - (W[i, 0] * x + W[i, 1] * y) > worst:
            k = 0
            for j in range(i):
                mx, my = W[j, 0] - W[i, 0], W[j, 1] - W[i, 1]
                norm = math.sqrt(mx * mx + my * my)
                if norm < 1e-12:  # parallel, the same side: no constraint between them
                    continue
                V[k, 0], V[k, 1], V[k, 2] = mx / norm, my / norm, (W[j, 2] - W[i, 2]) / norm
                k += 1
            got, nx, ny = lp_closest(V, k, radius, W[i, 0], W[i, 1], True)
            if got == k:  # (else a rounding failure: keep the velocity)
                x, y = nx, ny
            worst = W[i, 2] - (W[i, 0] * x + W[i, 1] * y)
    return x, y


@_jit
def _effective_centres(F, C, prm):
    """Every robot's effective centre (``orca_offset`` ahead of its axle, true pose) and its
    velocity under the commands of the last period (:func:`_avoid`)."""
    d = prm[ORCA_D]
    for j in range(F.shape[0]):
        c, s = math.cos(F[j, TH]), math.sin(F[j, TH])
        r = C[j, RADIUS]
        v = r * 0.5 * (F[j, CL] + F[j, CR])
        w = r * (F[j, CR] - F[j, CL]) / C[j, TRACK]
        F[j, EPX], F[j, EPY] = F[j, X] + d * c, F[j, Y] + d * s
        F[j, EVX], F[j, EVY] = v * c - w * d * s, v * s + w * d * c


@_jit
def _settled(N, i):
    """Robot i of the team has finished its drive (arrived, parked or stuck) and gives way."""
    st = N[i, STATUS]
    return st in (ARRIVED, PARKED, STUCK)


@_jit
def _settle(F, N, n, t, REC):
    """At the end of the drive: a robot that gave way after it finished gets a last record
    (where it stands now) and stops."""
    for i in range(n):
        if N[i, YIELDED]:
            r = N[i, NREC]
            REC[i, r, 0] = t
            for c in range(3):
                REC[i, r, 1 + c] = F[i, X + c]
                REC[i, r, 4 + c] = F[i, MX + c]
            N[i, NREC] = r + 1
            F[i, CL], F[i, CR] = 0.0, 0.0


@_jit
def _avoid(F, N, C, prm, n, G, W, V):
    """Reciprocal collision avoidance (ORCA) for every driving robot among all robots of the
    world; the pursuit's command is replaced by the closest safe one.

    Differential drive through the effective centre (Snape, van den Berg, Guy, Manocha,
    "Smooth and collision-free navigation for multiple robots under differential-drive
    constraints", IROS 2010; the offset-point linearisation): the point ``D = orca_offset``
    ahead of the axle moves with ``v h + omega D h_perp`` (``h`` the heading), which any
    planar velocity ``u`` gives exactly with ``v = u . h``, ``omega = u . h_perp / D``; the
    robot's disc about that point has radius ``orca_radius`` (the chassis' circumscribed
    radius plus ``D`` plus a margin). The pursuit's ``(v, omega)`` is the preferred
    velocity; positions and velocities are the true ones (what a robot's range sensor
    measures of its neighbours, in its own frame: ORCA is invariant under the rigid motion
    between the frames), the neighbours' velocities those of their last commands. A robot
    that is not driving (arrived, stuck, not driven) does not avoid: the driving robot takes
    all of ``u``. A robot with no neighbour within ``orca_range`` keeps its command bit for
    bit. A robot of the team that has finished (arrived, parked, stuck) stays in the
    avoidance with a preferred velocity of zero while a driving robot is near, and takes all
    of ``u`` against it while the driving robot takes :data:`DRIVER_SHARE` (the shares sum
    to more than one, so the pair stays collision-free, van den Berg et al. 2011, sec. 5.1):
    it gets out of the way instead of sealing a goal behind it, and stops again (its final
    pose is recorded at the end of the drive, :func:`_settle`)."""
    rad, tau, d, rng = prm[ORCA_R], prm[ORCA_TAU], prm[ORCA_D], prm[ORCA_RANGE]
    for i in range(n):
        driving = N[i, STATUS] == DRIVING
        if not driving and not _settled(N, i):
            continue
        if not driving:  # a robot that has finished stands still unless it must give way
            F[i, VCMD], F[i, WCMD], F[i, CL], F[i, CR] = 0.0, 0.0, 0.0, 0.0
        m, near_driver = 0, False
        for j in range(F.shape[0]):
            px, py = F[j, EPX] - F[i, EPX], F[j, EPY] - F[i, EPY]
            if j == i or px * px + py * py > rng * rng:
                continue
            j_drives = j < n and N[j, STATUS] == DRIVING
            near_driver = near_driver or j_drives
            share = 1.0  # j does not avoid (not driven, timed out)
            if j_drives:
                share = 0.5 if driving else 1.0  # a finished robot gets out of the way
            elif j < n and _settled(N, j):
                share = DRIVER_SHARE if driving else 0.5
            vx, vy = F[i, EVX] - F[j, EVX], F[i, EVY] - F[j, EVY]
            nx, ny, ux, uy = orca_half_plane(px, py, vx, vy, 2.0 * rad, tau, G[DT])
            W[m, 0], W[m, 1] = nx, ny
            W[m, 2] = nx * (F[i, EVX] + share * ux) + ny * (F[i, EVY] + share * uy)
            m += 1
        if m == 0 or not (driving or near_driver):
            continue
        if not driving:
            N[i, YIELDED] = 1
        c, s = math.cos(F[i, TH]), math.sin(F[i, TH])
        v, w = F[i, VCMD], F[i, WCMD]
        ox, oy = v * c - w * d * s, v * s + w * d * c
        speed = math.sqrt(ox * ox + oy * oy)
        radius = prm[MAX_SPEED] if prm[MAX_SPEED] > speed else speed
        got, x, y = lp_closest(W, m, radius, ox, oy, False)
        if got < m:
            x, y = lp_least_violation(W, m, got, radius, x, y, V)
        F[i, VCMD], F[i, WCMD] = x * c + y * s, (-x * s + y * c) / d
        F[i, CL], F[i, CR] = wheel_command(
            F[i, VCMD], F[i, WCMD], C[i, LIM], C[i, RADIUS], C[i, TRACK]
        )


@_jit
def _count_overlaps(F, N, prm, OV):
    """Pairs of robots whose bodies (discs of ``body_radius`` about the axles, true poses)
    start to overlap this tick, counted for both (``N[:, CONTACTS]``): the kinematic twin's
    robot-robot contacts."""
    lim = 2.0 * prm[BODY_R]
    for i in range(F.shape[0]):
        for j in range(i + 1, F.shape[0]):
            touch = hypot(F[j, X] - F[i, X], F[j, Y] - F[i, Y]) < lim
            if touch and not OV[i, j]:
                N[i, CONTACTS] += 1
                N[j, CONTACTS] += 1
            OV[i, j] = touch


@_jit
def _room(N, ZK, ZLEN, ZNEED, L, PUB, POS, REC):
    """REFILL or FULL when a random stream or an output buffer could not take a tick, else
    DONE (there is room)."""
    for s in range(ZK.shape[0]):
        if ZK[s] + ZNEED[s] > ZLEN[s]:
            return REFILL
    if L[NPUB] >= PUB.shape[0]:
        return FULL
    for i in range(L[N_DRIVE]):
        if N[i, NPOS] >= POS.shape[1] or N[i, NREC] >= REC.shape[1] - 1:  # (room for _settle)
            return FULL
    return DONE


@_jit
def run_team(F, N, C, prm, PF, PI, Z, ZK, ZLEN, ZNEED, L, G, EVI, EVF, PUB, PUBT, POS,
             REC, W, V, OV):
    """Tick the team until the drive ends or the caller must act; returns the exit code.

    A tick: every robot of the world moves for one control period (kinematic, not at the
    first tick; ``L[INTEGRATE]``), every driving robot senses (:func:`_sense`); the caller
    runs the hooks (HOOKS); every driving robot runs its control (:func:`_control`), then
    ORCA adjusts the commands of the team (:func:`_avoid`, when ``prm[ORCA_ON]``; work rows
    ``W``, ``V``); the poses are published every ``L[TICK_N]`` ticks. A kinematic team counts
    its bodies' overlaps (``N[:, CONTACTS]``, pair states ``OV``). Exits: DONE (no robot
    driving), REFILL (a random stream is short), FULL (an output buffer is), HOOKS, STEP
    (after every tick when the caller integrates, ``L[INTEGRATE] == 0``), NONFINITE
    (``L[ERR_ROBOT]``'s
    estimate), REPLAN (after a tick in which ``L[REPLANS]`` robots finished a recovery's
    back-off: the caller gives them new paths, then steps the world if it integrates). The
    caller resumes with the same arrays; ``L[PHASE]`` says where.
    """
    n = L[N_DRIVE]
    while True:
        tick = L[TICK]
        t_world = (L[STEPS0] + tick * L[SUBSTEPS]) * G[TIME_STEP]
        t = t_world - G[T0]
        if L[PHASE] == 0:
            room = _room(N, ZK, ZLEN, ZNEED, L, PUB, POS, REC)
            if room != DONE:
                return room
            if tick > 0 and L[INTEGRATE]:
                for i in range(F.shape[0]):
                    _integrate(F, N, C, Z, ZK, i, G[DT])
                L[INTEGRATED] += 1
            hooks = 0
            for i in range(n):
                if N[i, STATUS] == DRIVING:
                    hooks += _sense(F, N, C, Z, ZK, i, t_world)
            L[PHASE] = 2
            if hooks:
                return HOOKS
        driving = 0
        avoid = prm[ORCA_ON] > 0.0 and F.shape[0] > 1
        if avoid:
            _effective_centres(F, C, prm)
        if L[INTEGRATE] and F.shape[0] > 1:
            _count_overlaps(F, N, prm, OV)
        for i in range(n):
            if N[i, STATUS] != DRIVING:
                continue
            N[i, HOOK] = NO_HOOK
            nev = _control(F, N, C, PF, PI, prm, i, t, tick, L, EVI, EVF, POS, REC)
            if nev < 0:
                L[ERR_ROBOT] = i
                return NONFINITE
            L[NEV] = nev
            driving += N[i, STATUS] == DRIVING
        if avoid:
            _avoid(F, N, C, prm, n, G, W, V)
        if L[PUBLISH] and tick % L[TICK_N] == 0:
            k = L[NPUB]
            PUBT[k, 0], PUBT[k, 1] = t, tick
            for i in range(n):
                for c in range(3):
                    PUB[k, i, c] = F[i, X + c]
                    PUB[k, i, 3 + c] = F[i, MX + c]
            L[NPUB] = k + 1
        L[PHASE] = 0
        if driving == 0:
            _settle(F, N, n, t, REC)
            return DONE
        L[TICK] = tick + 1
        if L[REPLANS]:
            return REPLAN
        if not L[INTEGRATE]:
            return STEP
