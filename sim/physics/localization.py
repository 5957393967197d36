"""Pose estimation from wheel odometry and occasional position fixes.

:class:`PoseEstimator` tracks [x, y, theta] with an extended Kalman filter (the kernel's
:func:`~rmipp.sim.physics.kernel.ekf_predict` and :func:`~rmipp.sim.physics.kernel.ekf_fix`,
filterpy's ``ExtendedKalmanFilter`` equations written out) or filterpy's
``UnscentedKalmanFilter``, predicting with the odometry motion model of Thrun et al. 2005
(sec. 5.4 and the EKF of Table 7.2 with the odometry model's Jacobians) and correcting with
noisy (x, y) fixes (GPS- or beacon-like) at a fixed rate. ``kind="odometry"`` is dead
reckoning: the same prediction, no correction (the baseline).
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
from filterpy.kalman import MerweScaledSigmaPoints, UnscentedKalmanFilter
from numpy.typing import ArrayLike, NDArray

from rmipp.sim.physics import kernel
from rmipp.sim.physics.geometry import wrap_angle
from rmipp.sim.physics.odometry import OdometryIncrement, OdometryNoise

__all__ = ["PoseEstimator", "motion_jacobians"]


def motion_jacobians(
    pose: ArrayLike, increment: OdometryIncrement
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Jacobians of the odometry motion model g(x, u) (Thrun et al. 2005, sec. 5.4, 7.4).

    ``g = (x + trans cos(theta + rot1), y + trans sin(theta + rot1), theta + rot1 + rot2)``.

    Returns
    -------
    G : (3, 3) derivative with respect to the pose.
    V : (3, 3) derivative with respect to (rot1, trans, rot2).
    """
    th = float(np.asarray(pose, dtype=float)[2])
    heading = th + increment.rot1
    c, s = math.cos(heading), math.sin(heading)
    tr = increment.trans
    G = np.array([[1.0, 0.0, -tr * s], [0.0, 1.0, tr * c], [0.0, 0.0, 1.0]])
    V = np.array([[-tr * s, c, 0.0], [tr * c, s, 0.0], [1.0, 0.0, 1.0]])
    return G, V


def _upper(cov: NDArray[np.float64]) -> tuple[float, float, float, float, float, float]:
    """(P11, P12, P13, P22, P23, P33) of a (3, 3) covariance (symmetrised)."""
    (a, b, c), (d, e, f), (g, h, i) = np.asarray(cov, dtype=float).tolist()
    return a, 0.5 * (b + d), 0.5 * (c + g), e, 0.5 * (f + h), i


def _full(upper: tuple[float, ...]) -> NDArray[np.float64]:
    """The (3, 3) matrix of an upper triangle from :func:`_upper`."""
    p11, p12, p13, p22, p23, p33 = upper
    return np.array([[p11, p12, p13], [p12, p22, p23], [p13, p23, p33]])


def _pos_residual(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    return np.asarray(a, dtype=float) - np.asarray(b, dtype=float)


def _state_residual(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    d = np.asarray(a, dtype=float) - np.asarray(b, dtype=float)
    d[2] = wrap_angle(d[2])
    return d


def _state_mean(sigmas: NDArray[np.float64], weights: NDArray[np.float64]) -> NDArray[np.float64]:
    """Weighted mean of sigma points with a circular mean for the heading."""
    x = np.dot(weights, sigmas[:, 0])
    y = np.dot(weights, sigmas[:, 1])
    th = math.atan2(np.dot(weights, np.sin(sigmas[:, 2])), np.dot(weights, np.cos(sigmas[:, 2])))
    return np.array([x, y, th])


class PoseEstimator:
    """Pose estimate of one robot from odometry and optional position fixes.

    Parameters
    ----------
    initial_pose : (x, y, theta)
    initial_cov : (3, 3) array or float
        Initial covariance (a float is a variance on every component).
    odometry_noise : OdometryNoise
        The noise model of the robot's odometry; its ``covariance`` is the motion noise M.
    fix_rate : float
        Position fixes per second (0 = none).
    fix_std : float
        Standard deviation of each fix coordinate (m).
    rng : numpy Generator, int seed or None
        Stream for the fix noise.
    kind : {"ekf", "ukf", "odometry"}
        "odometry" is dead reckoning: fixes are ignored, the covariance still propagates.

    Notes
    -----
    EKF prediction (Thrun et al. 2005, Table 7.2 with the odometry model):
    ``mu = g(mu, u)``, ``Sigma = G Sigma G^T + V M V^T``. Fix update with ``H = [I_2 0]``,
    ``R = fix_std^2 I_2``; the heading is wrapped to [-pi, pi) after every step. The
    prediction and the fix update (Joseph form, as filterpy's
    ``ExtendedKalmanFilter.update``) are evaluated in closed form by the kernel, the team
    driver's code (:func:`rmipp.sim.physics.kernel.ekf_predict`, :func:`~rmipp.sim.physics.
    kernel.ekf_fix`), equal to filterpy's matrix products to rounding.
    """

    def __init__(
        self,
        initial_pose: ArrayLike,
        initial_cov: ArrayLike | float = 1e-6,
        *,
        odometry_noise: OdometryNoise | None = None,
        fix_rate: float = 0.0,
        fix_std: float = 1.0,
        rng: np.random.Generator | int | None = None,
        kind: Literal["ekf", "ukf", "odometry"] = "ekf",
    ) -> None:
        pose = np.asarray(initial_pose, dtype=float)
        if pose.shape != (3,) or not np.all(np.isfinite(pose)):
            raise ValueError(f"initial_pose must be three finite numbers, got {initial_pose!r}")
        cov = np.asarray(initial_cov, dtype=float)
        if cov.ndim == 0:
            cov = np.eye(3) * float(cov)
        if cov.shape != (3, 3) or not np.all(np.isfinite(cov)) or not np.allclose(cov, cov.T):
            raise ValueError(f"initial_cov must be a symmetric (3, 3) matrix, got {initial_cov!r}")
        if np.min(np.linalg.eigvalsh(cov)) < 0:
            raise ValueError("initial_cov must be positive semi-definite")
        if kind not in ("ekf", "ukf", "odometry"):
            raise ValueError(f"kind must be 'ekf', 'ukf' or 'odometry', got {kind!r}")
        if not (math.isfinite(fix_rate) and fix_rate >= 0.0):
            raise ValueError(f"fix_rate must be a finite number >= 0 (Hz), got {fix_rate!r}")
        if not (math.isfinite(fix_std) and fix_std > 0.0):
            raise ValueError(f"fix_std must be a finite number > 0 (m), got {fix_std!r}")
        if odometry_noise is None:
            odometry_noise = OdometryNoise()
        if not isinstance(odometry_noise, OdometryNoise):
            raise ValueError(f"odometry_noise must be OdometryNoise, got {odometry_noise!r}")
        self.kind = kind
        self.odometry_noise = odometry_noise
        self.fix_rate = float(fix_rate)
        self.fix_std = float(fix_std)
        self.rng = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
        self._fixes = 0
        self._next_fix = 0
        self._R = np.eye(2) * self.fix_std**2
        pose = pose.copy()
        pose[2] = wrap_angle(pose[2])
        if kind == "ukf":
            points = MerweScaledSigmaPoints(
                3, alpha=0.1, beta=2.0, kappa=0.0, subtract=_state_residual
            )
            ukf = UnscentedKalmanFilter(
                dim_x=3,
                dim_z=2,
                dt=1.0,
                hx=lambda x: x[:2],
                fx=lambda x, dt, inc: inc.apply(x),
                points=points,
                x_mean_fn=_state_mean,
                residual_x=_state_residual,
                residual_z=_pos_residual,
            )
            ukf.x = pose
            ukf.P = cov.copy()
            ukf.R = self._R
            self._filter = ukf
        # EKF and dead reckoning: mean and covariance as plain floats
        self._mean = (float(pose[0]), float(pose[1]), float(pose[2]))
        self._cov = _upper(cov)

    @property
    def pose(self) -> NDArray[np.float64]:
        """Current estimate (x, y, theta)."""
        return np.array(self.pose_values())

    def pose_values(self) -> tuple[float, float, float]:
        """Current estimate as plain floats ``(x, y, theta)``."""
        if self.kind == "ukf":
            x, y, th = self._filter.x.tolist()
            return x, y, th
        return self._mean

    @property
    def covariance(self) -> NDArray[np.float64]:
        """Current covariance (3, 3)."""
        if self.kind == "ukf":
            return np.asarray(self._filter.P, dtype=float).copy()
        return _full(self._cov)

    @property
    def next_fix(self) -> int:
        """Index k of the next position fix (due at ``k / fix_rate`` s, see :meth:`maybe_fix`)."""
        return self._next_fix

    def filter_values(
        self,
    ) -> tuple[tuple[float, float, float], tuple[float, float, float, float, float, float]]:
        """Mean ``(x, y, theta)`` and covariance upper triangle ``(P11, P12, P13, P22, P23,
        P33)`` as plain floats (EKF and dead reckoning; what :meth:`predict_values` updates)."""
        if self.kind == "ukf":
            raise ValueError("filter_values is for kind 'ekf' or 'odometry', not 'ukf'")
        return self._mean, self._cov

    def set_filter_values(
        self,
        mean: tuple[float, float, float],
        cov: tuple[float, float, float, float, float, float],
        next_fix: int | None = None,
        fixes: int | None = None,
    ) -> None:
        """Set the state returned by :meth:`filter_values` and, given, the index of the next
        fix and the count of fixes used (no validation: the team driver's own)."""
        if self.kind == "ukf":
            raise ValueError("set_filter_values is for kind 'ekf' or 'odometry', not 'ukf'")
        self._mean, self._cov = mean, cov
        if next_fix is not None:
            self._next_fix = int(next_fix)
        if fixes is not None:
            self._fixes = int(fixes)

    @property
    def fixes_used(self) -> int:
        """Number of position fixes incorporated so far."""
        return self._fixes if self.kind != "odometry" else 0

    def predict(self, increment: OdometryIncrement) -> None:
        """Propagate the estimate with one odometry increment."""
        if not isinstance(increment, OdometryIncrement):
            raise ValueError(f"increment must be an OdometryIncrement, got {increment!r}")
        self.predict_values(
            increment.rot1, increment.trans, increment.rot2, increment.d_left, increment.d_right
        )

    def predict_values(
        self, rot1: float, trans: float, rot2: float, d_left: float = 0.0, d_right: float = 0.0
    ) -> None:
        """:meth:`predict` with the increment's fields as plain floats (no validation).

        The EKF prediction is filterpy's ``ExtendedKalmanFilter.predict`` (``x = g(x, u)``,
        ``P = F P F^T + Q`` with ``F = G`` and ``Q = V M V^T``, Thrun et al. 2005, Table 7.2)
        written out on plain floats with the sparsity of G and V
        (:func:`rmipp.sim.physics.kernel.ekf_predict`, the team driver's code). The result
        equals the matrix expression to rounding (the summation order differs).
        """
        if self.kind == "ukf":
            f = self._filter
            increment = OdometryIncrement(rot1, trans, rot2, d_left, d_right)
            M = self.odometry_noise.covariance(increment)
            _, V = motion_jacobians(self.pose, increment)
            f.Q = V @ M @ V.T
            f.predict(inc=increment)
            f.x[2] = wrap_angle(f.x[2])
            return
        m = self.odometry_noise.covariance_values(rot1, trans, rot2, d_left, d_right)
        inc = (float(rot1), float(trans), float(rot2))
        out = kernel.ekf_predict(*self._mean, *self._cov, *inc, *m)
        self._mean, self._cov = out[:3], out[3:]

    def update_fix(self, z: ArrayLike) -> None:
        """Correct with one position fix z = (x, y) (no-op for ``kind="odometry"``)."""
        z = np.asarray(z, dtype=float)
        if z.shape != (2,) or not (math.isfinite(z[0]) and math.isfinite(z[1])):
            raise ValueError(f"a fix must be two finite numbers (x, y), got {z!r}")
        if self.kind == "odometry":
            return
        self._fixes += 1
        if self.kind == "ukf":
            f = self._filter
            f.update(z)
            f.x[2] = wrap_angle(f.x[2])
            return
        self._mean, self._cov = self.fix_values(self._mean, self._cov, z[0], z[1])

    def fix_values(
        self,
        mean: tuple[float, float, float],
        cov: tuple[float, float, float, float, float, float],
        zx: float,
        zy: float,
    ) -> tuple[tuple[float, float, float], tuple[float, float, float, float, float, float]]:
        """The EKF posterior ``(mean, cov)`` (as :meth:`filter_values`) of a prior and a fix
        ``(zx, zy)`` (:func:`rmipp.sim.physics.kernel.ekf_fix`, the heading wrapped)."""
        out = kernel.ekf_fix(*mean, *cov, float(zx), float(zy), self.fix_std * self.fix_std)
        return out[:3], out[3:]

    def maybe_fix(self, true_pose: ArrayLike, t: float) -> NDArray[np.float64] | None:
        """Take a fix if one is due at time ``t`` (fix k is due at ``k / fix_rate``).

        The fix is the true position plus Gaussian noise of ``fix_std``; returns it, or None
        when no fix is due (or the rate is 0). At most one fix per call: fixes missed by a
        slow caller are skipped. Dead reckoning draws and discards fixes, so the random
        streams stay aligned across estimator kinds.
        """
        if self.fix_rate <= 0.0 or t * self.fix_rate + 1e-9 < self._next_fix:
            return None
        self._next_fix = math.floor(t * self.fix_rate + 1e-9) + 1
        n0, n1 = self.rng.standard_normal(2).tolist()
        z = np.array(
            [float(true_pose[0]) + self.fix_std * n0, float(true_pose[1]) + self.fix_std * n1]
        )
        self.update_fix(z)
        return z
