"""The team driver: a team's state as arrays, ticked by the compiled kernel.

:class:`TeamDrive` copies the robots', estimators' and paths' states into the arrays of
:mod:`rmipp.sim.physics.kernel` (one row per robot), runs
:func:`~rmipp.sim.physics.kernel.run_team` and serves its exits, and writes the states back
when the drive ends (also on an exception). One code path for every team:

- **Kinematic robots in a world without physics bodies**: the kernel integrates them too and
  runs tick after tick; it returns only to refill a random stream, to empty an output buffer
  or for a hook. Robots of the world that are not driven are integrated as passive rows.
- **Otherwise** (PyBullet bodies): the kernel returns after every tick; the world steps
  (PyBullet integrates) and the true poses and wheel angles are read back into the arrays.

Hooks run between sensing and control for estimators the kernel does not implement (the UKF,
or any object with ``predict_values``, ``maybe_fix`` and ``pose_values``): they are driven
through their methods with the kernel's odometry increments.

Random streams: every Generator a robot or a kernel estimator draws from is one stream of the
pool, drawn in blocks (:class:`~rmipp.sim.physics.normals.BufferedNormals`) and consumed in
the order one-at-a-time draws would take, then put back where those would have left it.
Callbacks run when the kernel returns, in tick order (waypoints of a tick before its poses).

Navigation under noisy odometry and contact (docs/navigation.md): the kernel accepts a
waypoint within the covariance's acceptance radius (:func:`~rmipp.sim.physics.kernel.
acceptance_radius`); a robot that makes no progress recovers (stop for a fix, back off), and
exits REPLAN, after which this driver rewrites that robot's rows of the path tables (from its
estimate through the replanner's detour, :class:`~rmipp.sim.physics.replan.GridReplanner` in
the mission); ORCA is a team pass of :func:`~rmipp.sim.physics.kernel.run_team` between the
pursuit of every robot and the wheel commands; robot-robot contacts are counted by PyBullet in
:meth:`TeamDrive._step`, the one place the physics backend steps (the kinematic twin counts its
footprints' overlaps in the kernel).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rmipp.sim.physics import kernel as K
from rmipp.sim.physics.chassis import TRACK_WIDTH, WHEEL_RADIUS
from rmipp.sim.physics.localization import PoseEstimator
from rmipp.sim.physics.normals import BufferedNormals
from rmipp.sim.physics.pursuit import (
    PursuitParams,
    parameter_array,
    path_tables,
    replanned_tables,
    restart_after_replan,
)
from rmipp.sim.physics.robot import KinematicRobot

__all__ = ["Replanner", "TeamDrive", "Track"]

_STATUS = ("driving", "arrived", "stuck", "timeout", "driving", "parked")
#: Standard normals per block of a stream that drives odometry (five a tick) and of one
#: that only draws position fixes (two a second).
MOTION_BLOCK, FIX_BLOCK = 4096, 256
#: Ticks per output buffer (positions, records, published poses) between returns.
BUFFER_TICKS = 2048

WaypointCallback = Callable[[int, int, NDArray[np.float64], NDArray[np.float64], float], None]
TickCallback = Callable[[float, NDArray[np.float64], NDArray[np.float64]], None]
#: ``replan(robot, estimate (2,), waypoint (2,), teammates (k, 2))``: the points (m, 2) of a
#: detour from the estimate to the waypoint (neither included; empty: straight there);
#: ``teammates`` are where the robots that stand still (not driving) are, as the robot
#: perceives them (its estimate plus their sensed offsets).
Replanner = Callable[
    [int, NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]], NDArray[np.float64]
]


@dataclass
class Track:
    """What the driver records for one robot: records ``times`` (m,), ``true`` and ``est``
    (m, 3), the true ``positions`` (k, 2) of every control tick and their ``cross_track``
    distances (k,) to the path, running statistics and the outcome."""

    times: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    true: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 3)))
    est: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 3)))
    positions: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 2)))
    cross_track: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    loc_sum: float = 0.0
    loc_last: float = 0.0
    ticks: int = 0
    passed: list[int] = field(default_factory=list)
    skipped: list[int] = field(default_factory=list)
    recoveries: int = 0
    contacts: int = 0
    status: str = "driving"
    end_time: float = 0.0


def _estimator_kind(est: Any) -> int:
    if type(est) is PoseEstimator and est.kind == "ekf":
        return K.EKF
    if type(est) is PoseEstimator and est.kind == "odometry":
        return K.DEAD_RECKONING
    for name in ("predict_values", "maybe_fix", "pose_values"):
        if not callable(getattr(est, name, None)):
            raise ValueError(f"estimator {est!r} has no method {name}()")
    return K.EXTERNAL


class TeamDrive:
    """One drive of a team along its paths (the loop of :func:`~rmipp.sim.physics.control.drive`,
    which validates the arguments).

    Parameters
    ----------
    world : World or KinematicWorld
    robots, estimators : sequences of the same length
    paths : sequence of (k, 2) arrays
    params : PursuitParams
    substeps : int
        World steps per control tick.
    max_ticks, tick_n, record_n : int
        Timeout tick; ticks between published poses and between records.
    publish : bool
        Whether poses are published (for ``on_tick``).
    replan : Replanner, optional
        The detour of a recovery's replan (default: straight from the estimate).
    """

    def __init__(
        self,
        world: Any,
        robots: Sequence[Any],
        estimators: Sequence[Any],
        paths: Sequence[NDArray[np.float64]],
        params: PursuitParams,
        *,
        substeps: int,
        max_ticks: int,
        tick_n: int,
        record_n: int,
        publish: bool,
        replan: Replanner | None = None,
    ) -> None:
        self.world, self.n = world, len(robots)
        self.replan, self.corner_angle = replan, params.corner_angle
        self.kinematic = not getattr(world, "has_bodies", True) and all(
            type(r) is KinematicRobot for r in robots
        ) and callable(getattr(world, "advance_clock", None))
        self.rows: list[Any] = list(robots)
        if self.kinematic:
            held = list(getattr(world, "kinematic_robots", ()))
            ids = {id(r) for r in held}
            for i, robot in enumerate(robots):
                if id(robot) not in ids:
                    raise ValueError(f"robot {i} is not in the world it is driven in")
            if len({id(r) for r in robots}) != self.n:
                raise ValueError("a robot appears twice in the team")
            self.rows += [r for r in held if id(r) not in {id(q) for q in robots}]
        self.estimators = list(estimators)
        self.substeps = substeps
        m = len(self.rows)
        self.F = np.zeros((m, K.NF))
        self.N = np.zeros((m, K.NN), dtype=np.int64)
        self.C = np.zeros((m, K.NC))
        self.prm = parameter_array(params)
        self._tables(paths, params.corner_angle)
        self._streams()
        for i, robot in enumerate(self.rows):
            self._load_robot(i, robot)
        for i, est in enumerate(self.estimators):
            self._load_estimator(i, est)
        self.N[self.n :, K.STATUS] = K.PASSIVE
        self.L = np.zeros(K.NL, dtype=np.int64)
        self.L[[K.MAX_TICKS, K.RECORD_N, K.TICK_N, K.STEPS0, K.SUBSTEPS]] = (
            max_ticks, record_n, tick_n, world.steps, substeps
        )
        self.L[[K.INTEGRATE, K.N_DRIVE, K.PUBLISH]] = (self.kinematic, self.n, publish)
        self.G = np.array([world.time_step, world.time, substeps * world.time_step])
        cap = min(BUFFER_TICKS, max_ticks + 2)
        self.POS = np.zeros((self.n, cap, 3))  # true x, y and cross-track error
        self.REC = np.zeros((self.n, min(cap, max_ticks // record_n + 3) + 1, 7))
        self.PUB = np.zeros((min(cap, max_ticks // tick_n + 2), self.n, 6))
        self.PUBT = np.zeros((len(self.PUB), 2))  # t and tick
        self.W, self.V = np.zeros((m, 3)), np.zeros((m, 3))  # ORCA's half-planes, work rows
        self.OV = np.zeros((m, m), dtype=np.bool_)  # body pairs overlapping (kinematic)
        self.EVI = np.zeros((len(self.PF) + 1, 4), dtype=np.int64)
        self.EVF = np.zeros((len(self.PF) + 1, 7))
        self.tracks = [Track() for _ in range(self.n)]
        # the world's physics robots (attachment order) -> rows, for the contact count
        order = [int(getattr(r, "body_id", -1)) for r in self.rows]
        attached = list(getattr(world, "robot_bodies", ()))
        self._bodies = {attached.index(b): i for i, b in enumerate(order) if b in attached}
        self._touching: set[tuple[int, int]] = set()
        self._chunks: list[list[tuple[NDArray, NDArray]]] = [[] for _ in range(self.n)]

    # ------------------------------------------------------------------ set-up
    def _tables(self, paths: Sequence[NDArray[np.float64]], corner_angle: float) -> None:
        tables = [path_tables(p, corner_angle) for p in paths]
        self.PF = np.concatenate([t[0] for t in tables]) if tables else np.zeros((0, K.NPF))
        self.PI = np.concatenate([t[1] for t in tables]) if tables else np.zeros(0, np.int64)
        offsets = np.cumsum([0] + [len(t[0]) for t in tables])
        self.N[: self.n, K.PATH0] = offsets[:-1]
        self.N[: self.n, K.NPTS] = np.diff(offsets)

    def _streams(self) -> None:
        """One pooled stream per distinct Generator of a robot or a kernel estimator."""
        index: dict[int, int] = {}
        gens: list[np.random.Generator] = []
        need: list[int] = []
        block: list[int] = []

        def stream(rng: np.random.Generator, draws: int, size: int) -> int:
            s = index.setdefault(id(rng), len(gens))
            if s == len(gens):
                gens.append(rng)
                need.append(0)
                block.append(0)
            need[s] += draws
            block[s] = max(block[s], size)
            return s

        for i, robot in enumerate(self.rows):
            act = getattr(robot, "actuation_noise", 0.0) if self.kinematic else 0.0
            draws = (5 if i < self.n else 0) + (2 if act > 0.0 else 0)
            self.N[i, K.MSTREAM] = stream(robot.rng, draws, MOTION_BLOCK if draws else 0)
        external = []
        for i, est in enumerate(self.estimators):
            if _estimator_kind(est) == K.EXTERNAL:
                external.append((i, getattr(est, "rng", None)))
                continue
            self.N[i, K.FSTREAM] = stream(est.rng, 2, FIX_BLOCK)
        for i, rng in external:
            if rng is not None and id(rng) in index:
                raise ValueError(
                    f"estimator {i} ({type(self.estimators[i]).__name__}) draws from a random "
                    "stream that a robot or another estimator of the team draws from too"
                )
        self.normals = [BufferedNormals(g, max(b, 1)) for g, b in zip(gens, block, strict=True)]
        self.ZLEN = np.array([nb.block for nb in self.normals], dtype=np.int64)
        self.ZNEED = np.array(need, dtype=np.int64)
        self.Z = np.zeros((len(gens), max(self.ZLEN, default=1)))
        self.ZK = self.ZLEN.copy()  # empty: refilled before the first tick
        # kinematic robots that a physics world steps itself draw their actuation noise there
        self._stepped_streams = sorted({
            int(self.N[i, K.MSTREAM]) for i, r in enumerate(self.rows)
            if not self.kinematic and getattr(r, "actuation_noise", 0.0) > 0.0
        })

    def _load_robot(self, i: int, robot: Any) -> None:
        F, C = self.F[i], self.C[i]
        if self.kinematic:
            x, y, th, al, ar, last, cl, cr = robot.kinematic_state()
        else:
            (x, y, th), (al, ar) = robot.pose_values(), robot.wheel_angles()
            last, (cl, cr) = robot.last_read_angles, robot.wheel_speeds.tolist()
        F[[K.X, K.Y, K.TH, K.AL, K.AR, K.CL, K.CR]] = (x, y, th, al, ar, cl, cr)
        F[[K.LL, K.LR]] = last if last is not None else (al, ar)
        self.N[i, K.HAS_READ] = last is not None
        C[K.LIM] = robot.params.max_wheel_speed
        C[K.ACT] = getattr(robot, "actuation_noise", 0.0) if self.kinematic else 0.0
        C[[K.SLIP, K.O1, K.O2, K.O3, K.O4]] = robot.odometry_noise.motion_constants()
        C[[K.RADIUS, K.TRACK]] = WHEEL_RADIUS, TRACK_WIDTH
        F[[K.REF_T, K.REF_DIST, K.REF_CLOSE]] = (math.nan, math.inf, math.inf)

    def _load_estimator(self, i: int, est: Any) -> None:
        kind = _estimator_kind(est)
        self.N[i, K.EST] = kind
        if kind == K.EXTERNAL:
            self.F[i, [K.MX, K.MY, K.MTH]] = est.pose_values()
            self._external_covariance(i, est)
            self.C[i, K.FIX_RATE] = getattr(est, "fix_rate", 0.0)
            return
        mean, cov = est.filter_values()
        self.F[i, K.MX : K.MTH + 1], self.F[i, K.P11 : K.P33 + 1] = mean, cov
        self.N[i, K.NEXT_FIX], self.N[i, K.FIXES] = est.next_fix, est.fixes_used
        self.C[i, [K.B1, K.B2, K.B3, K.B4, K.SLIPK, K.MSLIP]] = (
            est.odometry_noise.model_constants()
        )
        self.C[i, [K.FIX_RATE, K.FIX_STD]] = est.fix_rate, est.fix_std

    # ------------------------------------------------------------------ the drive
    def run(self, on_waypoint: WaypointCallback | None, on_tick: TickCallback | None) -> None:
        """Drive until every robot has finished; fills :attr:`tracks`."""
        try:
            while True:
                code = K.run_team(
                    self.F, self.N, self.C, self.prm, self.PF, self.PI, self.Z, self.ZK,
                    self.ZLEN, self.ZNEED, self.L, self.G, self.EVI, self.EVF, self.PUB,
                    self.PUBT, self.POS, self.REC, self.W, self.V, self.OV,
                )
                if code == K.REFILL:
                    self._refill()
                    continue
                if code == K.HOOKS:
                    self._hooks()
                elif code == K.STEP:
                    self._step()
                elif code == K.REPLAN:
                    self._replan()
                    if not self.kinematic:
                        self._step()
                elif code == K.NONFINITE:
                    i = int(self.L[K.ERR_ROBOT])
                    pose = tuple(self.F[i, K.MX : K.MTH + 1].tolist())
                    raise ValueError(f"pose_est must be three finite numbers, got {pose!r}")
                if self.L[K.NEV] or self.L[K.NPUB]:
                    self._dispatch(on_waypoint, on_tick)
                if code == K.FULL:
                    self._drain()
                if code == K.DONE:
                    break
        finally:
            self._write_back()

    def _refill(self) -> None:
        for s, normals in enumerate(self.normals):
            if self.ZK[s] + self.ZNEED[s] > self.ZLEN[s]:
                self.Z[s, : self.ZLEN[s]] = normals.refill(int(min(self.ZK[s], self.ZLEN[s])))
                self.ZK[s] = 0

    def _t_world(self) -> float:
        return (int(self.L[K.STEPS0]) + int(self.L[K.TICK]) * self.substeps) * float(
            self.G[K.TIME_STEP]
        )

    def _hooks(self) -> None:
        """The estimators the kernel does not implement: predict and fix through their methods."""
        F, t_world = self.F, self._t_world()
        for i in np.flatnonzero(self.N[: self.n, K.HOOK] == K.ESTIMATE).tolist():
            est = self.estimators[i]
            est.predict_values(*F[i, K.INC : K.INC + 5].tolist())
            if est.fix_rate > 0.0:
                est.maybe_fix(tuple(F[i, K.X : K.TH + 1].tolist()), t_world)
            F[i, K.MX : K.MTH + 1] = est.pose_values()
            self._external_covariance(i, est)

    def _external_covariance(self, i: int, est: Any) -> None:
        """The (x, y) covariance of an estimator the kernel does not run, when it has one
        (for the acceptance radius)."""
        cov = getattr(est, "covariance", None)
        if cov is not None:
            P = np.asarray(cov, dtype=float)
            self.F[i, [K.P11, K.P12, K.P22]] = P[0, 0], P[0, 1], P[1, 1]

    def _replan(self) -> None:
        """New paths for the robots whose recovery has backed off: from the estimate
        (through the replanner's detour) to the waypoint they did not reach, then on along
        their paths; every robot's rows of the path tables are laid out again."""
        F, N = self.F, self.N
        tables = []
        for i in range(self.n):
            off, npts = int(N[i, K.PATH0]), int(N[i, K.NPTS])
            if N[i, K.RMODE] != K.REPLAN_DUE:
                tables.append((self.PF[off : off + npts], self.PI[off : off + npts]))
                continue
            k = int(N[i, K.PASSED])
            start = F[i, K.MX : K.MY + 1].copy()
            target = self.PF[off + k, K.PX : K.PY + 1].copy()
            via = np.zeros((0, 2))
            if self.replan is not None:
                still = [j for j in range(len(self.rows)) if j != i
                         and (j >= self.n or N[j, K.STATUS] != K.DRIVING)]
                mates = start + (F[still, K.X : K.Y + 1] - F[i, K.X : K.Y + 1])
                via = np.asarray(self.replan(i, start, target, mates), dtype=float).reshape(-1, 2)
                if not np.all(np.isfinite(via)):
                    raise ValueError(f"the replanned detour of robot {i} is not finite: {via!r}")
            tables.append(replanned_tables(self.PF, off, npts, k, start, via, self.corner_angle))
            restart_after_replan(F, N, i, len(tables[-1][0]))
        self.PF = np.concatenate([t[0] for t in tables])
        self.PI = np.concatenate([t[1] for t in tables])
        offsets = np.cumsum([0] + [len(t[0]) for t in tables])
        N[: self.n, K.PATH0] = offsets[:-1]
        if len(self.PF) + 1 > len(self.EVI):  # pending events are kept
            grow = len(self.PF) + 1 - len(self.EVI)
            self.EVI = np.concatenate([self.EVI, np.zeros((grow, 4), dtype=np.int64)])
            self.EVF = np.concatenate([self.EVF, np.zeros((grow, 7))])
        self.L[K.REPLANS] = 0

    def _step(self) -> None:
        """The world integrates one control period (PyBullet); read the poses back."""
        # the team's commands (a robot that has finished may give way to one still driving)
        for i in range(self.n):
            self.rows[i].apply_wheel_command(float(self.F[i, K.CL]), float(self.F[i, K.CR]))
        for s in self._stepped_streams:
            self.normals[s].sync(int(min(self.ZK[s], self.ZLEN[s])))
            self.ZK[s] = self.ZLEN[s]  # refilled before the next tick
        self.world.step(self.substeps)
        for i, robot in enumerate(self.rows):
            self.F[i, K.X : K.TH + 1] = robot.pose_values()
            self.F[i, K.AL : K.AR + 1] = robot.wheel_angles()
        self._count_contacts()

    def _count_contacts(self) -> None:
        """Robot-robot contacts PyBullet reports after the tick's steps; a pair that starts
        to touch counts once for each of its robots (``N[:, CONTACTS]``)."""
        pairs = getattr(self.world, "robot_contact_pairs", None)
        if pairs is None or not self._bodies:
            return
        now = {(self._bodies[a], self._bodies[b]) for a, b in pairs()
               if a in self._bodies and b in self._bodies}
        for i, j in now - self._touching:
            self.N[i, K.CONTACTS] += 1
            self.N[j, K.CONTACTS] += 1
        self._touching = now

    def _dispatch(
        self, on_waypoint: WaypointCallback | None, on_tick: TickCallback | None
    ) -> None:
        """The buffered waypoints and poses to the callbacks, in tick order."""
        nev, npub = int(self.L[K.NEV]), int(self.L[K.NPUB])
        events, ev_f = self.EVI[:nev].tolist(), self.EVF[:nev]
        for _tick, i, wp, kind in events:
            (self.tracks[i].passed if kind == K.REACHED else self.tracks[i].skipped).append(wp)
        self.L[[K.NEV, K.NPUB]] = 0
        e = 0
        for k in range(npub + 1):
            until = self.PUBT[k, 1] if k < npub else math.inf
            while e < nev and events[e][0] <= until:
                _, i, wp, kind = events[e]
                if on_waypoint is not None and kind == K.REACHED:
                    on_waypoint(i, wp, ev_f[e, :3].copy(), ev_f[e, 3:6].copy(), float(ev_f[e, 6]))
                e += 1
            if k < npub and on_tick is not None:
                pub = self.PUB[k]
                on_tick(float(self.PUBT[k, 0]), pub[:, :3].copy(), pub[:, 3:].copy())

    def _drain(self) -> None:
        """Move the buffered positions and records out (the kernel found a buffer full)."""
        for i in range(self.n):
            k, r = int(self.N[i, K.NPOS]), int(self.N[i, K.NREC])
            if k or r:
                self._chunks[i].append((self.POS[i, :k].copy(), self.REC[i, :r].copy()))
        self.N[: self.n, [K.NPOS, K.NREC]] = 0

    def _write_back(self) -> None:
        """Robots, estimators, streams and the world clock get the drive's final state; the
        tracks get the recorded data."""
        F, N = self.F, self.N
        for i, robot in enumerate(self.rows):
            last = (float(F[i, K.LL]), float(F[i, K.LR])) if N[i, K.HAS_READ] else None
            if self.kinematic:
                robot.set_kinematic_state(
                    *F[i, [K.X, K.Y, K.TH, K.AL, K.AR]].tolist(), last,
                    *F[i, [K.CL, K.CR]].tolist(),
                )
            else:
                robot.last_read_angles = last
        for i, est in enumerate(self.estimators):
            if N[i, K.EST] != K.EXTERNAL:
                est.set_filter_values(
                    tuple(F[i, K.MX : K.MTH + 1].tolist()), tuple(F[i, K.P11 : K.P33 + 1].tolist()),
                    next_fix=int(N[i, K.NEXT_FIX]), fixes=int(N[i, K.FIXES]),
                )
        for s, normals in enumerate(self.normals):
            normals.sync(int(min(self.ZK[s], self.ZLEN[s])))
        if self.kinematic:
            self.world.advance_clock(self.substeps * int(self.L[K.INTEGRATED]))
        for i, tr in enumerate(self.tracks):
            k, r = int(N[i, K.NPOS]), int(N[i, K.NREC])
            chunks = [*self._chunks[i], (self.POS[i, :k], self.REC[i, :r])]
            pos = np.concatenate([c[0] for c in chunks])
            tr.positions, tr.cross_track = pos[:, :2].copy(), pos[:, 2].copy()
            rec = np.concatenate([c[1] for c in chunks])
            tr.times = rec[:, 0].copy()
            tr.true, tr.est = rec[:, 1:4].copy(), rec[:, 4:7].copy()
            tr.loc_sum, tr.loc_last = float(F[i, K.LOC_SUM]), float(F[i, K.LOC_LAST])
            tr.ticks = int(N[i, K.TICKS])
            tr.recoveries = int(N[i, K.RTOTAL])
            tr.contacts = int(N[i, K.CONTACTS])
            status = int(N[i, K.STATUS])
            tr.status = _STATUS[status] if status < len(_STATUS) else "driving"
            tr.end_time = float(F[i, K.END_T])
