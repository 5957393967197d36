"""Wheel odometry and its noise: the relative motion a robot reports (Thrun et al. 2005, ch. 5).

:class:`OdometryIncrement` is the (rot1, trans, rot2) motion between two encoder reads (Thrun et
al., sec. 5.4); :class:`OdometryNoise` corrupts true wheel travel with wheel slip and the
odometry motion model's four alphas, and gives the increment's covariance for the pose filter.
Both motion backends of :mod:`rmipp.sim.physics.robot` report odometry through it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rmipp.sim.physics import kernel
from rmipp.sim.physics.chassis import TRACK_WIDTH
from rmipp.sim.physics.geometry import wrap_angle

__all__ = ["OdometryIncrement", "OdometryNoise"]

#: One metre: the unit the slip and alpha noise parameters are scaled by.
_ONE_METRE = 1.0


@dataclass(frozen=True)
class OdometryIncrement:
    """Relative motion reported by odometry between two reads (Thrun et al. 2005, sec. 5.4).

    The motion is ``rot1`` (turn), ``trans`` (straight line, negative when reversing),
    ``rot2`` (turn), in the frame of the pose at the previous read. ``d_left`` and
    ``d_right`` are the (noisy) wheel travel distances (m) it was computed from.
    """

    rot1: float
    trans: float
    rot2: float
    d_left: float = 0.0
    d_right: float = 0.0

    @property
    def dtheta(self) -> float:
        return self.rot1 + self.rot2

    def apply(self, pose: ArrayLike) -> NDArray[np.float64]:
        """Compose the increment onto a pose (Thrun et al. 2005, Table 5.6, last lines)."""
        x, y, th = np.asarray(pose, dtype=float)
        heading = th + self.rot1
        return np.array(
            [
                x + self.trans * math.cos(heading),
                y + self.trans * math.sin(heading),
                wrap_angle(th + self.rot1 + self.rot2),
            ]
        )


@dataclass(frozen=True)
class OdometryNoise:
    """Odometry error model: Thrun et al. 2005 (ch. 5.4) plus per-wheel slip.

    The wheel travels ``d`` measured by the encoders are first corrupted by slip,
    ``d_hat = d + wheel_slip * sqrt(scale * |d| * 1 m) * N(0, 1)`` (per wheel, independent:
    a relative error of ``wheel_slip`` per metre travelled); the arc they trace becomes
    (rot1, trans, rot2), which the odometry motion model perturbs with zero-mean Gaussians of
    variance (Thrun et al. 2005, Table 5.6, with ``alpha_i`` multiplied by ``scale``)::

        var(rot1)  = alpha1 |rot1| + alpha2 |trans|
        var(trans) = alpha3 |trans| + alpha4 (|rot1| + |rot2|)
        var(rot2)  = alpha1 |rot2| + alpha2 |trans|

    Thrun's table uses squared magnitudes (``alpha1 rot1^2 + ...``); with those the total
    variance over a given motion shrinks as odometry is read more often. Here variances are
    proportional to the motion itself, so they add up over any subdivision of a motion and
    the noise does not depend on the control rate. Units: alpha1 rad^2/rad, alpha2 rad^2/m,
    alpha3 m^2/m, alpha4 m^2/rad; wheel_slip is dimensionless (relative error over 1 m).

    ``scale`` multiplies every variance (all alphas and ``wheel_slip**2``): it is the
    single "motion noise" knob of a scenario; 0 disables the noise.
    """

    alpha1: float = 0.0
    alpha2: float = 0.0
    alpha3: float = 0.0
    alpha4: float = 0.0
    wheel_slip: float = 0.0
    scale: float = 1.0

    def __post_init__(self) -> None:
        for name in ("alpha1", "alpha2", "alpha3", "alpha4", "wheel_slip", "scale"):
            value = float(getattr(self, name))
            if not math.isfinite(value) or value < 0.0:
                raise ValueError(
                    f"OdometryNoise.{name} must be a finite number >= 0, got {value!r}"
                )
            object.__setattr__(self, name, value)

    @property
    def is_zero(self) -> bool:
        return self.scale == 0.0 or (
            self.alpha1 == self.alpha2 == self.alpha3 == self.alpha4 == self.wheel_slip == 0.0
        )

    def motion_constants(self) -> tuple[float, float, float, float, float]:
        """``(slip, a1, a2, a3, a4)``: the slip factor ``wheel_slip sqrt(scale * 1 m)`` and the
        scaled alphas, as :func:`rmipp.sim.physics.kernel.odometry_increment` takes them."""
        s = self.scale
        slip = self.wheel_slip * math.sqrt(s * _ONE_METRE)
        return slip, self.alpha1 * s, self.alpha2 * s, self.alpha3 * s, self.alpha4 * s

    def model_constants(self) -> tuple[float, float, float, float, float, bool]:
        """``(b1, b2, b3, b4, slip_k, has_slip)``: the scaled alphas, the slip variance per
        metre ``wheel_slip^2 scale * 1 m`` and whether there is slip, as
        :func:`rmipp.sim.physics.kernel.odometry_covariance` takes them."""
        s = self.scale
        slip_k = self.wheel_slip**2 * s * _ONE_METRE
        return (
            self.alpha1 * s, self.alpha2 * s, self.alpha3 * s, self.alpha4 * s, slip_k,
            self.wheel_slip > 0.0,
        )

    def covariance(self, increment: OdometryIncrement) -> NDArray[np.float64]:
        """Covariance (3, 3) of the error of (rot1, trans, rot2) for a reported increment.

        The Thrun terms are diagonal; the slip term is the wheel-travel variance mapped
        through the linearised arc kinematics (rot1 = rot2 = (d_r - d_l) / 2b,
        trans = (d_l + d_r) / 2). Used as the odometry noise ``M`` of the EKF.
        """
        m11, m12, m13, m22, m23, m33 = self.covariance_values(
            increment.rot1, increment.trans, increment.rot2, increment.d_left, increment.d_right
        )
        return np.array([[m11, m12, m13], [m12, m22, m23], [m13, m23, m33]])

    def covariance_values(
        self, rot1: float, trans: float, rot2: float, d_left: float, d_right: float
    ) -> tuple[float, float, float, float, float, float]:
        """Upper triangle ``(M11, M12, M13, M22, M23, M33)`` of :meth:`covariance`
        (:func:`rmipp.sim.physics.kernel.odometry_covariance`)."""
        return kernel.odometry_covariance(
            float(rot1), float(trans), float(rot2), float(d_left), float(d_right),
            *self.model_constants(), TRACK_WIDTH,
        )

    def corrupt(self, d_left: float, d_right: float, rng: np.random.Generator) -> OdometryIncrement:
        """Noisy odometry increment for true wheel travels (m). Always draws 5 normals."""
        return OdometryIncrement(*self.corrupt_values(d_left, d_right, rng))

    def corrupt_values(
        self, d_left: float, d_right: float, rng: np.random.Generator
    ) -> tuple[float, float, float, float, float]:
        """:meth:`corrupt` as plain floats ``(rot1, trans, rot2, d_left, d_right)``
        (:func:`rmipp.sim.physics.kernel.odometry_increment` on five draws of ``rng``)."""
        z0, z1, z2, z3, z4 = rng.standard_normal(5).tolist()
        return kernel.odometry_increment(
            float(d_left), float(d_right), z0, z1, z2, z3, z4, *self.motion_constants(),
            TRACK_WIDTH,
        )
