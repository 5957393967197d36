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


def _arc_increment(d_left: float, d_right: float) -> tuple[float, float, float]:
    """(rot1, trans, rot2) of the circular arc traced by wheel travels d_left, d_right."""
    dtheta = (d_right - d_left) / TRACK_WIDTH
    ds = 0.5 * (d_left + d_right)
    half = 0.5 * dtheta
    # chord of an arc of length ds turning by dtheta: ds * sin(half) / half
    sinc = 1.0 - half * half / 6.0 if abs(half) < 1e-6 else math.sin(half) / half
    return half, ds * sinc, half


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

    def _alphas(self) -> tuple[float, float, float, float]:
        s = self.scale
        return self.alpha1 * s, self.alpha2 * s, self.alpha3 * s, self.alpha4 * s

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
        """Upper triangle ``(M11, M12, M13, M22, M23, M33)`` of :meth:`covariance`."""
        scale = self.scale
        a1, a2 = self.alpha1 * scale, self.alpha2 * scale
        a3, a4 = self.alpha3 * scale, self.alpha4 * scale
        r1, tr, r2 = abs(rot1), abs(trans), abs(rot2)
        v_r1 = a1 * r1 + a2 * tr
        v_tr = a3 * tr + a4 * (r1 + r2)
        v_r2 = a1 * r2 + a2 * tr
        if self.wheel_slip > 0.0:
            # J diag(var_l, var_r) J^T with J = [[-b2, b2], [1/2, 1/2], [-b2, b2]]
            k = self.wheel_slip**2 * scale * _ONE_METRE
            vl, vr = k * abs(d_left), k * abs(d_right)
            b2 = 0.5 / TRACK_WIDTH
            c_rr = b2 * b2 * (vl + vr)
            c_rt = 0.5 * b2 * (vr - vl)
            c_tt = 0.25 * (vl + vr)
            return v_r1 + c_rr, c_rt, c_rr, v_tr + c_tt, c_rt, v_r2 + c_rr
        return v_r1, 0.0, 0.0, v_tr, 0.0, v_r2

    def corrupt(self, d_left: float, d_right: float, rng: np.random.Generator) -> OdometryIncrement:
        """Noisy odometry increment for true wheel travels (m). Always draws 5 normals."""
        return OdometryIncrement(*self.corrupt_values(d_left, d_right, rng))

    def corrupt_values(
        self, d_left: float, d_right: float, rng: np.random.Generator
    ) -> tuple[float, float, float, float, float]:
        """:meth:`corrupt` as plain floats ``(rot1, trans, rot2, d_left, d_right)``.

        The same numbers as :meth:`corrupt` without building the dataclass (the driver calls
        this for every robot at every control tick).
        """
        z0, z1, z2, z3, z4 = rng.standard_normal(5).tolist()
        scale = self.scale
        s = self.wheel_slip * math.sqrt(scale * _ONE_METRE)
        dl = d_left + s * math.sqrt(abs(d_left)) * z0
        dr = d_right + s * math.sqrt(abs(d_right)) * z1
        rot1, trans, rot2 = _arc_increment(dl, dr)
        a1, a2 = self.alpha1 * scale, self.alpha2 * scale
        a3, a4 = self.alpha3 * scale, self.alpha4 * scale
        r1, tr, r2 = abs(rot1), abs(trans), abs(rot2)
        rot1 += math.sqrt(a1 * r1 + a2 * tr) * z2
        trans += math.sqrt(a3 * tr + a4 * (r1 + r2)) * z3
        rot2 += math.sqrt(a1 * r2 + a2 * tr) * z4
        return rot1, trans, rot2, dl, dr
