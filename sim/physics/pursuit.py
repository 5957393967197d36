"""Pure-pursuit path following (Coulter 1992, CMU-RI-TR-92-01).

:class:`PurePursuit` steers along the arc through a goal point one look-ahead distance further
along the path, curvature ``2 y / L^2`` with (x, y) the goal point in the robot frame and L its
distance. It drives on the pose ESTIMATE, stops and turns at sharp corners, slows before them
and at the end, reports each waypoint as it is passed and declares itself stuck when it makes no
progress for a while. The team driver that runs one per robot is
:func:`rmipp.sim.physics.control.drive`.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rmipp.sim.physics.robot import wrap_angle

__all__ = [
    "PROJECTION_WINDOW",
    "ControllerParams",
    "PurePursuit",
    "PursuitParams",
    "Status",
    "polyline_distance",
]


Status = Literal["idle", "driving", "arrived", "stuck"]


def polyline_distance(points: ArrayLike, path: ArrayLike) -> NDArray[np.float64]:
    """Distance from each point (k, 2) to the polyline ``path`` (m, 2) (cross-track error)."""
    pts = np.atleast_2d(np.asarray(points, dtype=float))
    poly = np.asarray(path, dtype=float)
    if len(poly) == 1:
        return np.hypot(*(pts - poly[0]).T)
    # (k, m - 1) arrays, one component at a time
    ax, ay = poly[:-1, 0], poly[:-1, 1]
    dx, dy = poly[1:, 0] - ax, poly[1:, 1] - ay
    len2 = dx * dx + dy * dy
    px, py = pts[:, :1], pts[:, 1:2]
    with np.errstate(invalid="ignore", divide="ignore"):
        t = np.where(len2 > 0, ((px - ax) * dx + (py - ay) * dy) / len2, 0.0)
    np.clip(t, 0.0, 1.0, out=t)
    return np.min(np.hypot(ax + t * dx - px, ay + t * dy - py), axis=1)


@dataclass(frozen=True)
class PursuitParams:
    """Parameters of :class:`PurePursuit` (metres, seconds, radians).

    Parameters
    ----------
    lookahead : float
        Look-ahead distance L along the path.
    max_speed : float
        Cruise speed.
    max_turn_rate : float
        Turn rate limit; the speed is reduced so that ``|v kappa| <= max_turn_rate``.
    min_speed : float
        Lowest speed while slowing down before a corner or the end.
    slow_distance : float
        The speed ramps linearly from ``max_speed`` to ``min_speed`` over this distance
        before a sharp corner and the final point.
    arrival_tolerance : float
        Arrived when the estimate is this close to the final point.
    waypoint_tolerance : float
        A waypoint is passed when the estimate comes this close, or (gentle corners only)
        when the projection of the estimate on the path has gone beyond it.
    corner_angle : float
        Vertices where the path turns by more than this are sharp: the robot must come
        within ``waypoint_tolerance`` of them (it stops and turns in place there).
    turn_in_place_angle : float
        When the goal point is more than this off the heading, turn on the spot until it is
        within ``align_angle``.
    align_angle : float
        See ``turn_in_place_angle``.
    turn_gain : float
        Proportional gain (1/s) of the turn-in-place rate.
    stuck_time : float
        Stuck when neither the progress along the path nor the distance to the next
        waypoint improved by ``stuck_distance`` for this long.
    stuck_distance : float
        See ``stuck_time``.
    stuck_reach : float
        A robot that would be stuck but came within this distance of its next waypoint (by its
        estimate) since it last made progress counts that waypoint as passed, takes its reading
        where it is and drives on. It keeps a robot from hovering forever at a waypoint whose
        tolerance is below the localisation error, where each position fix moves the estimate
        before the robot can close in (docs/reproduction/physics/README.md). Well inside half a
        cell, so the reading stays in the planned cell.
    dt : float
        Controller period used as the clock when ``update`` is called without ``t``.
    """

    lookahead: float = 0.4
    max_speed: float = 0.5
    max_turn_rate: float = 1.5
    min_speed: float = 0.05
    slow_distance: float = 0.5
    arrival_tolerance: float = 0.05
    waypoint_tolerance: float = 0.1
    corner_angle: float = math.radians(60.0)
    turn_in_place_angle: float = math.radians(60.0)
    align_angle: float = math.radians(5.0)
    turn_gain: float = 3.0
    stuck_time: float = 5.0
    stuck_distance: float = 0.05
    stuck_reach: float = 0.3
    dt: float = 0.05

    def __post_init__(self) -> None:
        for name in self.__dataclass_fields__:
            value = float(getattr(self, name))
            if not math.isfinite(value) or value <= 0.0:
                raise ValueError(f"PursuitParams.{name} must be a finite number > 0, got {value!r}")
            object.__setattr__(self, name, value)
        if self.min_speed > self.max_speed:
            raise ValueError(
                f"PursuitParams.min_speed ({self.min_speed}) must not exceed max_speed "
                f"({self.max_speed})"
            )
        if self.align_angle >= self.turn_in_place_angle:
            raise ValueError(
                f"PursuitParams.align_angle ({self.align_angle}) must be below "
                f"turn_in_place_angle ({self.turn_in_place_angle})"
            )


#: How far past its progress (in look-ahead distances, at least 0.5 m each) the follower
#: searches for the closest point of the path.
PROJECTION_WINDOW = 4.0

#: Alias of :class:`PursuitParams`.
ControllerParams = PursuitParams


class PurePursuit:
    """Pure-pursuit follower of a waypoint polyline (Coulter 1992).

    Use ``reset(path)``, then call ``update(pose_estimate)`` at the control rate; it returns
    ``(v, omega)``. ``status`` is "driving", "arrived" or "stuck"; ``newly_passed`` lists the
    waypoint indices passed during the last update (in order), ``passed`` the count so far.
    """

    def __init__(self, params: PursuitParams | None = None) -> None:
        self.params = params or PursuitParams()
        if not isinstance(self.params, PursuitParams):
            raise ValueError(f"params must be PursuitParams, got {params!r}")
        self.status: Status = "idle"
        self.newly_passed: list[int] = []
        self.passed = 0
        self._path = np.zeros((0, 2))

    @property
    def path(self) -> NDArray[np.float64]:
        return self._path.copy()

    @property
    def progress(self) -> float:
        """Arc length (m) of the projection of the estimate on the path (monotone)."""
        return self._progress

    def reset(self, path: ArrayLike) -> None:
        """Start following ``path`` (k, 2), k >= 1; waypoint 0 is usually the start."""
        poly = np.asarray(path, dtype=float)
        if poly.ndim != 2 or poly.shape[1] != 2 or len(poly) == 0:
            raise ValueError(f"path must have shape (k, 2) with k >= 1, got {poly.shape}")
        if not np.all(np.isfinite(poly)):
            raise ValueError("path must be finite")
        self._path = poly.copy()
        seg = np.diff(poly, axis=0)
        self._seg_len = np.hypot(*seg.T) if len(seg) else np.zeros(0)
        self._arc = np.concatenate([[0.0], np.cumsum(self._seg_len)])
        # sharp vertices: the path turns by more than corner_angle (the last one always)
        sharp = np.zeros(len(poly), dtype=bool)
        sharp[-1] = True
        heading = np.arctan2(seg[:, 1], seg[:, 0]) if len(seg) else np.zeros(0)
        moving = self._seg_len > 1e-12
        for i in range(1, len(poly) - 1):
            if moving[i - 1] and moving[i]:
                turn = abs(wrap_angle(heading[i] - heading[i - 1]))
                sharp[i] = turn > self.params.corner_angle
        self._sharp = sharp
        # plain-float copies for the per-tick code; next_sharp[i]: first sharp vertex >= i
        self._pts = [(float(x), float(y)) for x, y in poly]
        self._arc_list = [float(a) for a in self._arc]
        self._len_list = [float(a) for a in self._seg_len]
        self._sharp_list = [bool(b) for b in sharp]
        # per segment: start point, direction, length, squared length, start arc length
        self._segs = [
            (ax, ay, bx - ax, by - ay, length, length * length, s0)
            for (ax, ay), (bx, by), length, s0 in zip(
                self._pts[:-1], self._pts[1:], self._len_list, self._arc_list, strict=False
            )
        ]
        self._window = PROJECTION_WINDOW * max(self.params.lookahead, 0.5)
        nxt_sharp = [len(poly) - 1] * len(poly)
        upcoming = len(poly) - 1
        for i in range(len(poly) - 1, -1, -1):
            if sharp[i]:
                upcoming = i
            nxt_sharp[i] = upcoming
        self._next = nxt_sharp
        self._progress = 0.0
        self.passed = 0
        self.newly_passed = []
        self.status = "driving"
        self._turning = False
        self._clock = 0.0
        self._ref_time: float | None = None
        self._ref_progress = 0.0
        self._ref_dist = math.inf
        self._ref_passed = 0
        self._ref_closest = math.inf

    def tables(self) -> dict[str, object]:
        """The plain-float path tables of the last :meth:`reset` (read-only; for the fused
        kinematic driver, :mod:`rmipp.sim.physics.team_drive`, which runs this controller's
        :meth:`update_values` inline): ``pts`` vertices, ``arc`` arc length at each vertex,
        ``sharp`` sharp-vertex flags, ``next_sharp`` first sharp vertex at or after each
        vertex, ``segs`` per segment ``(ax, ay, dx, dy, length, length^2, start arc)``,
        ``window`` the projection window (m)."""
        if self.status == "idle":
            raise ValueError("call reset(path) before tables()")
        return {
            "pts": self._pts,
            "arc": self._arc_list,
            "sharp": self._sharp_list,
            "next_sharp": self._next,
            "segs": self._segs,
            "window": self._window,
        }

    # ------------------------------------------------------------------ helpers
    def _pass_waypoint(self) -> int:
        """Count the next waypoint as passed (it is reported in ``newly_passed``); the new
        index of the next waypoint."""
        self.newly_passed.append(self.passed)
        self.passed += 1
        self._turning = False
        return self.passed

    # (plain floats: this runs for every robot at every control tick; ``b if b < a else a``
    # is min(a, b) and ``b if b > a else a`` is max(a, b), without the call overhead)
    def _point_at(self, s: float) -> tuple[float, float]:
        pts, arc = self._pts, self._arc_list
        if len(pts) == 1:
            return pts[0]
        s = 0.0 if s < 0.0 else s
        s = arc[-1] if arc[-1] < s else s
        j = bisect.bisect_right(arc, s) - 1
        j = 0 if j < 0 else j
        j = len(pts) - 2 if len(pts) - 2 < j else j
        ax, ay, dx, dy, length, _, s0 = self._segs[j]
        if length <= 0:
            frac = 0.0
        else:
            frac = (s - s0) / length
            frac = 0.0 if frac < 0.0 else frac
            frac = 1.0 if frac > 1.0 else frac
        return ax + frac * dx, ay + frac * dy

    def _project(self, px: float, py: float, s_max: float) -> float:
        """Arc length of the closest path point within [progress, s_max].

        The search is limited to a window of :data:`PROJECTION_WINDOW` look-ahead distances
        past the current progress: the robot moves a few centimetres per tick, and a long
        straight path would otherwise cost a scan of every remaining segment at every tick.
        """
        lo = self._progress
        cap = lo + self._window
        s_max = cap if cap < s_max else s_max
        arc, segs = self._arc_list, self._segs
        j0 = bisect.bisect_right(arc, lo) - 1
        j0 = 0 if j0 < 0 else j0
        j1 = bisect.bisect_left(arc, s_max)
        j1 = len(arc) - 1 if len(arc) - 1 < j1 else j1
        stop = j0 + 1 if j0 + 1 > j1 else j1
        stop = len(segs) if len(segs) < stop else stop
        best_s, best_d = lo, math.inf
        hypot = math.hypot
        for j in range(j0, stop):
            ax, ay, dx, dy, length, len2, s0 = segs[j]
            if length <= 0:
                continue
            t = ((px - ax) * dx + (py - ay) * dy) / len2
            t = 0.0 if t < 0.0 else t
            t = 1.0 if t > 1.0 else t
            s = s0 + t * length
            s = lo if lo > s else s
            s = s_max if s_max < s else s
            frac = (s - s0) / length  # s clipped into this segment
            frac = 0.0 if frac < 0.0 else frac
            frac = 1.0 if frac > 1.0 else frac
            dist = hypot(ax + frac * dx - px, ay + frac * dy - py)
            if dist < best_d:
                best_s, best_d = s, dist
        return best_s

    # ------------------------------------------------------------------ control
    def update(self, pose_est: ArrayLike, t: float | None = None) -> tuple[float, float]:
        """Command (v, omega) for the estimated pose ``(x, y, theta)`` at time ``t`` (s)."""
        if self.status == "idle":
            raise ValueError("call reset(path) before update()")
        if self.status != "driving":
            self.newly_passed = []
            return 0.0, 0.0
        px, py, th = (float(c) for c in np.asarray(pose_est, dtype=float).reshape(3))
        return self.update_values(px, py, th, t)

    def update_values(
        self, px: float, py: float, th: float, t: float | None = None
    ) -> tuple[float, float]:
        """:meth:`update` for a pose given as three floats (what the driver calls)."""
        if self.status == "idle":
            raise ValueError("call reset(path) before update()")
        self.newly_passed = []
        if self.status != "driving":
            return 0.0, 0.0
        if not (math.isfinite(px) and math.isfinite(py) and math.isfinite(th)):
            raise ValueError(f"pose_est must be three finite numbers, got {(px, py, th)!r}")
        prm = self.params
        if t is None:
            t = self._clock
            self._clock += prm.dt
        pts, arc, sharp, next_sharp = self._pts, self._arc_list, self._sharp_list, self._next
        last = len(pts) - 1
        hypot = math.hypot

        # waypoints passed, in order; progress cannot go beyond the next unpassed sharp vertex
        passed = self.passed
        while passed <= last:
            proj = self._project(px, py, arc[next_sharp[passed]])
            if proj > self._progress:
                self._progress = proj
            wx, wy = pts[passed]
            dist = hypot(wx - px, wy - py)
            tol = prm.arrival_tolerance if passed == last else prm.waypoint_tolerance
            if not (dist <= tol or (not sharp[passed] and self._progress >= arc[passed])):
                break
            passed = self._pass_waypoint()
        if passed > last:
            self.status = "arrived"
            return 0.0, 0.0
        progress = self._progress

        # stuck detection: progress, distance to the next waypoint, or a new pass
        wx, wy = pts[passed]
        dist_next = hypot(wx - px, wy - py)
        if (
            self._ref_time is None
            or passed > self._ref_passed
            or progress >= self._ref_progress + prm.stuck_distance
            or dist_next <= self._ref_dist - prm.stuck_distance
        ):
            self._ref_time = t
            self._ref_progress = progress
            self._ref_dist = dist_next
            self._ref_passed = passed
            self._ref_closest = dist_next
        else:
            if dist_next < self._ref_closest:
                self._ref_closest = dist_next
            if t - self._ref_time >= prm.stuck_time:
                if self._ref_closest > prm.stuck_reach:
                    self.status = "stuck"
                    return 0.0, 0.0
                # hovering at the waypoint: count it as passed and go on
                passed = self._pass_waypoint()
                if passed > last:
                    self.status = "arrived"
                    return 0.0, 0.0
                self._ref_time = None  # the clock restarts at the next update

        # goal point one look-ahead further along, not beyond the next sharp vertex
        limit_idx = next_sharp[passed]
        ahead, limit_s = progress + prm.lookahead, arc[limit_idx]
        gx_w, gy_w = self._point_at(limit_s if limit_s < ahead else ahead)
        if hypot(gx_w - px, gy_w - py) < 1e-9:
            gx_w, gy_w = pts[limit_idx]
        c, s = math.cos(th), math.sin(th)
        dx, dy = gx_w - px, gy_w - py
        gx, gy = c * dx + s * dy, -s * dx + c * dy
        alpha = math.atan2(gy, gx)
        if abs(alpha) > prm.turn_in_place_angle:
            self._turning = True
        elif abs(alpha) < prm.align_angle:
            self._turning = False
        rate = prm.max_turn_rate
        if self._turning:
            omega = prm.turn_gain * alpha  # clipped to +-max_turn_rate
            omega = omega if omega < rate else rate
            omega = omega if omega > -rate else -rate
            return 0.0, omega
        kappa = 2.0 * gy / (gx * gx + gy * gy)  # Coulter 1992: curvature of the pursuit arc
        lx, ly = pts[limit_idx]
        ramp = hypot(lx - px, ly - py) / prm.slow_distance
        v = prm.max_speed * (ramp if ramp < 1.0 else 1.0)
        v = v if v > prm.min_speed else prm.min_speed
        if abs(kappa) * v > rate:
            v = rate / abs(kappa)
        return v, kappa * v
