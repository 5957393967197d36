"""A naive team driver: plain Python, one robot at a time, the equations as written.

The oracle of the compiled kernel (:mod:`rmipp.sim.physics.kernel`,
:mod:`rmipp.sim.physics.team_drive`). Nothing here calls the library's driving code: the robot
is integrated along exact arcs, odometry is the wheel travel corrupted by slip and Thrun's
odometry model (Thrun et al. 2005, Table 5.6, variances linear in the motion), the EKF predicts
with ``G P G^T + V M V^T`` written out (Table 7.2) and takes fixes with the Joseph-form update
(:func:`fix_update`, filterpy's ``ExtendedKalmanFilter.update`` written out), pure pursuit
is Coulter 1992 with the project's waypoint, corner and stuck rules, and the wheel commands
are limited as the robot's motors are. Every operation is done in the order the kernel does
it, so the two agree bit for bit; the closed forms are checked against the matrix forms (and
filterpy) in ``test_kernel.py`` and ``test_localization.py``.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, field

import numpy as np

from rmipp.sim.physics.chassis import BODY_RADIUS
from rmipp.sim.physics.chassis import TRACK_WIDTH as B
from rmipp.sim.physics.chassis import WHEEL_RADIUS as R
from rmipp.sim.physics.pursuit import polyline_distance  # numpy's, an independent form

hypot, sin, cos, sqrt = math.hypot, math.sin, math.cos, math.sqrt


def wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@dataclass
class Bot:
    """One robot: truth, encoders, commands, estimate, covariance, pursuit state, record."""

    x: float
    y: float
    th: float
    rng: np.random.Generator
    fix_rng: np.random.Generator
    noise: tuple[float, ...]  # alpha1..4, wheel_slip, scale (true odometry)
    model: tuple[float, ...]  # the same, the filter's belief
    kind: str  # "ekf" or "odometry"
    fix_rate: float
    fix_std: float
    lim: float
    act: float = 0.0
    al: float = 0.0
    ar: float = 0.0
    last: tuple[float, float] | None = None
    cl: float = 0.0
    cr: float = 0.0
    mean: tuple[float, float, float] = (0.0, 0.0, 0.0)
    cov: tuple[float, ...] = (0.0,) * 6  # P11 P12 P13 P22 P23 P33
    next_fix: int = 0
    fixes: int = 0
    status: str = "driving"
    passed: list[int] = field(default_factory=list)
    skipped: list[int] = field(default_factory=list)
    end: float = 0.0
    yielded: bool = False


def integrate(b: Bot, dt: float) -> None:
    wl, wr = b.cl, b.cr
    if b.act > 0.0:
        z0, z1 = b.rng.standard_normal(2).tolist()
        wl, wr = wl * (1.0 + b.act * z0), wr * (1.0 + b.act * z1)
    v, omega = R * 0.5 * (wl + wr), R * (wr - wl) / B
    dth = omega * dt
    if abs(dth) < 1e-9:
        b.x += v * dt * cos(b.th + 0.5 * dth)
        b.y += v * dt * sin(b.th + 0.5 * dth)
    else:
        r = v / omega
        b.x += r * (sin(b.th + dth) - sin(b.th))
        b.y -= r * (cos(b.th + dth) - cos(b.th))
    b.th = wrap(b.th + dth)
    b.al += wl * dt
    b.ar += wr * dt


def odometry(b: Bot) -> tuple[float, float, float, float, float]:
    """The noisy increment (rot1, trans, rot2) and wheel travels since the last read."""
    last = b.last if b.last is not None else (b.al, b.ar)
    d_l, d_r = (b.al - last[0]) * R, (b.ar - last[1]) * R
    b.last = (b.al, b.ar)
    z = b.rng.standard_normal(5).tolist()
    a1, a2, a3, a4, slip, scale = b.noise
    s = slip * sqrt(scale * 1.0)
    dl = d_l + s * sqrt(abs(d_l)) * z[0]
    dr = d_r + s * sqrt(abs(d_r)) * z[1]
    half = 0.5 * ((dr - dl) / B)  # the arc: rot1 = rot2 = half the turn, trans the chord
    chord = 0.5 * (dl + dr) * (1.0 - half * half / 6.0 if abs(half) < 1e-6 else sin(half) / half)
    a1, a2, a3, a4 = a1 * scale, a2 * scale, a3 * scale, a4 * scale
    rot1 = half + sqrt(a1 * abs(half) + a2 * abs(chord)) * z[2]
    trans = chord + sqrt(a3 * abs(chord) + a4 * (abs(half) + abs(half))) * z[3]
    rot2 = half + sqrt(a1 * abs(half) + a2 * abs(chord)) * z[4]
    return rot1, trans, rot2, dl, dr


def predict(b: Bot, rot1: float, trans: float, rot2: float, dl: float, dr: float) -> None:
    a1, a2, a3, a4, slip, scale = b.model
    r1, tr, r2 = abs(rot1), abs(trans), abs(rot2)
    M = [[a1 * scale * r1 + a2 * scale * tr, 0.0, 0.0],
         [0.0, a3 * scale * tr + a4 * scale * (r1 + r2), 0.0],
         [0.0, 0.0, a1 * scale * r2 + a2 * scale * tr]]
    if slip > 0.0:  # wheel slip through the linearised arc: J diag(var_l, var_r) J^T
        k = slip**2 * scale * 1.0
        vl, vr, hb = k * abs(dl), k * abs(dr), 0.5 / B
        c_rr, c_rt = hb * hb * (vl + vr), 0.5 * hb * (vr - vl)
        M[0][0] += c_rr
        M[1][1] += 0.25 * (vl + vr)
        M[2][2] += c_rr
        M[0][1] = M[1][0] = M[1][2] = M[2][1] = c_rt
        M[0][2] = M[2][0] = c_rr
    x, y, th = b.mean
    heading = th + rot1
    c, s = cos(heading), sin(heading)
    ga, gb = -trans * s, trans * c  # G = [[1, 0, ga], [0, 1, gb], [0, 0, 1]]
    p11, p12, p13, p22, p23, p33 = b.cov
    q13, q23 = p13 + ga * p33, p23 + gb * p33  # G P G^T, the upper triangle
    n11, n12, n22 = p11 + ga * p13 + ga * q13, p12 + ga * p23 + gb * q13, p22 + gb * p23 + gb * q23
    # V = [[ga, c, 0], [gb, s, 0], [1, 0, 1]]: V M V^T from the columns of M V^T
    w1 = (M[0][0] * ga + M[0][1] * c, M[0][1] * ga + M[1][1] * c)
    w2 = (M[0][0] * gb + M[0][1] * s, M[0][1] * gb + M[1][1] * s)
    w3 = (M[0][0] + M[0][2], M[0][1] + M[1][2], M[0][2] + M[2][2])
    b.cov = (n11 + (ga * w1[0] + c * w1[1]), n12 + (ga * w2[0] + c * w2[1]),
             q13 + (ga * w3[0] + c * w3[1]), n22 + (gb * w2[0] + s * w2[1]),
             q23 + (gb * w3[0] + s * w3[1]), p33 + (w3[0] + w3[2]))
    b.mean = (x + trans * c, y + trans * s, wrap(wrap(heading + rot2)))


def fix_update(b: Bot, zx: float, zy: float) -> None:
    """EKF update with H = [I_2 0], R = r I_2 (Thrun et al. 2005, Table 3.3; filterpy's Joseph
    form): K = P H^T S^-1, mu + K (z - H mu), (I - K H) P (I - K H)^T + K R K^T."""
    r = b.fix_std * b.fix_std
    p11, p12, p13, p22, p23, p33 = b.cov
    P = [[p11, p12, p13], [p12, p22, p23], [p13, p23, p33]]
    s11, s12, s22 = p11 + r, p12, p22 + r
    det = s11 * s22 - s12 * s12
    Si = [[s22 / det, -s12 / det], [-s12 / det, s11 / det]]
    K = [[P[i][0] * Si[0][0] + P[i][1] * Si[1][0], P[i][0] * Si[0][1] + P[i][1] * Si[1][1]]
         for i in range(3)]
    y = (zx - b.mean[0], zy - b.mean[1])
    mean = [b.mean[i] + (K[i][0] * y[0] + K[i][1] * y[1]) for i in range(3)]
    A = [[1.0 - K[0][0], -K[0][1]], [-K[1][0], 1.0 - K[1][1]], [-K[2][0], -K[2][1]]]  # I - K H
    # (I - K H) P; the third column of I - K H is (0, 0, 1)
    AP = [[A[i][0] * P[0][j] + A[i][1] * P[1][j] for j in range(3)] for i in range(2)]
    AP.append([A[2][0] * P[0][j] + A[2][1] * P[1][j] + P[2][j] for j in range(3)])

    def joseph(i: int, j: int) -> float:
        v = AP[i][0] * A[j][0] + AP[i][1] * A[j][1]
        if j == 2:
            v = v + AP[i][2]
        return v + r * (K[i][0] * K[j][0] + K[i][1] * K[j][1])

    b.mean = (mean[0], mean[1], wrap(mean[2]))
    b.cov = tuple(joseph(i, j) for i, j in ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)))


def acceptance(p: object, cov: tuple[float, ...], base: float) -> float:
    """The acceptance radius: k sigma of the worst axis of the (x, y) covariance, capped,
    at least the fixed tolerance (the largest eigenvalue of [[p11, p12], [p12, p22]])."""
    if p.acceptance_sigmas <= 0.0:
        return base
    p11, p12, _, p22, _, _ = cov
    half = 0.5 * (p11 - p22)
    lam = 0.5 * (p11 + p22) + sqrt(half * half + p12 * p12)
    r = min(p.acceptance_cap, p.acceptance_sigmas * sqrt(max(lam, 0.0)))
    return max(base, r)


class Pursuit:
    """Pure pursuit (Coulter 1992) of one path, with the corner, waypoint, stuck and recovery
    rules; ``replan(robot, estimate, waypoint)`` gives a recovery's detour (default none)."""

    def __init__(self, path: np.ndarray, p: object, replan=None, robot: int = 0) -> None:
        self.p, self.replan, self.robot = p, replan, robot
        self.set_path([(float(a), float(b)) for a, b in path], list(range(len(path))))
        self.k = 0  # the next vertex
        self.mode, self.mode_t, self.back_from = "none", 0.0, (0.0, 0.0)
        self.recoveries = self.total = 0

    def set_path(self, pts: list[tuple[float, float]], wps: list[int]) -> None:
        p = self.p
        self.pts, self.wps = pts, wps  # wps: planned index of each vertex, -1 if inserted
        path = np.array(pts, dtype=float)
        seg = np.diff(path, axis=0)
        self.lens = np.hypot(*seg.T).tolist() if len(seg) else []
        self.arc = np.concatenate([[0.0], np.cumsum(self.lens)]).tolist()
        k = len(self.pts)
        heading = np.arctan2(seg[:, 1], seg[:, 0]) if len(seg) else np.zeros(0)
        self.sharp = [i == k - 1 for i in range(k)]
        for i in range(1, k - 1):
            if self.lens[i - 1] > 1e-12 and self.lens[i] > 1e-12:
                self.sharp[i] = abs(wrap(float(heading[i] - heading[i - 1]))) > p.corner_angle
        self.next_sharp = [next(j for j in range(i, k) if self.sharp[j]) for i in range(k)]
        self.window = 4.0 * max(p.lookahead, 0.5)
        self.progress, self.turning = 0.0, False
        self.ref_t: float | None = None
        self.ref_progress, self.ref_dist, self.ref_passed = 0.0, math.inf, 0
        self.ref_closest = math.inf

    def segment(self, j: int) -> tuple[float, float, float, float, float]:
        (ax, ay), (bx, by) = self.pts[j], self.pts[j + 1]
        return ax, ay, bx - ax, by - ay, self.lens[j]

    def project(self, px: float, py: float, s_max: float) -> float:
        """Arc length of the closest path point within [progress, min(s_max, progress + window)]."""
        lo = self.progress
        s_max = min(s_max, lo + self.window)
        j0 = max(bisect.bisect_right(self.arc, lo) - 1, 0)
        j1 = min(bisect.bisect_left(self.arc, s_max), len(self.arc) - 1)
        best_s, best_d = lo, math.inf
        for j in range(j0, min(max(j0 + 1, j1), len(self.pts) - 1)):
            ax, ay, dx, dy, length = self.segment(j)
            if length <= 0:
                continue
            u = min(max(((px - ax) * dx + (py - ay) * dy) / (length * length), 0.0), 1.0)
            s = min(max(self.arc[j] + u * length, lo), s_max)
            frac = min(max((s - self.arc[j]) / length, 0.0), 1.0)
            d = hypot(ax + frac * dx - px, ay + frac * dy - py)
            if d < best_d:
                best_s, best_d = s, d
        return best_s

    def point_at(self, s: float) -> tuple[float, float]:
        if len(self.pts) == 1:
            return self.pts[0]
        s = min(max(s, 0.0), self.arc[-1])
        j = min(max(bisect.bisect_right(self.arc, s) - 1, 0), len(self.pts) - 2)
        ax, ay, dx, dy, length = self.segment(j)
        frac = 0.0 if length <= 0 else min(max((s - self.arc[j]) / length, 0.0), 1.0)
        return ax + frac * dx, ay + frac * dy

    def advance(self, b: Bot, new: list, kind: str) -> None:
        """The next vertex is passed (``kind`` "reached") or given up ("skipped")."""
        wp = self.wps[self.k]
        if wp >= 0:
            self.recoveries = 0
            (new if kind == "reached" else b.skipped).append(wp)
        self.k, self.turning = self.k + 1, False

    def recover(self, b: Bot, t: float) -> tuple[float, float]:
        """Stop for one fix period, reverse straight, then replan from the estimate."""
        px, py, _ = b.mean
        if self.mode == "stop":
            if b.fix_rate > 0.0 and t - self.mode_t < 1.0 / b.fix_rate - 1e-9:
                return 0.0, 0.0
            self.mode, self.mode_t, self.back_from = "back", t, (px, py)
        p = self.p
        moved = hypot(px - self.back_from[0], py - self.back_from[1])
        if moved < p.back_distance and t - self.mode_t < 2.0 * p.back_distance / p.back_speed:
            return -p.back_speed, 0.0
        # replan: from the estimate through the detour to the vertex not reached, then on
        target = self.pts[self.k]
        mates = np.array([(px + (o.x - b.x), py + (o.y - b.y)) for o in self.team
                          if o is not b and o.status != "driving"]).reshape(-1, 2)
        via = [] if self.replan is None else [
            (float(a), float(c)) for a, c in self.replan(
                self.robot, np.array([px, py]), np.array(target), mates)]
        self.set_path([(px, py), *via, *self.pts[self.k:]],
                      [-1] * (1 + len(via)) + self.wps[self.k:])
        self.k, self.mode = 1, "none"
        return 0.0, 0.0

    def update(self, b: Bot, t: float) -> tuple[float, float, list[int]]:
        """(v, omega, waypoints passed now) for the estimate of ``b``; sets ``b.status``."""
        p, (px, py, th), new = self.p, b.mean, []
        if self.mode != "none":
            return (*self.recover(b, t), new)
        last = len(self.pts) - 1
        while self.k <= last:
            k = self.k
            self.progress = max(self.progress, self.project(px, py, self.arc[self.next_sharp[k]]))
            tol = acceptance(p, b.cov, p.arrival_tolerance if k == last else p.waypoint_tolerance)
            close = hypot(self.pts[k][0] - px, self.pts[k][1] - py) <= tol
            if not (close or (not self.sharp[k] and self.progress >= self.arc[k])):
                break
            self.advance(b, new, "reached")
        if self.k > last:
            b.status = "arrived"
            return 0.0, 0.0, new
        k = self.k
        d = hypot(self.pts[k][0] - px, self.pts[k][1] - py)
        if (self.ref_t is None or k > self.ref_passed
                or self.progress >= self.ref_progress + p.stuck_distance
                or d <= self.ref_dist - p.stuck_distance):
            self.ref_t, self.ref_progress, self.ref_dist, self.ref_passed = t, self.progress, d, k
            self.ref_closest = d
        else:
            self.ref_closest = min(self.ref_closest, d)
            if t - self.ref_t >= p.stuck_time:
                self.ref_t = None
                if self.ref_closest <= p.stuck_reach:
                    self.advance(b, new, "reached")  # hovering within reach: passed
                elif self.recoveries < p.max_recoveries:
                    self.mode, self.mode_t = "stop", t
                    self.recoveries, self.total = self.recoveries + 1, self.total + 1
                elif p.max_recoveries > 0 and k == last and d <= p.park_reach:
                    self.advance(b, new, "skipped")  # parks short of its goal, recorded
                    b.status = "parked"
                    return 0.0, 0.0, new
                elif k == last or p.max_recoveries <= 0:
                    b.status = "stuck"
                    return 0.0, 0.0, new
                else:
                    self.advance(b, new, "skipped")  # given up, recorded
                if self.k > last:
                    b.status = "arrived"
                    return 0.0, 0.0, new
                if self.mode != "none":
                    return (*self.recover(b, t), new)
        k = self.k
        limit = self.next_sharp[k]
        gx_w, gy_w = self.point_at(min(self.progress + p.lookahead, self.arc[limit]))
        if hypot(gx_w - px, gy_w - py) < 1e-9:
            gx_w, gy_w = self.pts[limit]
        c, s = cos(th), sin(th)
        gx, gy = c * (gx_w - px) + s * (gy_w - py), -s * (gx_w - px) + c * (gy_w - py)
        alpha = math.atan2(gy, gx)
        if abs(alpha) > p.turn_in_place_angle:
            self.turning = True
        elif abs(alpha) < p.align_angle:
            self.turning = False
        rate = p.max_turn_rate
        if self.turning:
            return 0.0, min(max(p.turn_gain * alpha, -rate), rate), new
        kappa = 2.0 * gy / (gx * gx + gy * gy)  # Coulter 1992: the pursuit arc's curvature
        ramp = hypot(self.pts[limit][0] - px, self.pts[limit][1] - py) / p.slow_distance
        v = max(p.max_speed * min(ramp, 1.0), p.min_speed)
        if abs(kappa) * v > rate:
            v = rate / abs(kappa)
        return v, kappa * v, new


def command(b: Bot, v: float, omega: float) -> None:
    """Inverse kinematics, both wheels scaled by one factor to the limit, then clipped."""
    left, right = (v - 0.5 * omega * B) / R, (v + 0.5 * omega * B) / R
    peak = max(abs(left), abs(right))
    if peak > b.lim:
        left, right = left * (b.lim / peak), right * (b.lim / peak)
    b.cl, b.cr = min(max(left, -b.lim), b.lim), min(max(right, -b.lim), b.lim)


# ----------------------------------------------------------------------- ORCA
def orca_plane(px, py, vx, vy, r, tau, dt):
    """ORCA's half-plane (van den Berg et al. 2011): (n, u) for p = p_B - p_A, v = v_A - v_B:
    the cut-off arc, a leg, or (overlapping) the disc of one time step."""
    dist2, r2 = px * px + py * py, r * r
    if dist2 <= r2:
        wx, wy = vx - px / dt, vy - py / dt
        wl = sqrt(wx * wx + wy * wy)
        if wl == 0.0:
            wx, wy, wl = -px, -py, sqrt(dist2)
            if wl == 0.0:
                wx, wy, wl = 1.0, 0.0, 1.0
        nx, ny = wx / wl, wy / wl
        return nx, ny, nx * (r / dt - wl), ny * (r / dt - wl)
    wx, wy = vx - px / tau, vy - py / tau
    w2, dot = wx * wx + wy * wy, wx * px + wy * py
    if dot < 0.0 and dot * dot > r2 * w2:
        wl = sqrt(w2)
        nx, ny = wx / wl, wy / wl
        return nx, ny, nx * (r / tau - wl), ny * (r / tau - wl)
    leg = sqrt(dist2 - r2)
    if px * wy - py * wx > 0.0:
        dx, dy = (px * leg - py * r) / dist2, (px * r + py * leg) / dist2
        nx, ny = -dy, dx
    else:
        dx, dy = (px * leg + py * r) / dist2, (-px * r + py * leg) / dist2
        nx, ny = dy, -dx
    s = vx * dx + vy * dy
    return nx, ny, s * dx - vx, s * dy - vy


def lp_line(planes, i, radius, o, direction):
    nx, ny, c = planes[i]
    qx, qy, dx, dy = c * nx, c * ny, -ny, nx
    if radius * radius - c * c < 0.0:
        return None
    lo, hi = -sqrt(radius * radius - c * c), sqrt(radius * radius - c * c)
    for mx, my, cj in planes[:i]:
        a, h = mx * dx + my * dy, mx * qx + my * qy - cj
        if abs(a) <= 1e-12:
            if h < 0.0:
                return None
            continue
        if a > 0.0:
            lo = max(lo, -h / a)
        else:
            hi = min(hi, -h / a)
        if lo > hi:
            return None
    if direction:
        t = hi if o[0] * dx + o[1] * dy > 0.0 else lo
    else:
        t = min(max((o[0] - qx) * dx + (o[1] - qy) * dy, lo), hi)
    return qx + t * dx, qy + t * dy


def lp_closest(planes, radius, o, direction):
    if direction:
        x = (o[0] * radius, o[1] * radius)
    else:
        norm = sqrt(o[0] * o[0] + o[1] * o[1])
        x = (o[0] / norm * radius, o[1] / norm * radius) if norm > radius else o
    for i, (nx, ny, c) in enumerate(planes):
        if nx * x[0] + ny * x[1] < c:
            got = lp_line(planes, i, radius, o, direction)
            if got is None:
                return i, x
            x = got
    return len(planes), x


def lp_least_violation(planes, start, radius, x):
    worst = 0.0
    for i in range(start, len(planes)):
        ni_x, ni_y, ci = planes[i]
        if ci - (ni_x * x[0] + ni_y * x[1]) > worst:
            proj = []
            for mx_, my_, cj in planes[:i]:
                mx, my = mx_ - ni_x, my_ - ni_y
                norm = sqrt(mx * mx + my * my)
                if norm >= 1e-12:
                    proj.append((mx / norm, my / norm, (cj - ci) / norm))
            got, y = lp_closest(proj, radius, (ni_x, ni_y), True)
            if got == len(proj):
                x = y
            worst = ci - (ni_x * x[0] + ni_y * x[1])
    return x


def centre(b: Bot, d: float) -> tuple[float, float, float, float]:
    """The effective centre d ahead of the axle and its velocity under b's last command."""
    v, w = R * 0.5 * (b.cl + b.cr), R * (b.cr - b.cl) / B
    c, s = cos(b.th), sin(b.th)
    return b.x + d * c, b.y + d * s, v * c - w * d * s, v * s + w * d * c


def avoid(bots: list[Bot], cmds: list, centres: list, p: object, dt: float) -> None:
    """ORCA for every driving robot with neighbours in range; its command replaced."""
    from rmipp.sim.physics.pursuit import orca_radius

    rad, d = orca_radius(p), p.orca_offset
    rng = 2.0 * rad + p.orca_horizon * 2.0 * p.max_speed
    settled = ("arrived", "parked", "stuck")  # finished robots give way to driving ones
    for i, b in enumerate(bots):
        if b.status != "driving" and b.status not in settled:
            continue
        if b.status != "driving":
            cmds[i] = (0.0, 0.0)
            b.cl = b.cr = 0.0
        ex, ey, evx, evy = centres[i]
        planes, near_driver = [], False
        for j, other in enumerate(bots):
            ox, oy, ovx, ovy = centres[j]
            px, py = ox - ex, oy - ey
            if j == i or px * px + py * py > rng * rng:
                continue
            near_driver = near_driver or other.status == "driving"
            share = 1.0  # the other does not avoid
            if other.status == "driving":  # a finished robot takes all of u against a driver
                share = 0.5 if b.status == "driving" else 1.0
            elif other.status in settled:  # ... and a driver a quarter against it
                share = 0.25 if b.status == "driving" else 0.5
            nx, ny, ux, uy = orca_plane(px, py, evx - ovx, evy - ovy, 2.0 * rad, p.orca_horizon, dt)
            planes.append((nx, ny, nx * (evx + share * ux) + ny * (evy + share * uy)))
        if not planes or not (b.status == "driving" or near_driver):
            continue
        if b.status != "driving":
            b.yielded = True
        c, s = cos(b.th), sin(b.th)
        v, w = cmds[i]
        o = (v * c - w * d * s, v * s + w * d * c)
        radius = max(p.max_speed, sqrt(o[0] * o[0] + o[1] * o[1]))
        got, x = lp_closest(planes, radius, o, False)
        if got < len(planes):
            x = lp_least_violation(planes, got, radius, x)
        command(b, x[0] * c + x[1] * s, (-x[0] * s + x[1] * c) / d)


def overlaps(bots: list[Bot], touching: set, contacts: list[int]) -> set:
    """Pairs whose footprint discs begin to overlap (the kinematic twin's contacts)."""
    now = {(i, j) for i in range(len(bots)) for j in range(i + 1, len(bots))
           if hypot(bots[j].x - bots[i].x, bots[j].y - bots[i].y) < 2.0 * BODY_RADIUS}
    for i, j in now - touching:
        contacts[i] += 1
        contacts[j] += 1
    return now


def _physics_step(bots: list[Bot], bodies: list, world: object, substeps: int) -> None:
    """PyBullet integrates: the last commands go to the bodies, the world steps, the poses and
    encoder angles are read back."""
    for b, body in zip(bots, bodies, strict=True):  # the team's commands, every step
        body.apply_wheel_command(b.cl, b.cr)
    world.step(substeps)
    for b, body in zip(bots, bodies, strict=True):
        (b.x, b.y, b.th), (b.al, b.ar) = body.pose_values(), body.wheel_angles()


def drive(bots: list[Bot], paths: list[np.ndarray], p: object, *, dt: float, time_step: float,
          substeps: int, steps0: int, max_ticks: int, on_waypoint=None, bodies=None,
          world=None, replan=None) -> dict:
    """The team's drive, robot after robot and tick after tick; with ``bodies`` (physics
    robots of ``world``) PyBullet integrates instead of the exact arcs."""
    ctrls = [Pursuit(np.asarray(path, dtype=float), p, replan, i) for i, path in enumerate(paths)]
    for c in ctrls:
        c.team = bots
    track = [{"pos": [], "loc": [], "rec": [], "xte": []} for _ in bots]
    tick = 0
    touching: set = set()
    contacts = [0] * len(bots)
    while True:
        t_world = (steps0 + tick * substeps) * time_step
        t = t_world - steps0 * time_step
        if tick and bodies is None:
            for b in bots:
                integrate(b, dt)
        elif tick:
            _physics_step(bots, bodies, world, substeps)
        centres = [centre(b, p.orca_offset) for b in bots]
        if bodies is None and len(bots) > 1:
            touching = overlaps(bots, touching, contacts)
        cmds = [(0.0, 0.0)] * len(bots)
        for i, (b, ctrl, tr) in enumerate(zip(bots, ctrls, track, strict=True)):
            if b.status != "driving":
                continue
            inc = odometry(b)
            predict(b, *inc)
            if b.fix_rate > 0.0 and t_world * b.fix_rate + 1e-9 >= b.next_fix:
                b.next_fix = math.floor(t_world * b.fix_rate + 1e-9) + 1
                n0, n1 = b.fix_rng.standard_normal(2).tolist()
                if b.kind == "ekf":
                    fix_update(b, b.x + b.fix_std * n0, b.y + b.fix_std * n1)
                    b.fixes += 1
            tr["pos"].append((b.x, b.y))
            tr["xte"].append(polyline_distance([(b.x, b.y)], ctrl.pts)[0])
            tr["loc"].append(hypot(b.x - b.mean[0], b.y - b.mean[1]))
            v = omega = 0.0
            if tick >= max_ticks:
                b.status = "timeout"
            else:
                v, omega, new = ctrl.update(b, t)
                for wp in new:
                    b.passed.append(wp)
                    if on_waypoint is not None:
                        on_waypoint(i, wp, (b.x, b.y, b.th), b.mean, t)
            if b.status != "driving":
                v = omega = 0.0
                b.end = t
            command(b, v, omega)
            cmds[i] = (v, omega)
            tr["rec"].append((t, b.x, b.y, b.th, *b.mean))
        if p.avoidance and len(bots) > 1:
            avoid(bots, cmds, centres, p, dt)
        if all(b.status != "driving" for b in bots):
            for b, tr in zip(bots, track, strict=True):
                if b.yielded:  # gave way after it finished: its last pose, and it stops
                    tr["rec"].append((t, b.x, b.y, b.th, *b.mean))
                    b.cl = b.cr = 0.0
            return {"tracks": track, "ticks": tick, "recoveries": [c.total for c in ctrls],
                    "contacts": contacts}
        tick += 1
