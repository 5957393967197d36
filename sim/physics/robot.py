"""Differential-drive robots: a PyBullet body and a kinematic twin with the same interface.

Both backends take wheel velocity commands, expose the true pose, and report wheel-encoder
odometry corrupted by the same noise model (:class:`OdometryNoise`), so the controller loop
(:func:`rmipp.sim.physics.control.drive`) is identical for both. The physics robot is the own
URDF ``assets/diff_drive.urdf`` (two driven wheels, two frictionless casters); its wheel radius
and track width are read from that file (:mod:`rmipp.sim.physics.chassis`) into
:data:`WHEEL_RADIUS` and :data:`TRACK_WIDTH`, the single source of truth for the kinematics of
both backends. What the two share (actuator limits, commands within them, odometry reading) is
:mod:`~rmipp.sim.physics.diff_drive`.

Kinematics (both backends): ``v = r (w_l + w_r) / 2``, ``omega = r (w_r - w_l) / b`` with
wheel radius r, track width b and wheel rates w in rad/s.
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from rmipp.sim.physics import kernel
from rmipp.sim.physics.chassis import TRACK_WIDTH, URDF_PATH, WHEEL_RADIUS
from rmipp.sim.physics.diff_drive import DriveParams, _DiffDrive, _pose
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
