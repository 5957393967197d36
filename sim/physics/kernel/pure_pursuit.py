"""The kernel's path follower: pure pursuit, waypoint acceptance, stuck detection, recovery.

Pure pursuit (:func:`pursue`, Coulter 1992) on the path tables ``PF``/``PI``
(:mod:`~rmipp.sim.physics.kernel.layout`) with the acceptance radius from the covariance
(:func:`acceptance_radius`), the progress watch (:func:`_watch_progress`) and the recovery
(:func:`_recover`), for robot ``i`` of the team's state arrays."""

from __future__ import annotations

import math

from rmipp.sim.physics.kernel.jit import kernel_jit as _jit
from rmipp.sim.physics.kernel.layout import (
    ACC_CAP,
    ACC_K,
    ALIGN,
    ARC,
    ARRIVE_TOL,
    ARRIVED,
    BACK_DIST,
    BACK_OFF,
    BACK_SPEED,
    BACK_X,
    BACK_Y,
    DRIVING,
    DX,
    DY,
    FIX_RATE,
    LEN,
    LEN2,
    LOOKAHEAD,
    MAX_RECOV,
    MAX_SPEED,
    MIN_SPEED,
    MTH,
    MX,
    MY,
    NO_RECOVERY,
    NPTS,
    P11,
    P12,
    P22,
    PARK_REACH,
    PARKED,
    PASSED,
    PATH0,
    PROG,
    PX,
    PY,
    RATE,
    RCOUNT,
    REACHED,
    REC_T,
    REF_CLOSE,
    REF_DIST,
    REF_PASSED,
    REF_PROG,
    REF_T,
    REPLAN_DUE,
    RMODE,
    RTOTAL,
    SHARP,
    SKIPPED,
    SKIPS,
    SLOW,
    STATUS,
    STOP,
    STUCK,
    STUCK_DIST,
    STUCK_REACH,
    STUCK_TIME,
    TURN_ANGLE,
    TURN_GAIN,
    TURNING,
    WINDOW,
    WP_TOL,
    WPK,
    X,
)
from rmipp.sim.physics.kernel.motion import hypot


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

