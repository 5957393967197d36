"""Differential-drive robots: a PyBullet body and a kinematic twin with the same interface.

Both backends take wheel velocity commands, expose the true pose, and report wheel-encoder
odometry corrupted by the same noise model (:class:`OdometryNoise`), so the controller loop
(:func:`rmipp.sim.physics.control.drive`) is identical for both. The physics robot is the own
URDF ``assets/diff_drive.urdf`` (two driven wheels, two frictionless casters); its wheel radius
and track width are read from that file (:mod:`rmipp.sim.physics.chassis`) into
:data:`WHEEL_RADIUS` and :data:`TRACK_WIDTH`, the single source of truth for the kinematics of
both backends.

Kinematics (both backends): ``v = r (w_l + w_r) / 2``, ``omega = r (w_r - w_l) / b`` with
wheel radius r, track width b and wheel rates w in rad/s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rmipp.sim.physics import kernel
from rmipp.sim.physics.chassis import TRACK_WIDTH, URDF_PATH, WHEEL_RADIUS
from rmipp.sim.physics.geometry import wrap_angle
from rmipp.sim.physics.odometry import OdometryIncrement, OdometryNoise
from rmipp.sim.physics.world import World, p, silenced_stdout

__all__ = [
    "TRACK_WIDTH",
    "URDF_PATH",
    "WHEEL_RADIUS",
    "DriveParams",
    "KinematicRobot",
    "KinematicWorld",
    "OdometryIncrement",
    "OdometryNoise",
    "PhysicsRobot",
    "make_robot",
    "wrap_angle",
]

def _rng(rng: np.random.Generator | np.random.SeedSequence | int | None) -> np.random.Generator:
    if isinstance(rng, np.random.Generator):
        return rng
    if rng is None or isinstance(rng, (int, np.integer, np.random.SeedSequence)):
        return np.random.default_rng(rng)
    raise ValueError(
        f"rng must be a numpy Generator, SeedSequence, an int seed or None, got {rng!r}"
    )


def _pose(pose: ArrayLike) -> NDArray[np.float64]:
    arr = np.asarray(pose, dtype=float)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"pose must be three finite numbers (x, y, theta), got {pose!r}")
    arr = arr.copy()
    arr[2] = wrap_angle(arr[2])
    return arr


@dataclass(frozen=True)
class DriveParams:
    """Actuator limits of the differential drive.

    Parameters
    ----------
    max_wheel_speed : float
        Wheel rate limit (rad/s); the top speed is ``max_wheel_speed * WHEEL_RADIUS``.
    max_wheel_torque : float
        Motor torque limit of each wheel (N m, physics backend). Small enough that the
        wheels stall rather than spin when the robot pushes against a wall (so the encoders
        see no motion and the controller detects that it is stuck).
    max_speed : float, optional
        Top forward speed (m/s); when given it sets ``max_wheel_speed = max_speed /
        WHEEL_RADIUS``. After construction it always holds the top speed.
    """

    max_wheel_speed: float = 20.0
    max_wheel_torque: float = 0.5
    max_speed: float | None = None

    def __post_init__(self) -> None:
        if self.max_speed is not None:
            speed = float(self.max_speed)
            if not math.isfinite(speed) or speed <= 0.0:
                raise ValueError(
                    f"DriveParams.max_speed must be a finite number > 0, got {speed!r}"
                )
            object.__setattr__(self, "max_wheel_speed", speed / WHEEL_RADIUS)
        for name in ("max_wheel_speed", "max_wheel_torque"):
            value = float(getattr(self, name))
            if not math.isfinite(value) or value <= 0.0:
                raise ValueError(f"DriveParams.{name} must be a finite number > 0, got {value!r}")
            object.__setattr__(self, name, value)
        object.__setattr__(self, "max_speed", self.max_wheel_speed * WHEEL_RADIUS)


class _DiffDrive:
    """Shared command handling and odometry of both backends.

    The state is kept in plain floats (the driver touches it for every robot at every control
    tick); the public methods return numpy arrays and :class:`OdometryIncrement` objects, the
    ``*_values`` methods the same numbers as tuples.
    """

    def __init__(
        self,
        params: DriveParams,
        odometry_noise: OdometryNoise,
        rng: np.random.Generator | np.random.SeedSequence | int | None,
    ) -> None:
        if not isinstance(params, DriveParams):
            raise ValueError(f"params must be DriveParams, got {params!r}")
        if not isinstance(odometry_noise, OdometryNoise):
            raise ValueError(f"odometry_noise must be OdometryNoise, got {odometry_noise!r}")
        self.params = params
        self.odometry_noise = odometry_noise
        self.rng = _rng(rng)
        self._cmd_left = 0.0
        self._cmd_right = 0.0
        self._last_angles: tuple[float, float] | None = None

    # subclasses provide these
    def _wheel_angles(self) -> tuple[float, float]:  # pragma: no cover - abstract
        raise NotImplementedError

    def _apply_wheel_speeds(self, left: float, right: float) -> None:  # pragma: no cover
        raise NotImplementedError

    def pose_values(self) -> tuple[float, float, float]:  # pragma: no cover - abstract
        """The true pose as plain floats ``(x, y, theta)``."""
        raise NotImplementedError

    def true_pose(self) -> NDArray[np.float64]:
        """(x, y, theta) of the robot."""
        return np.array(self.pose_values())

    @property
    def wheel_speeds(self) -> NDArray[np.float64]:
        """The commanded (clipped) wheel rates (left, right) in rad/s."""
        return np.array([self._cmd_left, self._cmd_right])

    def set_wheel_speeds(self, left: float, right: float) -> None:
        """Command wheel rates (rad/s); each is clipped to ``params.max_wheel_speed``."""
        if not (math.isfinite(left) and math.isfinite(right)):
            raise ValueError(f"wheel speeds must be finite, got ({left!r}, {right!r})")
        lim = self.params.max_wheel_speed
        left = min(max(float(left), -lim), lim)
        right = min(max(float(right), -lim), lim)
        self._cmd_left = left
        self._cmd_right = right
        self._apply_wheel_speeds(left, right)

    def command(self, v: float, omega: float) -> tuple[float, float]:
        """Drive at speed ``v`` (m/s) and turn rate ``omega`` (rad/s).

        Inverse kinematics ``w_l = (v - omega b / 2) / r``, ``w_r = (v + omega b / 2) / r``;
        if a wheel rate exceeds the limit both are scaled down by the same factor, which keeps
        the curvature ``omega / v``. Returns the wheel rates sent.
        """
        if not (math.isfinite(v) and math.isfinite(omega)):
            raise ValueError(f"command must be finite, got v={v!r}, omega={omega!r}")
        left, right = kernel.wheel_command(
            float(v), float(omega), self.params.max_wheel_speed, WHEEL_RADIUS, TRACK_WIDTH
        )
        self.apply_wheel_command(left, right)
        return left, right

    def apply_wheel_command(self, left: float, right: float) -> None:
        """Send wheel rates the caller has limited already (the team driver's commands)."""
        self._cmd_left = left
        self._cmd_right = right
        self._apply_wheel_speeds(left, right)

    def wheel_angles(self) -> tuple[float, float]:
        """The wheel encoder angles (left, right) in rad."""
        return self._wheel_angles()

    @property
    def last_read_angles(self) -> tuple[float, float] | None:
        """The wheel angles at the last odometry read (None before the first)."""
        return self._last_angles

    @last_read_angles.setter
    def last_read_angles(self, angles: tuple[float, float] | None) -> None:
        self._last_angles = angles

    def read_odometry(self) -> OdometryIncrement:
        """Odometry since the previous read (the first read reports no motion).

        Computed from the wheel joint angle changes (encoders), corrupted by
        ``odometry_noise``; consumes the same number of random draws on every call.
        """
        return OdometryIncrement(*self.read_odometry_values())

    def read_odometry_values(self) -> tuple[float, float, float, float, float]:
        """:meth:`read_odometry` as plain floats ``(rot1, trans, rot2, d_left, d_right)``."""
        angles = self._wheel_angles()
        last = angles if self._last_angles is None else self._last_angles
        self._last_angles = angles
        return self.odometry_noise.corrupt_values(
            (angles[0] - last[0]) * WHEEL_RADIUS, (angles[1] - last[1]) * WHEEL_RADIUS, self.rng
        )


class PhysicsRobot(_DiffDrive):
    """The own differential-drive URDF simulated in a :class:`~sim.world.World`.

    Parameters
    ----------
    world : World
    pose : (x, y, theta)
        Initial pose; the wheels are placed on the ground.
    params : DriveParams
    odometry_noise : OdometryNoise
    rng : numpy Generator, int seed or None
        Stream for the odometry noise.

    Notes
    -----
    Wheels are driven with ``p.setJointMotorControlArray(..., p.VELOCITY_CONTROL)`` and a
    torque limit; the base link (chassis and casters) has zero lateral, rolling and spinning
    friction and link damping is off, so the body follows the commanded wheel rates closely
    (within 0.1 % in speed and turn rate on flat ground). The pose is the base link's (x, y)
    -- the wheel axle midpoint -- and its yaw.
    """

    def __init__(
        self,
        world: World,
        pose: ArrayLike,
        *,
        params: DriveParams | None = None,
        odometry_noise: OdometryNoise | None = None,
        rng: np.random.Generator | np.random.SeedSequence | int | None = None,
    ) -> None:
        super().__init__(params or DriveParams(), odometry_noise or OdometryNoise(), rng)
        if not isinstance(world, World):
            raise ValueError(f"world must be a sim.world.World, got {world!r}")
        start = _pose(pose)
        self.world = world
        cid = world.client
        self._cid = cid
        with silenced_stdout():
            self.body_id: int = p.loadURDF(
                str(URDF_PATH),
                basePosition=[start[0], start[1], WHEEL_RADIUS + 1e-3],
                baseOrientation=p.getQuaternionFromEuler([0.0, 0.0, start[2]]),
                flags=p.URDF_USE_INERTIA_FROM_FILE,
                physicsClientId=cid,
            )
        world.attach(self)
        names = {}
        for j in range(p.getNumJoints(self.body_id, physicsClientId=cid)):
            info = p.getJointInfo(self.body_id, j, physicsClientId=cid)
            names[info[1].decode()] = j
        self._wheels = [names["left_wheel_joint"], names["right_wheel_joint"]]
        # the base link carries the chassis and both casters: frictionless, undamped
        p.changeDynamics(
            self.body_id,
            -1,
            lateralFriction=0.0,
            rollingFriction=0.0,
            spinningFriction=0.0,
            linearDamping=0.0,
            angularDamping=0.0,
            physicsClientId=cid,
        )
        for link in self._wheels:
            p.changeDynamics(
                self.body_id,
                link,
                lateralFriction=1.0,
                rollingFriction=0.0,
                spinningFriction=0.0,
                physicsClientId=cid,
            )
        self._apply_wheel_speeds(0.0, 0.0)

    def _apply_wheel_speeds(self, left: float, right: float) -> None:
        torque = self.params.max_wheel_torque
        p.setJointMotorControlArray(
            self.body_id,
            self._wheels,
            p.VELOCITY_CONTROL,
            targetVelocities=[left, right],
            forces=[torque, torque],
            physicsClientId=self._cid,
        )

    def _wheel_angles(self) -> tuple[float, float]:
        states = p.getJointStates(self.body_id, self._wheels, physicsClientId=self._cid)
        return states[0][0], states[1][0]

    def pose_values(self) -> tuple[float, float, float]:
        """(x, y, theta) of the simulated body."""
        (x, y, _), (qx, qy, qz, qw) = p.getBasePositionAndOrientation(
            self.body_id, physicsClientId=self._cid
        )
        yaw = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
        return x, y, yaw


class KinematicRobot(_DiffDrive):
    """Unicycle twin of :class:`PhysicsRobot` for large Monte Carlo runs.

    The commanded wheel rates are integrated exactly along circular arcs (constant rates
    over a step), so stepping once by ``n dt`` equals stepping n times by ``dt``. The robot
    passes through obstacles (no collisions). Odometry uses the same noise model as the
    physics robot, from the integrated wheel angles.

    Parameters
    ----------
    pose : (x, y, theta)
    params, odometry_noise, rng
        As for :class:`PhysicsRobot`.
    dt : float
        Default step length (s) of :meth:`step`.
    actuation_noise : float
        Relative standard deviation of the realised wheel rates, drawn per wheel and per
        step (0 = the wheels turn exactly as commanded).
    """

    def __init__(
        self,
        pose: ArrayLike,
        *,
        params: DriveParams | None = None,
        odometry_noise: OdometryNoise | None = None,
        rng: np.random.Generator | np.random.SeedSequence | int | None = None,
        dt: float = 0.05,
        actuation_noise: float = 0.0,
    ) -> None:
        super().__init__(params or DriveParams(), odometry_noise or OdometryNoise(), rng)
        if not (math.isfinite(dt) and dt > 0.0):
            raise ValueError(f"dt must be a finite number > 0 (s), got {dt!r}")
        if not (math.isfinite(actuation_noise) and actuation_noise >= 0.0):
            raise ValueError(
                f"actuation_noise must be a finite number >= 0, got {actuation_noise!r}"
            )
        self.dt = float(dt)
        self.actuation_noise = float(actuation_noise)
        self._x, self._y, self._theta = (float(c) for c in _pose(pose))
        self._angle_left = 0.0
        self._angle_right = 0.0

    def _apply_wheel_speeds(self, left: float, right: float) -> None:
        pass  # the commanded rates are read by step()

    def _wheel_angles(self) -> tuple[float, float]:
        return self._angle_left, self._angle_right

    def pose_values(self) -> tuple[float, float, float]:
        return self._x, self._y, self._theta

    def kinematic_state(
        self,
    ) -> tuple[float, float, float, float, float, tuple[float, float] | None, float, float]:
        """``(x, y, theta, angle_left, angle_right, last_read_angles, cmd_left, cmd_right)``.

        Everything :meth:`step`, :meth:`command` and :meth:`read_odometry_values` read and
        write, as plain floats (``last_read_angles`` is None before the first odometry read),
        for the team driver, which integrates the robot itself
        (:mod:`rmipp.sim.physics.team_drive`).
        """
        return (
            self._x,
            self._y,
            self._theta,
            self._angle_left,
            self._angle_right,
            self._last_angles,
            self._cmd_left,
            self._cmd_right,
        )

    def set_kinematic_state(
        self,
        x: float,
        y: float,
        theta: float,
        angle_left: float,
        angle_right: float,
        last_read_angles: tuple[float, float] | None,
        cmd_left: float,
        cmd_right: float,
    ) -> None:
        """Restore a state from :meth:`kinematic_state` (no validation: the driver's own)."""
        self._x, self._y, self._theta = x, y, theta
        self._angle_left, self._angle_right = angle_left, angle_right
        self._last_angles = last_read_angles
        self._cmd_left, self._cmd_right = cmd_left, cmd_right

    def step(self, dt: float | None = None) -> None:
        """Advance by ``dt`` (default ``self.dt``) with the current wheel commands."""
        dt = self.dt if dt is None else float(dt)
        wl, wr = self._cmd_left, self._cmd_right
        if self.actuation_noise > 0.0:
            z0, z1 = self.rng.standard_normal(2).tolist()
            wl = wl * (1.0 + self.actuation_noise * z0)
            wr = wr * (1.0 + self.actuation_noise * z1)
        self._x, self._y, self._theta = kernel.arc_step(
            self._x, self._y, self._theta, wl, wr, dt, WHEEL_RADIUS, TRACK_WIDTH
        )
        self._angle_left += wl * dt
        self._angle_right += wr * dt


class KinematicWorld:
    """Stepping shim for kinematic robots, with the stepping interface of World.

    ``step(n)`` advances every added robot by ``n * time_step``; ``time`` counts steps.
    """

    def __init__(self, time_step: float = 0.05, robots: tuple[KinematicRobot, ...] = ()) -> None:
        if not (math.isfinite(time_step) and time_step > 0.0):
            raise ValueError(f"time_step must be a finite number > 0 (s), got {time_step!r}")
        self.time_step = float(time_step)
        self.robots: list[KinematicRobot] = []
        self._steps = 0
        for robot in robots:
            self.add(robot)

    def add(self, robot: KinematicRobot) -> KinematicRobot:
        if not isinstance(robot, KinematicRobot):
            raise ValueError(f"KinematicWorld holds KinematicRobot objects, got {robot!r}")
        self.robots.append(robot)
        return robot

    @property
    def time(self) -> float:
        return self._steps * self.time_step

    @property
    def steps(self) -> int:
        return self._steps

    @property
    def kinematic_robots(self) -> tuple[KinematicRobot, ...]:
        """The added robots, in order (advanced by :meth:`step`)."""
        return tuple(self.robots)

    @property
    def has_bodies(self) -> bool:
        """Always False (no physics engine; the interface of World)."""
        return False

    def advance_clock(self, n: int) -> None:
        """Count ``n`` steps without moving the robots (for a driver that integrates them
        itself, :mod:`rmipp.sim.physics.team_drive`)."""
        self._steps += int(n)

    def step(self, n: int = 1) -> None:
        if int(n) != n or n < 0:
            raise ValueError(f"n must be an integer >= 0, got {n!r}")
        if n:
            for robot in self.robots:
                robot.step(n * self.time_step)
        self._steps += int(n)

    def close(self) -> None:
        """Nothing to release (for symmetry with World)."""

    def __enter__(self) -> KinematicWorld:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def make_robot(
    backend: Literal["physics", "kinematic"],
    world: World | KinematicWorld,
    pose: ArrayLike,
    *,
    params: DriveParams | None = None,
    odometry_noise: OdometryNoise | None = None,
    rng: np.random.Generator | np.random.SeedSequence | int | None = None,
    actuation_noise: float = 0.0,
) -> PhysicsRobot | KinematicRobot:
    """Create a robot of the chosen backend (a scenario setting).

    ``"physics"`` needs a :class:`~sim.world.World`. ``"kinematic"`` takes a
    :class:`KinematicWorld` or a :class:`~sim.world.World`; the robot joins it and moves
    whenever the world steps (a World with only kinematic robots skips the physics engine,
    so the same mission code runs both backends). ``actuation_noise`` applies to the
    kinematic backend only.
    """
    if backend == "physics":
        if not isinstance(world, World):
            raise ValueError(f"the physics backend needs a World, got {world!r}")
        return PhysicsRobot(world, pose, params=params, odometry_noise=odometry_noise, rng=rng)
    if backend == "kinematic":
        if not isinstance(world, (KinematicWorld, World)):
            raise ValueError(
                f"the kinematic backend needs a KinematicWorld or a World, got {world!r}"
            )
        robot = KinematicRobot(
            pose,
            params=params,
            odometry_noise=odometry_noise,
            rng=rng,
            dt=world.time_step,
            actuation_noise=actuation_noise,
        )
        if isinstance(world, World):
            world.attach(robot)
            return robot
        return world.add(robot)
    raise ValueError(f"backend must be 'physics' or 'kinematic', got {backend!r}")
