"""The fused team driver of the kinematic backend: one robot's control tick in one frame.

:func:`rmipp.sim.physics.control.drive` steps a team tick by tick: for every robot it reads
odometry (:meth:`KinematicRobot.read_odometry_values` and :meth:`OdometryNoise.corrupt_values`),
predicts the pose filter (:meth:`PoseEstimator.predict_values`), takes a position fix when one
is due, runs pure pursuit (:meth:`PurePursuit.update_values`, Coulter 1992), sends the command
(:meth:`KinematicRobot.command`) and then integrates every robot (:meth:`KinematicRobot.step`).
That is about thirty Python calls and a few hundred attribute look-ups per robot and tick, and
a mission has about 30,000 robot ticks.

:func:`drive_fused` runs the same arithmetic, in the same order and on the same plain floats,
inside one generator per robot (:func:`_lane`) whose frame holds the robot's whole state in
local variables: the robot's pose, wheel angles and commands, the filter's mean and
covariance, the controller's progress and the odometry noise parameters. Each tick resumes
every generator once. The odometry noise is drawn from the robot's own Generator in blocks
(:class:`~rmipp.sim.physics.normals.BufferedNormals`) and consumed in the original order; the
Generator is put back where one-at-a-time draws would have left it when the drive ends. The
position-fix update stays filterpy's (:meth:`PoseEstimator.maybe_fix`, once a second). Every
result is bit-for-bit that of the per-robot path (``drive(..., fused=False)``), checked in
``tests/sim/physics/test_team_drive.py`` and by the pinned missions.

It applies (:func:`fused_applies`) when every robot is a :class:`KinematicRobot` of a world
without physics bodies that holds exactly these robots, every estimator is an EKF or dead
reckoning, and no two of them share a random stream. During the drive the robot and
estimator objects are not updated; their states are written back when the drive ends (also
on an exception). Callbacks get the poses as arguments.
"""

from __future__ import annotations

import math
from bisect import bisect_left, bisect_right
from collections.abc import Callable, Generator, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rmipp.sim.physics.chassis import TRACK_WIDTH, WHEEL_RADIUS
from rmipp.sim.physics.localization import PoseEstimator
from rmipp.sim.physics.normals import BufferedNormals
from rmipp.sim.physics.odometry import _ONE_METRE, OdometryNoise
from rmipp.sim.physics.pursuit import PurePursuit
from rmipp.sim.physics.robot import KinematicRobot, KinematicWorld
from rmipp.sim.physics.world import World

__all__ = ["Track", "drive_fused", "fused_applies"]

_TWO_PI = 2.0 * math.pi
_PI = math.pi

#: Standard normals drawn at once per robot (five per control tick).
NORMAL_BLOCK = 4096


@dataclass
class Track:
    """What the driver records for one robot: flat lists of floats, (x, y, theta) per
    record and (x, y) per tick, plus running statistics and the outcome."""

    times: list[float] = field(default_factory=list)
    true: list[float] = field(default_factory=list)
    est: list[float] = field(default_factory=list)
    positions: list[float] = field(default_factory=list)
    loc_sum: float = 0.0
    loc_last: float = 0.0
    ticks: int = 0
    passed: list[int] = field(default_factory=list)
    status: str = "driving"
    end_time: float = 0.0


#: The methods whose statements :func:`_lane` runs inline (or, for ``step``, replaces).
_INLINED: dict[type, tuple[str, ...]] = {
    KinematicRobot: (
        "pose_values", "read_odometry_values", "command", "step", "_wheel_angles",
        "_apply_wheel_speeds",
    ),
    PoseEstimator: ("pose_values", "predict_values", "maybe_fix"),
    OdometryNoise: ("corrupt_values", "covariance_values"),
    PurePursuit: ("update_values", "_project", "_point_at"),
    World: ("step",),
    KinematicWorld: ("step",),
}
_ORIGINAL = {(cls, name): getattr(cls, name) for cls, names in _INLINED.items() for name in names}


def _as_written(obj: Any) -> bool:
    """Whether ``obj`` has the methods :func:`_lane` inlines as they are written (none
    replaced on its class or on the object: a stub or a wrapper in a test, say)."""
    cls = type(obj)
    own = getattr(obj, "__dict__", {})
    return all(
        getattr(cls, name) is _ORIGINAL[cls, name] and name not in own for name in _INLINED[cls]
    )


def fused_applies(world: Any, robots: Sequence[Any], estimators: Sequence[Any]) -> bool:
    """Whether :func:`drive_fused` gives the per-robot driver's results for this team.

    True for kinematic robots (exactly :class:`KinematicRobot`) that are all and only the
    robots of a world without physics bodies, EKF or dead-reckoning estimators, random
    streams that are not shared (the draws are buffered per stream), and the inlined methods
    as written (a method replaced on a class or an object, say a stub estimator in a test,
    sends the team to the per-robot loop, which calls it).
    """
    if type(world) not in (World, KinematicWorld) or not _as_written(world):
        return False
    if not all(type(r) is KinematicRobot and _as_written(r) for r in robots):
        return False
    if not all(
        type(e) is PoseEstimator and e.kind in ("ekf", "odometry") and _as_written(e)
        for e in estimators
    ):
        return False
    noises = [r.odometry_noise for r in robots] + [e.odometry_noise for e in estimators]
    if not all(type(m) is OdometryNoise and _as_written(m) for m in noises):
        return False
    if not all(
        getattr(PurePursuit, m) is _ORIGINAL[PurePursuit, m] for m in _INLINED[PurePursuit]
    ):
        return False
    if getattr(world, "has_bodies", True) or not callable(getattr(world, "advance_clock", None)):
        return False
    held = getattr(world, "kinematic_robots", None)
    if held is None or len(held) != len(robots):
        return False
    ids = {id(r) for r in robots}
    if len(ids) != len(robots) or ids != {id(r) for r in held}:
        return False
    if len({id(e) for e in estimators}) != len(estimators):
        return False
    streams = [id(r.rng) for r in robots] + [id(e.rng) for e in estimators]
    return len(set(streams)) == len(streams)


def drive_fused(
    world: Any,
    robots: Sequence[KinematicRobot],
    estimators: Sequence[PoseEstimator],
    controllers: Sequence[PurePursuit],
    tracks: Sequence[Track],
    *,
    substeps: int,
    max_ticks: int,
    tick_n: int,
    record_n: int,
    on_waypoint: Callable[[int, int, NDArray[np.float64], NDArray[np.float64], float], None]
    | None,
    on_tick: Callable[[float, NDArray[np.float64], NDArray[np.float64]], None] | None,
) -> None:
    """The tick loop of :func:`rmipp.sim.physics.control.drive`, fused (see the module).

    ``controllers`` are reset on the paths; ``tracks`` are filled in place. The caller has
    validated the arguments and checked :func:`fused_applies`.
    """
    n = len(robots)
    dt = substeps * world.time_step  # what World.step / KinematicWorld.step pass to robot.step
    true_now: list[tuple[float, float, float]] = [r.pose_values() for r in robots]
    est_now: list[tuple[float, float, float]] = [e.pose_values() for e in estimators]
    lanes = [
        _lane(i, robots[i], estimators[i], controllers[i], tracks[i], float(dt), on_waypoint,
              true_now, est_now)
        for i in range(n)
    ]
    t0 = world.time
    try:
        for lane in lanes:
            next(lane)
        sends = [lane.send for lane in lanes]
        tick = 0
        while True:
            t_world = world.time
            t = t_world - t0
            publish = on_tick is not None and tick % tick_n == 0
            msg = (t_world, t, tick % record_n == 0, tick >= max_ticks, 1 if tick else 0, publish)
            driving = j = 0
            try:
                for j in range(n):
                    driving += sends[j](msg)
            except BaseException:
                if tick:  # as in the per-robot loop, every robot has moved for this tick
                    step_only = (t_world, t, False, False, 2, False)
                    for send in sends[j + 1 :]:
                        send(step_only)
                raise
            if publish:
                on_tick(  # type: ignore[misc]
                    t,
                    np.array(true_now, dtype=float).reshape(n, 3),
                    np.array(est_now, dtype=float).reshape(n, 3),
                )
            if not driving:
                break
            world.advance_clock(substeps)
            tick += 1
    finally:
        for lane in lanes:
            lane.close()  # writes the states back


def _lane(
    i: int,
    robot: KinematicRobot,
    est: PoseEstimator,
    ctrl: PurePursuit,
    tr: Track,
    dt: float,
    on_waypoint: Callable[..., None] | None,
    true_now: list[tuple[float, float, float]],
    est_now: list[tuple[float, float, float]],
) -> Generator[bool, tuple[float, float, bool, bool, bool], None]:
    """One robot's ticks. Receives ``(t_world, t, record, timeout, step, publish)`` with
    ``step`` 0 (the first tick: control only), 1 (integrate the last command, then control)
    or 2 (integrate only) and ``publish`` when the poses go to ``on_tick`` (into ``true_now``
    and ``est_now``), yields whether the robot is still driving. Every block below is the
    method named in its comment, statement for statement, on local variables."""
    hypot, sqrt, sin, cos, atan2 = math.hypot, math.sqrt, math.sin, math.cos, math.atan2
    # robot state (KinematicRobot)
    x, y, th, ang_l, ang_r, last, cmd_l, cmd_r = robot.kinematic_state()
    has_read = last is not None
    last_l, last_r = last if last is not None else (ang_l, ang_r)
    lim = robot.params.max_wheel_speed
    act = robot.actuation_noise
    normals = BufferedNormals(robot.rng, NORMAL_BLOCK)
    buf: list[float] = []
    k = nbuf = 0
    # true odometry noise (OdometryNoise.corrupt_values), constants evaluated as there
    noise = robot.odometry_noise
    slip = noise.wheel_slip * math.sqrt(noise.scale * _ONE_METRE)
    o1, o2 = noise.alpha1 * noise.scale, noise.alpha2 * noise.scale
    o3, o4 = noise.alpha3 * noise.scale, noise.alpha4 * noise.scale
    # the filter's noise model (OdometryNoise.covariance_values)
    model = est.odometry_noise
    b1, b2 = model.alpha1 * model.scale, model.alpha2 * model.scale
    b3, b4 = model.alpha3 * model.scale, model.alpha4 * model.scale
    model_slip = model.wheel_slip > 0.0
    slip_k = model.wheel_slip**2 * model.scale * _ONE_METRE
    half_b = 0.5 / TRACK_WIDTH
    bb, hb = half_b * half_b, 0.5 * half_b
    # filter state (PoseEstimator)
    (mx, my, mth), (p11, p12, p13, p22, p23, p33) = est.filter_values()
    fix_rate, next_fix = est.fix_rate, est.next_fix
    # controller (PurePursuit, just reset)
    if ctrl.status != "driving" or ctrl.passed != 0:
        raise ValueError("the controllers must be freshly reset")
    tab = ctrl.tables()
    pts, arc, sharp = tab["pts"], tab["arc"], tab["sharp"]
    next_sharp, segs, window = tab["next_sharp"], tab["segs"], tab["window"]
    last_wp, npts, nsegs, narc = len(pts) - 1, len(pts), len(segs), len(arc)
    arc_end = arc[-1]
    prm = ctrl.params
    lookahead, max_speed, rate, min_speed = (
        prm.lookahead, prm.max_speed, prm.max_turn_rate, prm.min_speed
    )
    slow_distance, arrival_tol, wp_tol = (
        prm.slow_distance, prm.arrival_tolerance, prm.waypoint_tolerance
    )
    turn_in_place, align, turn_gain = prm.turn_in_place_angle, prm.align_angle, prm.turn_gain
    stuck_time, stuck_distance, stuck_reach = prm.stuck_time, prm.stuck_distance, prm.stuck_reach
    progress, passed, turning = ctrl.progress, 0, False
    ref_time: float | None = None
    ref_progress, ref_dist, ref_passed, ref_closest = 0.0, math.inf, 0, math.inf
    # track
    times, true_rec, est_rec, positions = tr.times, tr.true, tr.est, tr.positions
    loc_sum, loc_last, ticks = tr.loc_sum, tr.loc_last, tr.ticks
    status = "driving"
    inf = math.inf
    try:
        msg = yield True
        while True:
            t_world, t, record, timeout, step, publish = msg
            if step:
                # ---- KinematicRobot.step(dt)
                wl, wr = cmd_l, cmd_r
                if act > 0.0:
                    if k + 2 > nbuf:
                        buf = normals.refill(k)
                        k, nbuf = 0, len(buf)
                    z0, z1 = buf[k], buf[k + 1]
                    k += 2
                    wl = wl * (1.0 + act * z0)
                    wr = wr * (1.0 + act * z1)
                v = WHEEL_RADIUS * 0.5 * (wl + wr)
                omega = WHEEL_RADIUS * (wr - wl) / TRACK_WIDTH
                dth = omega * dt
                if abs(dth) < 1e-9:
                    x += v * dt * cos(th + 0.5 * dth)
                    y += v * dt * sin(th + 0.5 * dth)
                else:
                    radius = v / omega
                    x += radius * (sin(th + dth) - sin(th))
                    y -= radius * (cos(th + dth) - cos(th))
                th = (th + dth + _PI) % _TWO_PI - _PI
                ang_l += wl * dt
                ang_r += wr * dt
                if publish:
                    true_now[i] = (x, y, th)
            if status != "driving" or step == 2:
                msg = yield status == "driving"
                continue
            # ---- read_odometry_values -> corrupt_values
            d_left = (ang_l - last_l) * WHEEL_RADIUS
            d_right = (ang_r - last_r) * WHEEL_RADIUS
            last_l, last_r, has_read = ang_l, ang_r, True
            if k + 5 > nbuf:
                buf = normals.refill(k)
                k, nbuf = 0, len(buf)
            z0, z1, z2, z3, z4 = buf[k : k + 5]
            k += 5
            dl = d_left + slip * sqrt(abs(d_left)) * z0
            dr = d_right + slip * sqrt(abs(d_right)) * z1
            half = 0.5 * ((dr - dl) / TRACK_WIDTH)
            ds = 0.5 * (dl + dr)
            sinc = 1.0 - half * half / 6.0 if abs(half) < 1e-6 else sin(half) / half
            rot1, trans, rot2 = half, ds * sinc, half
            r1, tr_, r2 = abs(rot1), abs(trans), abs(rot2)
            rot1 += sqrt(o1 * r1 + o2 * tr_) * z2
            trans += sqrt(o3 * tr_ + o4 * (r1 + r2)) * z3
            rot2 += sqrt(o1 * r2 + o2 * tr_) * z4
            # ---- PoseEstimator.predict_values with OdometryNoise.covariance_values
            r1, tr_, r2 = abs(rot1), abs(trans), abs(rot2)
            v_r1 = b1 * r1 + b2 * tr_
            v_tr = b3 * tr_ + b4 * (r1 + r2)
            v_r2 = b1 * r2 + b2 * tr_
            if model_slip:
                vl, vr = slip_k * abs(dl), slip_k * abs(dr)
                c_rr = bb * (vl + vr)
                c_rt = hb * (vr - vl)
                m11, m12, m13 = v_r1 + c_rr, c_rt, c_rr
                m22, m23, m33 = v_tr + 0.25 * (vl + vr), c_rt, v_r2 + c_rr
            else:
                m11, m12, m13, m22, m23, m33 = v_r1, 0.0, 0.0, v_tr, 0.0, v_r2
            heading = mth + rot1
            c, s = cos(heading), sin(heading)
            ga, gb = -trans * s, trans * c
            q13 = p13 + ga * p33
            q23 = p23 + gb * p33
            n11 = p11 + ga * p13 + ga * q13
            n12 = p12 + ga * p23 + gb * q13
            n22 = p22 + gb * p23 + gb * q23
            w1a, w1b = m11 * ga + m12 * c, m12 * ga + m22 * c
            w2a, w2b = m11 * gb + m12 * s, m12 * gb + m22 * s
            w3a, w3b, w3c = m11 + m13, m12 + m23, m13 + m33
            p11 = n11 + (ga * w1a + c * w1b)
            p12 = n12 + (ga * w2a + c * w2b)
            p13 = q13 + (ga * w3a + c * w3b)
            p22 = n22 + (gb * w2a + s * w2b)
            p23 = q23 + (gb * w3a + s * w3b)
            p33 = p33 + (w3a + w3c)
            mth = (heading + rot2 + _PI) % _TWO_PI - _PI
            mx, my, mth = mx + trans * c, my + trans * s, (mth + _PI) % _TWO_PI - _PI
            # ---- PoseEstimator.maybe_fix (filterpy's update), only when one is due
            if fix_rate > 0.0 and t_world * fix_rate + 1e-9 >= next_fix:
                est.set_filter_values((mx, my, mth), (p11, p12, p13, p22, p23, p33))
                est.maybe_fix((x, y, th), t_world)
                (mx, my, mth), (p11, p12, p13, p22, p23, p33) = est.filter_values()
                next_fix = est.next_fix
            if publish:
                est_now[i] = (mx, my, mth)
            # ---- statistics (drive)
            positions += (x, y)
            loc_last = hypot(x - mx, y - my)
            loc_sum += loc_last
            ticks += 1
            if timeout:
                status = "timeout"
                v = omega = 0.0
            else:
                # ---- PurePursuit.update_values(mx, my, mth, t)
                if mx * 0.0 + my * 0.0 + mth * 0.0 != 0.0:  # inf or nan somewhere
                    raise ValueError(
                        f"pose_est must be three finite numbers, got {(mx, my, mth)!r}"
                    )
                newly: list[int] | None = None
                while passed <= last_wp:
                    # PurePursuit._project(mx, my, arc[next_sharp[passed]])
                    lo = progress
                    cap = lo + window
                    s_max = arc[next_sharp[passed]]
                    s_max = cap if cap < s_max else s_max
                    j0 = bisect_right(arc, lo) - 1
                    j0 = 0 if j0 < 0 else j0
                    j1 = bisect_left(arc, s_max)
                    j1 = narc - 1 if narc - 1 < j1 else j1
                    stop = j0 + 1 if j0 + 1 > j1 else j1
                    stop = nsegs if nsegs < stop else stop
                    best_s, best_d = lo, inf
                    for j in range(j0, stop):
                        ax, ay, sx, sy, length, len2, s0 = segs[j]
                        if length <= 0:
                            continue
                        u = ((mx - ax) * sx + (my - ay) * sy) / len2
                        u = 0.0 if u < 0.0 else u
                        u = 1.0 if u > 1.0 else u
                        sp = s0 + u * length
                        sp = lo if lo > sp else sp
                        sp = s_max if s_max < sp else sp
                        frac = (sp - s0) / length
                        frac = 0.0 if frac < 0.0 else frac
                        frac = 1.0 if frac > 1.0 else frac
                        dist = hypot(ax + frac * sx - mx, ay + frac * sy - my)
                        if dist < best_d:
                            best_s, best_d = sp, dist
                    if best_s > progress:
                        progress = best_s
                    wx, wy = pts[passed]
                    dist = hypot(wx - mx, wy - my)
                    tol = arrival_tol if passed == last_wp else wp_tol
                    if not (dist <= tol or (not sharp[passed] and progress >= arc[passed])):
                        break
                    if newly is None:
                        newly = [passed]
                    else:
                        newly.append(passed)
                    passed += 1
                    turning = False
                v = omega = 0.0
                if passed > last_wp:
                    status = "arrived"
                else:
                    wx, wy = pts[passed]
                    dist_next = hypot(wx - mx, wy - my)
                    if (
                        ref_time is None
                        or passed > ref_passed
                        or progress >= ref_progress + stuck_distance
                        or dist_next <= ref_dist - stuck_distance
                    ):
                        ref_time = t
                        ref_progress = progress
                        ref_dist = dist_next
                        ref_passed = passed
                        ref_closest = dist_next
                    else:
                        if dist_next < ref_closest:
                            ref_closest = dist_next
                        if t - ref_time >= stuck_time:
                            if ref_closest > stuck_reach:
                                status = "stuck"
                            else:  # hovering at the waypoint: count it as passed, go on
                                if newly is None:
                                    newly = [passed]
                                else:
                                    newly.append(passed)
                                passed += 1
                                turning = False
                                if passed > last_wp:
                                    status = "arrived"
                                ref_time = None  # the clock restarts at the next tick
                if status == "driving":
                    limit_idx = next_sharp[passed]
                    ahead, limit_s = progress + lookahead, arc[limit_idx]
                    sg = limit_s if limit_s < ahead else ahead
                    # PurePursuit._point_at(sg)
                    if npts == 1:
                        gx_w, gy_w = pts[0]
                    else:
                        sg = 0.0 if sg < 0.0 else sg
                        sg = arc_end if arc_end < sg else sg
                        j = bisect_right(arc, sg) - 1
                        j = 0 if j < 0 else j
                        j = npts - 2 if npts - 2 < j else j
                        ax, ay, sx, sy, length, _, s0 = segs[j]
                        if length <= 0:
                            frac = 0.0
                        else:
                            frac = (sg - s0) / length
                            frac = 0.0 if frac < 0.0 else frac
                            frac = 1.0 if frac > 1.0 else frac
                        gx_w, gy_w = ax + frac * sx, ay + frac * sy
                    if hypot(gx_w - mx, gy_w - my) < 1e-9:
                        gx_w, gy_w = pts[limit_idx]
                    c, s = cos(mth), sin(mth)
                    dx, dy = gx_w - mx, gy_w - my
                    gx, gy = c * dx + s * dy, -s * dx + c * dy
                    alpha = atan2(gy, gx)
                    if abs(alpha) > turn_in_place:
                        turning = True
                    elif abs(alpha) < align:
                        turning = False
                    if turning:
                        omega = turn_gain * alpha
                        omega = omega if omega < rate else rate
                        omega = omega if omega > -rate else -rate
                    else:
                        kappa = 2.0 * gy / (gx * gx + gy * gy)
                        lx, ly = pts[limit_idx]
                        ramp = hypot(lx - mx, ly - my) / slow_distance
                        v = max_speed * (ramp if ramp < 1.0 else 1.0)
                        v = v if v > min_speed else min_speed
                        if abs(kappa) * v > rate:
                            v = rate / abs(kappa)
                        omega = kappa * v
                # ---- drive: waypoints passed
                if newly is not None:
                    tr.passed += newly
                    if on_waypoint is not None:
                        for wp in newly:
                            on_waypoint(i, wp, np.array((x, y, th)), np.array((mx, my, mth)), t)
            # ---- KinematicRobot.command(v, omega) (command(0, 0) when finished)
            if status != "driving":
                v = omega = 0.0
                tr.status, tr.end_time = status, t
                est_now[i] = (mx, my, mth)  # final: it does not change any more
            half = 0.5 * omega * TRACK_WIDTH
            left = (v - half) / WHEEL_RADIUS
            right = (v + half) / WHEEL_RADIUS
            al, ar = abs(left), abs(right)
            peak = ar if ar > al else al
            if peak > lim:
                factor = lim / peak
                left *= factor
                right *= factor
            left = -lim if -lim > left else left
            cmd_l = lim if lim < left else left
            right = -lim if -lim > right else right
            cmd_r = lim if lim < right else right
            # ---- drive: record
            if record or status != "driving":
                times.append(t)
                true_rec += (x, y, th)
                est_rec += (mx, my, mth)
            msg = yield status == "driving"
    finally:
        robot.set_kinematic_state(
            x, y, th, ang_l, ang_r, (last_l, last_r) if has_read else None, cmd_l, cmd_r
        )
        est.set_filter_values((mx, my, mth), (p11, p12, p13, p22, p23, p33))
        normals.sync(k)
        tr.loc_sum, tr.loc_last, tr.ticks = loc_sum, loc_last, ticks
