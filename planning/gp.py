"""Zero-mean Gaussian-process regression with a squared exponential kernel.

Implements the model of the paper's section II-B: the posterior mean and variance (eqs. 1-2)
under the squared exponential covariance (eq. 3). The log marginal likelihood with its analytic
gradient and the maximum-likelihood fit of the hyperparameters (which the robots later agree on
by resilient consensus) are in :mod:`rmipp.planning.likelihood`, re-exported here.

References
----------
C. E. Rasmussen and C. K. I. Williams, *Gaussian Processes for Machine Learning*, MIT Press,
2006: Algorithm 2.1 (prediction via Cholesky), eq. 2.30 (log marginal likelihood), eq. 5.9
(its gradient).
"""

from __future__ import annotations

import dataclasses
import logging
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.linalg import LinAlgError, lapack, solve_triangular
from scipy.spatial.distance import cdist

__all__ = [
    "DEFAULT_BOUNDS",
    "DEFAULT_NOISE",
    "FitResult",
    "GPPosterior",
    "Hyperparameters",
    "condition",
    "fit_hyperparameters",
    "log_marginal_likelihood",
    "se_kernel",
    "se_kernel_from_sqdist",
    "squared_distances",
]

logger = logging.getLogger(__name__)

#: Default measurement-noise standard deviation.
DEFAULT_NOISE = 0.1

_LOG_2PI = math.log(2.0 * math.pi)
_MAX_JITTER = 1e-4  # relative to the mean diagonal of the matrix being factorised


@dataclass(frozen=True)
class Hyperparameters:
    """Hyperparameters of the squared exponential GP (paper eq. 3).

    Parameters
    ----------
    signal : float
        Signal standard deviation s_k; the kernel amplitude is ``signal**2``.
    length : float
        Length scale l_k in metres.
    noise : float
        Measurement-noise standard deviation; ``noise**2`` is added to the diagonal of K_AA.
    """

    signal: float
    length: float
    noise: float = DEFAULT_NOISE

    def __post_init__(self) -> None:
        for name in ("signal", "length", "noise"):
            value = getattr(self, name)
            try:
                number = float(value)
            except (TypeError, ValueError):
                raise ValueError(
                    f"Hyperparameters.{name}={value!r}: expected a positive finite number"
                ) from None
            if not math.isfinite(number) or number <= 0.0:
                raise ValueError(
                    f"Hyperparameters.{name}={value!r}: expected a positive finite number"
                )
            object.__setattr__(self, name, number)

    def as_array(self) -> NDArray[np.float64]:
        """Return ``[signal, length, noise]``."""
        return np.array([self.signal, self.length, self.noise])

    @classmethod
    def from_array(cls, values: ArrayLike) -> Hyperparameters:
        """Build from ``[signal, length, noise]`` (the inverse of :meth:`as_array`)."""
        arr = np.asarray(values, dtype=float).ravel()
        if arr.shape != (3,):
            raise ValueError(f"hyperparameter array of shape {arr.shape}: expected (3,)")
        return cls(float(arr[0]), float(arr[1]), float(arr[2]))

    def replace(self, **changes: float) -> Hyperparameters:
        """Return a copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)


# --------------------------------------------------------------------------- helpers


def _points(x: ArrayLike, name: str) -> NDArray[np.float64]:
    arr = np.asarray(x, dtype=float)
    if arr.ndim == 1 and arr.size == 0:
        arr = arr.reshape(0, 2)
    if arr.ndim != 2 or arr.shape[1] < 1:
        raise ValueError(f"{name} of shape {arr.shape}: expected a (k, 2) array of points")
    return arr


def _sqdist(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    if a.shape[1] != b.shape[1]:
        raise ValueError(
            f"point dimensions differ: {a.shape} and {b.shape}; expected the same columns"
        )
    if a.shape[0] == 0 or b.shape[0] == 0:
        return np.zeros((a.shape[0], b.shape[0]))
    # cdist computes sum((u - v)**2) directly: no cancellation, exact zeros on the diagonal.
    return np.maximum(cdist(a, b, "sqeuclidean"), 0.0)


def _check_positive(value: float, name: str) -> float:
    number = float(value)
    if not math.isfinite(number) or number <= 0.0:
        raise ValueError(f"{name}={value!r}: expected a positive finite number")
    return number


def _robust_cholesky(k: NDArray[np.float64]) -> tuple[NDArray[np.float64], float]:
    """Lower Cholesky factor of the symmetric matrix ``k``, adding jitter on failure.

    Tries the matrix as given, then with ``eps * mean(diag)`` added to the diagonal for eps =
    1e-10, 1e-9, ..., 1e-4. Returns ``(L, jitter)`` with a zero upper triangle; raises
    ``LinAlgError`` if every attempt fails. ``k`` is not modified.
    """
    n = k.shape[0]
    if n == 0:
        return np.zeros((0, 0)), 0.0
    scale = float(np.mean(np.diag(k)))
    if not math.isfinite(scale) or scale <= 0.0:
        raise LinAlgError(f"matrix diagonal mean {scale}: expected positive and finite")
    jitter = 0.0
    eps = 1e-10
    while True:
        kk = k
        if jitter:
            kk = k.copy()
            kk.flat[:: n + 1] += jitter
        chol, info = lapack.dpotrf(kk, lower=1, clean=1)
        if info == 0:
            return chol, jitter
        if info < 0:
            raise LinAlgError(f"potrf: illegal argument {-info}")
        if eps > _MAX_JITTER:
            raise LinAlgError(f"covariance not positive definite even with jitter {jitter:.3g}")
        jitter = eps * scale
        eps *= 10.0
        logger.debug("Cholesky failed; retrying with jitter %.3g", jitter)


def se_kernel(
    a: ArrayLike, b: ArrayLike | None, signal: float, length: float
) -> NDArray[np.float64]:
    """Squared exponential covariance between two point sets (paper eq. 3).

    K(u, v) = s_k^2 exp(-|u - v|^2 / (2 l_k^2)).

    Parameters
    ----------
    a : array_like, shape (k, 2)
    b : array_like, shape (l, 2), or None for ``a``
    signal : float
        s_k, the signal standard deviation.
    length : float
        l_k, the length scale in metres.

    Returns
    -------
    ndarray, shape (k, l)
    """
    pa = _points(a, "a")
    pb = pa if b is None else _points(b, "b")
    signal = _check_positive(signal, "signal")
    length = _check_positive(length, "length")
    return se_kernel_from_sqdist(_sqdist(pa, pb), signal, length)


def squared_distances(a: ArrayLike, b: ArrayLike | None = None) -> NDArray[np.float64]:
    """Squared Euclidean distances ``|u - v|^2`` between two point sets, shape (k, l).

    The distances that :func:`se_kernel` evaluates; compute them once and pass them to
    :func:`se_kernel_from_sqdist` when the same points meet many hyperparameters (the grid's
    prior covariance of every robot at every area). Memory and work are quadratic in the
    number of points (k l float64).
    """
    pa = _points(a, "a")
    return _sqdist(pa, pa if b is None else _points(b, "b"))


def se_kernel_from_sqdist(
    d2: NDArray[np.float64], signal: float, length: float
) -> NDArray[np.float64]:
    """:func:`se_kernel` (paper eq. 3) from precomputed squared distances ``d2``.

    K = s_k^2 exp(-d2 / (2 l_k^2)); the same floating-point operations as :func:`se_kernel`,
    so the result is bit for bit the same. ``d2`` is not modified.
    """
    signal = _check_positive(signal, "signal")
    length = _check_positive(length, "length")
    return signal**2 * np.exp(d2 * (-0.5 / length**2))


# --------------------------------------------------------------------------- posterior


class GPPosterior:
    """Zero-mean GP conditioned on noisy observations (paper eqs. 1-2, R&W Algorithm 2.1).

    Build with :func:`condition`. Keeps the Cholesky factor L of K_AA + noise^2 I and
    alpha = (K_AA + noise^2 I)^{-1} y; predictions use triangular solves with L only.
    """

    def __init__(
        self,
        x: NDArray[np.float64],
        y: NDArray[np.float64],
        hyper: Hyperparameters,
        chol: NDArray[np.float64],
        alpha: NDArray[np.float64],
        jitter: float,
    ) -> None:
        self.x = x
        self.y = y
        self.hyper = hyper
        self.chol = chol
        self.alpha = alpha
        self.jitter = jitter

    @property
    def n_observations(self) -> int:
        return int(self.x.shape[0])

    def _cross(self, xs: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        ps = _points(xs, "Xs")
        if self.n_observations and ps.shape[1] != self.x.shape[1]:
            raise ValueError(
                f"Xs has {ps.shape[1]} columns: expected {self.x.shape[1]} like the data"
            )
        h = self.hyper
        k_as = se_kernel(self.x, ps, h.signal, h.length) if self.n_observations else None
        return ps, k_as  # type: ignore[return-value]

    def mean(self, xs: ArrayLike) -> NDArray[np.float64]:
        """Posterior mean at ``xs`` (k, 2) (paper eq. 1 with zero prior mean)."""
        ps, k_as = self._cross(xs)
        if k_as is None:
            return np.zeros(ps.shape[0])
        return k_as.T @ self.alpha

    def variance(self, xs: ArrayLike, *, include_noise: bool = False) -> NDArray[np.float64]:
        """Posterior variance of the latent field at ``xs`` (paper eq. 2), clipped at 0.

        With ``include_noise`` the measurement-noise variance is added (predictive variance of
        a new reading).
        """
        ps, k_as = self._cross(xs)
        var = np.full(ps.shape[0], self.hyper.signal**2)
        if k_as is not None:
            v = solve_triangular(self.chol, k_as, lower=True, check_finite=False)
            var -= np.einsum("ij,ij->j", v, v)
        np.maximum(var, 0.0, out=var)
        if include_noise:
            var += self.hyper.noise**2
        return var

    def predict(
        self, xs: ArrayLike, return_var: bool = True, *, include_noise: bool = False
    ) -> NDArray[np.float64] | tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Posterior mean, and variance if ``return_var``, at ``xs`` (one kernel evaluation)."""
        ps, k_as = self._cross(xs)
        if k_as is None:
            mean = np.zeros(ps.shape[0])
            var = np.full(ps.shape[0], self.hyper.signal**2)
        else:
            mean = k_as.T @ self.alpha
            if not return_var:
                return mean
            v = solve_triangular(self.chol, k_as, lower=True, check_finite=False)
            var = np.maximum(self.hyper.signal**2 - np.einsum("ij,ij->j", v, v), 0.0)
        if not return_var:
            return mean
        if include_noise:
            var = var + self.hyper.noise**2
        return mean, var

    def covariance(self, xs: ArrayLike, *, include_noise: bool = False) -> NDArray[np.float64]:
        """Full posterior covariance of the latent field over ``xs`` (k, k), symmetrised."""
        ps, k_as = self._cross(xs)
        h = self.hyper
        cov = se_kernel(ps, None, h.signal, h.length)
        if k_as is not None:
            v = solve_triangular(self.chol, k_as, lower=True, check_finite=False)
            cov -= v.T @ v
            cov = 0.5 * (cov + cov.T)
        if include_noise:
            cov.flat[:: cov.shape[0] + 1] += h.noise**2
        return cov

    def log_marginal_likelihood(self) -> float:
        """log p(y | X, hyper) of the conditioning data (R&W eq. 2.30)."""
        n = self.n_observations
        if n == 0:
            return 0.0
        return float(
            -0.5 * self.y @ self.alpha - np.log(np.diag(self.chol)).sum() - 0.5 * n * _LOG_2PI
        )


def _data(x: ArrayLike, y: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    px = _points(x, "X")
    vy = np.asarray(y, dtype=float).ravel()
    if vy.shape[0] != px.shape[0]:
        raise ValueError(f"y has {vy.shape[0]} values for {px.shape[0]} points: expected equal")
    if not (np.all(np.isfinite(px)) and np.all(np.isfinite(vy))):
        raise ValueError("X and y contain NaN or infinite values: expected finite data")
    return px, vy


def condition(x: ArrayLike, y: ArrayLike, hyper: Hyperparameters) -> GPPosterior:
    """Condition the zero-mean GP on readings ``y`` at positions ``x`` (paper eqs. 1-2).

    Parameters
    ----------
    x : array_like, shape (n, 2)
        Measurement positions (continuous, e.g. estimated robot poses). May be empty.
    y : array_like, shape (n,)
        Readings.
    hyper : Hyperparameters

    Returns
    -------
    GPPosterior
        With no data it is the prior (zero mean, variance ``signal**2``).

    Notes
    -----
    R&W Algorithm 2.1: L = chol(K + noise^2 I), alpha = L^T \\ (L \\ y); O(n^3) once, then
    O(n k) per mean and O(n^2 k) per variance for k query points. Jitter is added to the diagonal
    only if the factorisation fails.
    """
    px, vy = _data(x, y)
    n = px.shape[0]
    if n == 0:
        return GPPosterior(px, vy, hyper, np.zeros((0, 0)), np.zeros(0), 0.0)
    k = se_kernel(px, None, hyper.signal, hyper.length)
    k.flat[:: n + 1] += hyper.noise**2
    chol, jitter = _robust_cholesky(k)
    alpha = solve_triangular(
        chol.T, solve_triangular(chol, vy, lower=True, check_finite=False), check_finite=False
    )
    return GPPosterior(px, vy, hyper, chol, alpha, jitter)


if TYPE_CHECKING:
    from rmipp.planning.likelihood import (
        DEFAULT_BOUNDS,
        FitResult,
        fit_hyperparameters,
        log_marginal_likelihood,
    )

_REEXPORTED = ("DEFAULT_BOUNDS", "FitResult", "fit_hyperparameters", "log_marginal_likelihood")


def __getattr__(name: str) -> object:
    """The likelihood and the fit live in :mod:`rmipp.planning.likelihood` (which imports this
    module); they are re-exported here, on first use, so that
    ``from rmipp.planning.gp import fit_hyperparameters`` works whichever is imported first."""
    if name in _REEXPORTED:
        from rmipp.planning import likelihood

        return getattr(likelihood, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
