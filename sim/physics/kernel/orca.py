"""The kernel's reciprocal collision avoidance (ORCA, van den Berg et al. 2011).

The half-plane one robot induces on another (:func:`orca_half_plane`), the 2D and 3D linear
programs (:func:`lp_closest`, :func:`lp_least_violation`) and the team pass that replaces the
pursuit's commands by the closest safe ones (:func:`_avoid`, through the effective centres of
Snape et al. 2010, :func:`_effective_centres`)."""

from __future__ import annotations

import math

from rmipp.sim.physics.kernel.jit import kernel_jit as _jit
from rmipp.sim.physics.kernel.layout import (
    ARRIVED,
    CL,
    CR,
    DRIVER_SHARE,
    DRIVING,
    DT,
    EPX,
    EPY,
    EVX,
    EVY,
    LIM,
    MAX_SPEED,
    ORCA_D,
    ORCA_R,
    ORCA_RANGE,
    ORCA_TAU,
    PARKED,
    RADIUS,
    STATUS,
    STUCK,
    TH,
    TRACK,
    VCMD,
    WCMD,
    YIELDED,
    X,
    Y,
)
from rmipp.sim.physics.kernel.motion import wheel_command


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
