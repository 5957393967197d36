"""The kernel's team tick: every robot's motion, sensing and control, until the caller must act.

:func:`run_team` applies the kernel's equations to every row of the team's state arrays
(``(n, k)``, as VMAS keeps its agents' state; the columns in
:mod:`~rmipp.sim.physics.kernel.layout`), tick after tick, until the drive ends or needs the
caller (:mod:`rmipp.sim.physics.team_drive`)."""

from __future__ import annotations

import math

from rmipp.sim.physics.kernel.ekf import ekf_fix, ekf_predict
from rmipp.sim.physics.kernel.jit import kernel_jit as _jit
from rmipp.sim.physics.kernel.layout import (
    ACT,
    AL,
    AR,
    B1,
    B2,
    B3,
    B4,
    BODY_R,
    CL,
    CONTACTS,
    CR,
    DONE,
    DRIVING,
    DT,
    DX,
    DY,
    EKF,
    END_T,
    ERR_ROBOT,
    EST,
    ESTIMATE,
    EXTERNAL,
    FIX_RATE,
    FIX_STD,
    FIXES,
    FSTREAM,
    FULL,
    HAS_READ,
    HOOK,
    HOOKS,
    INC,
    INTEGRATE,
    INTEGRATED,
    LIM,
    LL,
    LOC_LAST,
    LOC_SUM,
    LR,
    MAX_TICKS,
    MSLIP,
    MSTREAM,
    MTH,
    MX,
    MY,
    N_DRIVE,
    NEV,
    NEXT_FIX,
    NO_HOOK,
    NONFINITE,
    NPOS,
    NPTS,
    NPUB,
    NREC,
    O1,
    O2,
    O3,
    O4,
    ORCA_ON,
    P11,
    P12,
    P13,
    P22,
    P23,
    P33,
    PATH0,
    PHASE,
    PUBLISH,
    PX,
    PY,
    RADIUS,
    RECORD_N,
    REFILL,
    REPLAN,
    REPLAN_DUE,
    REPLANS,
    RMODE,
    SLIP,
    SLIPK,
    STATUS,
    STEP,
    STEPS0,
    SUBSTEPS,
    T0,
    TH,
    TICK,
    TICK_N,
    TICKS,
    TIME_STEP,
    TIMEOUT,
    TRACK,
    VCMD,
    WCMD,
    YIELDED,
    ZX,
    ZY,
    X,
    Y,
)
from rmipp.sim.physics.kernel.motion import (
    arc_step,
    hypot,
    odometry_covariance,
    odometry_increment,
    wheel_command,
)
from rmipp.sim.physics.kernel.orca import _avoid, _effective_centres
from rmipp.sim.physics.kernel.pure_pursuit import pursue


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
def _record(F, N, REC, i, t):
    """Append robot i's sample to its record: time, true pose, estimated pose."""
    r = N[i, NREC]
    REC[i, r, 0] = t
    for c in range(3):
        REC[i, r, 1 + c] = F[i, X + c]
        REC[i, r, 4 + c] = F[i, MX + c]
    N[i, NREC] = r + 1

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
        _record(F, N, REC, i, t)
    return nev


@_jit
def _settle(F, N, n, t, REC):
    """At the end of the drive: a robot that gave way after it finished gets a last record
    (where it stands now) and stops."""
    for i in range(n):
        if N[i, YIELDED]:
            _record(F, N, REC, i, t)
            F[i, CL], F[i, CR] = 0.0, 0.0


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
