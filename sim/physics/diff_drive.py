"""The differential drive of both backends: actuator limits, wheel commands, odometry reading.

:class:`DriveParams` holds the actuator limits; ``_DiffDrive`` is the base of
:class:`~rmipp.sim.physics.robot.PhysicsRobot` and :class:`~rmipp.sim.physics.robot.
KinematicRobot`: the wheel commands within those limits (the kernel's
:func:`~rmipp.sim.physics.kernel.wheel_command`) and the wheel-encoder odometry with its noise
(:class:`~rmipp.sim.physics.odometry.OdometryNoise`), so the controller loop is the same for
both.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rmipp.sim.physics import kernel
from rmipp.sim.physics.chassis import TRACK_WIDTH, WHEEL_RADIUS
from rmipp.sim.physics.geometry import wrap_angle
from rmipp.sim.physics.odometry import OdometryIncrement, OdometryNoise

__all__ = ["DriveParams"]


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
