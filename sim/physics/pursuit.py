"""Pure-pursuit path following (Coulter 1992, CMU-RI-TR-92-01).

:class:`PurePursuit` steers along the arc through a goal point one look-ahead distance further
along the path, curvature ``2 y / L^2`` with (x, y) the goal point in the robot frame and L its
distance. It drives on the pose ESTIMATE, stops and turns at sharp corners, slows before them
and at the end, reports each waypoint as it is passed and declares itself stuck when it makes no
progress for a while. The equations are the compiled kernel's
(:func:`rmipp.sim.physics.kernel.pursue`); :class:`PurePursuit` runs them for one robot, the
team driver (:func:`rmipp.sim.physics.control.drive`) for every robot of a team at once.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rmipp.sim.physics import kernel as K
from rmipp.sim.physics.chassis import BODY_RADIUS
from rmipp.sim.physics.geometry import wrap_angle

__all__ = [
    "PROJECTION_WINDOW",
    "ControllerParams",
    "PurePursuit",
    "PursuitParams",
    "Status",
    "orca_radius",
    "parameter_array",
    "path_tables",
    "polyline_distance",
    "replanned_tables",
    "restart_after_replan",
]


Status = Literal["idle", "driving", "arrived", "stuck", "parked"]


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
    acceptance_sigmas : float
        A waypoint is also accepted when the estimate is within this many standard deviations
        of the position estimate (its worst axis) of it, at most ``acceptance_cap``
        (:func:`rmipp.sim.physics.kernel.acceptance_radius`); 0 keeps the fixed tolerances.
        The default 2 is the radius of the 2-sigma disc of the worst axis (at least 86 % of
        the estimate's probability for a 2D Gaussian).
    acceptance_cap : float
        The largest acceptance radius: the estimate stays inside the waypoint's cell (the
        mission sets 0.45 cell widths: within the cell's inscribed disc).
    max_recoveries : int
        Recoveries (stop for a fix, back off, replan from the estimate) a robot attempts for
        one waypoint when it makes no progress; after them it gives the waypoint up and
        records it (the last waypoint: stuck). 0: no recovery, stuck at once (the controller
        before recoveries).
    back_distance, back_speed : float
        The recovery's straight reverse: this far (m) at this speed (m/s).
    park_reach : float
        A robot that gives its last waypoint up after its recoveries parks (status "parked",
        the waypoint recorded as skipped) when its estimate is within this distance (m) of it,
        else it is stuck (the mission sets 1.5 cell widths: in a neighbouring cell).
    avoidance : bool
        Reciprocal collision avoidance (ORCA, :func:`rmipp.sim.physics.kernel.orca_half_plane`)
        among the robots of the world, on the effective centre ``orca_offset`` ahead of the
        axle; default on.
    orca_horizon : float
        ORCA's time horizon tau (s): velocities that keep every pair apart for this long.
    orca_offset : float
        Distance (m) of the effective centre ahead of the axle; ``omega = u_perp / offset``.
    orca_margin : float
        Clearance (m) added to the robot's disc: ORCA's radius is the chassis' circumscribed
        radius (:data:`~rmipp.sim.physics.chassis.BODY_RADIUS`) plus ``orca_offset`` plus this.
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
    acceptance_sigmas: float = 2.0
    acceptance_cap: float = 0.45
    max_recoveries: int = 3
    back_distance: float = 0.3
    back_speed: float = 0.15
    park_reach: float = 1.5
    avoidance: bool = True
    orca_horizon: float = 2.0
    orca_offset: float = 0.05
    orca_margin: float = 0.02

    def __post_init__(self) -> None:
        for name in self.__dataclass_fields__:
            value = getattr(self, name)
            if name == "avoidance":
                if not isinstance(value, bool):
                    raise ValueError(f"PursuitParams.avoidance must be a boolean, got {value!r}")
                continue
            if name == "max_recoveries":
                if isinstance(value, bool) or int(value) != value or value < 0:
                    raise ValueError(
                        f"PursuitParams.max_recoveries must be an integer >= 0, got {value!r}"
                    )
                object.__setattr__(self, name, int(value))
                continue
            value = float(value)
            low_ok = name == "acceptance_sigmas" and value == 0.0
            if not math.isfinite(value) or (value <= 0.0 and not low_ok):
                at_least = ">= 0" if name == "acceptance_sigmas" else "> 0"
                raise ValueError(
                    f"PursuitParams.{name} must be a finite number {at_least}, got {value!r}"
                )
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


def parameter_array(params: PursuitParams) -> NDArray[np.float64]:
    """``params`` as the kernel's parameter vector (:data:`rmipp.sim.physics.kernel.NPRM`
    entries, with the projection window of :data:`PROJECTION_WINDOW` look-ahead distances,
    at least 0.5 m each)."""
    prm = np.empty(K.NPRM)
    prm[K.LOOKAHEAD], prm[K.MAX_SPEED] = params.lookahead, params.max_speed
    prm[K.RATE], prm[K.MIN_SPEED] = params.max_turn_rate, params.min_speed
    prm[K.SLOW], prm[K.ARRIVE_TOL] = params.slow_distance, params.arrival_tolerance
    prm[K.WP_TOL], prm[K.TURN_ANGLE] = params.waypoint_tolerance, params.turn_in_place_angle
    prm[K.ALIGN], prm[K.TURN_GAIN] = params.align_angle, params.turn_gain
    prm[K.STUCK_TIME], prm[K.STUCK_DIST] = params.stuck_time, params.stuck_distance
    prm[K.STUCK_REACH] = params.stuck_reach
    prm[K.WINDOW] = PROJECTION_WINDOW * max(params.lookahead, 0.5)
    prm[K.ACC_K], prm[K.ACC_CAP] = params.acceptance_sigmas, params.acceptance_cap
    prm[K.MAX_RECOV] = params.max_recoveries
    prm[K.BACK_DIST], prm[K.BACK_SPEED] = params.back_distance, params.back_speed
    prm[K.ORCA_ON] = params.avoidance
    prm[K.ORCA_R] = orca_radius(params)
    prm[K.ORCA_TAU], prm[K.ORCA_D] = params.orca_horizon, params.orca_offset
    # neighbours that could reach each other within the horizon at twice the top speed
    prm[K.ORCA_RANGE] = 2.0 * prm[K.ORCA_R] + params.orca_horizon * 2.0 * params.max_speed
    prm[K.BODY_R] = BODY_RADIUS
    prm[K.PARK_REACH] = params.park_reach
    return prm


def orca_radius(params: PursuitParams) -> float:
    """ORCA's radius of one robot's disc about its effective centre (m)."""
    return BODY_RADIUS + params.orca_offset + params.orca_margin


def path_tables(
    path: ArrayLike, corner_angle: float, waypoints: ArrayLike | None = None
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """The kernel's tables of a waypoint polyline (k, 2), k >= 1.

    ``PF`` (k, :data:`~rmipp.sim.physics.kernel.NPF`): per vertex its point, the arc length
    there, whether it is sharp (the path turns by more than ``corner_angle``; the last vertex
    always), the segment that starts there (direction, length, squared length; zeros at
    the last vertex) and its index in the planned path (``waypoints``, default 0..k-1; -1
    marks a vertex a recovery inserted). ``PI`` (k,): the first sharp vertex at or after
    each vertex.
    """
    poly = np.asarray(path, dtype=float)
    if poly.ndim != 2 or poly.shape[1] != 2 or len(poly) == 0:
        raise ValueError(f"path must have shape (k, 2) with k >= 1, got {poly.shape}")
    if not np.all(np.isfinite(poly)):
        raise ValueError("path must be finite")
    k = len(poly)
    seg = np.diff(poly, axis=0)
    seg_len = np.hypot(*seg.T) if len(seg) else np.zeros(0)
    sharp = np.zeros(k, dtype=bool)
    sharp[-1] = True
    heading = np.arctan2(seg[:, 1], seg[:, 0]) if len(seg) else np.zeros(0)
    moving = seg_len > 1e-12
    for i in range(1, k - 1):
        if moving[i - 1] and moving[i]:
            sharp[i] = abs(wrap_angle(heading[i] - heading[i - 1])) > corner_angle
    PF = np.zeros((k, K.NPF))
    PF[:, K.PX], PF[:, K.PY] = poly[:, 0], poly[:, 1]
    PF[:, K.ARC] = np.concatenate([[0.0], np.cumsum(seg_len)])
    PF[:, K.SHARP] = sharp
    PF[:-1, K.DX], PF[:-1, K.DY] = seg[:, 0], seg[:, 1]
    PF[:-1, K.LEN], PF[:-1, K.LEN2] = seg_len, seg_len * seg_len
    PF[:, K.WPK] = np.arange(k) if waypoints is None else waypoints
    PI = np.empty(k, dtype=np.int64)
    upcoming = k - 1
    for i in range(k - 1, -1, -1):
        if sharp[i]:
            upcoming = i
        PI[i] = upcoming
    return PF, PI


def restart_after_replan(F: NDArray[np.float64], N: NDArray[np.int64], i: int,
                         npts: int) -> None:
    """Robot i's pursuit state at the start of its replanned path of ``npts`` vertices:
    vertex 0 (its estimate) passed, no progress, the stuck clock and the recovery reset (its
    counter for the waypoint kept)."""
    N[i, K.NPTS], N[i, K.PASSED], N[i, K.TURNING], N[i, K.REF_PASSED] = npts, 1, 0, 0
    N[i, K.RMODE] = K.NO_RECOVERY
    F[i, K.PROG] = 0.0
    F[i, [K.REF_T, K.REF_DIST, K.REF_CLOSE]] = (math.nan, math.inf, math.inf)


def replanned_tables(
    PF: NDArray[np.float64],
    off: int,
    npts: int,
    passed: int,
    start: ArrayLike,
    via: ArrayLike,
    corner_angle: float,
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """The tables of a path after a recovery's replan: from ``start`` (the estimate), through
    the points ``via`` (m, 2) (a detour, e.g. over the grid's motion graph), to the first
    unpassed vertex ``passed`` of the robot's path (rows ``off .. off + npts`` of ``PF``) and
    on along the rest of it. The start and the detour are marked as inserted (planned index
    -1): passing them logs nothing; the rest keeps its planned indices."""
    rest = PF[off + passed : off + npts]
    via = np.asarray(via, dtype=float).reshape(-1, 2)
    pts = np.vstack([np.asarray(start, dtype=float).reshape(1, 2), via, rest[:, [K.PX, K.PY]]])
    wps = np.concatenate([np.full(1 + len(via), -1.0), rest[:, K.WPK]])
    return path_tables(pts, corner_angle, wps)


_STATUS: tuple[Status, ...] = ("driving", "arrived", "stuck", "driving", "driving", "parked")


class PurePursuit:
    """Pure-pursuit follower of a waypoint polyline (Coulter 1992), for one robot.

    Use ``reset(path)``, then call ``update(pose_estimate)`` at the control rate; it returns
    ``(v, omega)``. ``status`` is "driving", "arrived" or "stuck"; ``newly_passed`` lists the
    waypoint indices passed during the last update (in order), ``passed`` the count so far.
    The state is one row of the team kernel's arrays and :meth:`update_values` is
    :func:`rmipp.sim.physics.kernel.pursue` on it: the team driver's code at n = 1.
    """

    def __init__(self, params: PursuitParams | None = None, *, fix_rate: float = 0.0) -> None:
        self.params = params or PursuitParams()
        if not isinstance(self.params, PursuitParams):
            raise ValueError(f"params must be PursuitParams, got {params!r}")
        if not (math.isfinite(fix_rate) and fix_rate >= 0.0):
            raise ValueError(f"fix_rate must be a finite number >= 0 (Hz), got {fix_rate!r}")
        self.newly_passed: list[int] = []
        self.newly_skipped: list[int] = []
        self._path = np.zeros((0, 2))
        self._prm = parameter_array(self.params)
        self._F = np.zeros((1, K.NF))
        self._N = np.zeros((1, K.NN), dtype=np.int64)
        self._C = np.zeros((1, K.NC))
        self._C[0, K.FIX_RATE] = fix_rate
        self._idle = True

    @property
    def status(self) -> Status:
        """"idle" before :meth:`reset`, then "driving", "arrived" or "stuck"."""
        return "idle" if self._idle else _STATUS[int(self._N[0, K.STATUS])]

    @property
    def passed(self) -> int:
        """Waypoints passed so far."""
        return int(self._N[0, K.PASSED])

    @property
    def recoveries(self) -> int:
        """Recoveries started so far."""
        return int(self._N[0, K.RTOTAL])

    @property
    def path(self) -> NDArray[np.float64]:
        """The planned path (a recovery's replan does not change it)."""
        return self._path.copy()

    @property
    def progress(self) -> float:
        """Arc length (m) of the projection of the estimate on the path (monotone)."""
        return float(self._F[0, K.PROG])

    def reset(self, path: ArrayLike) -> None:
        """Start following ``path`` (k, 2), k >= 1; waypoint 0 is usually the start."""
        self._PF, self._PI = path_tables(path, self.params.corner_angle)
        self._path = self._PF[:, : K.PY + 1].copy()
        self._F[:] = 0.0
        self._F[0, [K.REF_T, K.REF_DIST, K.REF_CLOSE]] = (math.nan, math.inf, math.inf)
        self._N[:] = 0
        self._N[0, K.NPTS] = len(self._PF)
        self._events_i = np.zeros((len(self._PF) + 1, 4), dtype=np.int64)
        self._events_f = np.zeros((len(self._PF) + 1, 7))
        self.newly_passed, self.newly_skipped = [], []
        self._clock = 0.0
        self._idle = False

    # ------------------------------------------------------------------ control
    def update(
        self, pose_est: ArrayLike, t: float | None = None, covariance: ArrayLike | None = None
    ) -> tuple[float, float]:
        """Command (v, omega) for the estimated pose ``(x, y, theta)`` at time ``t`` (s);
        ``covariance`` (3, 3) of the estimate, if given, sets the acceptance radius."""
        if self._idle:
            raise ValueError("call reset(path) before update()")
        if self.status != "driving":
            self.newly_passed, self.newly_skipped = [], []
            return 0.0, 0.0
        px, py, th = (float(c) for c in np.asarray(pose_est, dtype=float).reshape(3))
        cov = None
        if covariance is not None:
            P = np.asarray(covariance, dtype=float).reshape(3, 3)
            cov = (float(P[0, 0]), float(P[0, 1]), float(P[1, 1]))
        return self.update_values(px, py, th, t, cov)

    def update_values(
        self, px: float, py: float, th: float, t: float | None = None,
        cov: tuple[float, float, float] | None = None,
    ) -> tuple[float, float]:
        """:meth:`update` for a pose given as three floats (and ``cov`` as (P11, P12,
        P22)). A recovery's replan goes straight from the estimate to the waypoint."""
        if self._idle:
            raise ValueError("call reset(path) before update()")
        self.newly_passed, self.newly_skipped = [], []
        if self.status != "driving":
            return 0.0, 0.0
        if not (math.isfinite(px) and math.isfinite(py) and math.isfinite(th)):
            raise ValueError(f"pose_est must be three finite numbers, got {(px, py, th)!r}")
        if t is None:
            t = self._clock
            self._clock += self.params.dt
        F = self._F
        F[0, K.MX], F[0, K.MY], F[0, K.MTH] = px, py, th
        F[0, K.P11], F[0, K.P12], F[0, K.P22] = cov if cov is not None else (0.0, 0.0, 0.0)
        v, omega, nev = K.pursue(
            F, self._N, self._PF, self._PI, self._prm, self._C, 0, float(t),
            self._events_i, self._events_f, 0, 0,
        )
        ev = self._events_i[:nev]
        self.newly_passed = ev[ev[:, 3] == K.REACHED, 2].tolist()
        self.newly_skipped = ev[ev[:, 3] == K.SKIPPED, 2].tolist()
        if self._N[0, K.RMODE] == K.REPLAN_DUE:
            self._PF, self._PI = replanned_tables(
                self._PF, 0, len(self._PF), int(self._N[0, K.PASSED]), (px, py), np.zeros((0, 2)),
                self.params.corner_angle,
            )
            restart_after_replan(F, self._N, 0, len(self._PF))
        return v, omega
