"""Zero-mean Gaussian-process regression with a squared exponential kernel.

Implements the model of the paper's section II-B: the posterior mean and variance (eqs. 1-2)
under the squared exponential covariance (eq. 3), the log marginal likelihood with its analytic
gradient, and maximum-likelihood fitting of the hyperparameters that the robots later agree on
by resilient consensus.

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
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.linalg import LinAlgError, lapack, solve_triangular
from scipy.optimize import OptimizeResult, minimize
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

#: Default search box of :func:`fit_hyperparameters`, natural units (standard deviations and
#: metres). It comfortably contains fields with s_k in 0.1-10 and l_k in 0.1-50 m while keeping
#: the optimiser away from degenerate corners (zero noise, length scales of kilometres).
DEFAULT_BOUNDS: Mapping[str, tuple[float, float]] = {
    "signal": (1e-2, 1e2),
    "length": (2e-2, 2e2),
    "noise": (1e-4, 1e1),
}

_LOG_2PI = math.log(2.0 * math.pi)
_MAX_JITTER = 1e-4  # relative to the mean diagonal of the matrix being factorised
_SCREEN_FTOL = 1e-3  # L-BFGS-B relative-reduction tolerance while screening restarts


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


@dataclass(frozen=True)
class FitResult:
    """Outcome of :func:`fit_hyperparameters`.

    Attributes
    ----------
    hyper : Hyperparameters
        The estimate (the ``initial`` prior when ``fallback`` is True).
    log_likelihood : float
        Log marginal likelihood at ``hyper`` (NaN when it cannot be evaluated).
    converged : bool
        Whether L-BFGS-B reported success for the best start, or its projected gradient is
        below 1e-5 max(1, |log likelihood|) (a line search can fail at an optimum).
    n_restarts : int
        Number of random restarts run in addition to the warm start.
    message : str
        The optimiser's message for the best start, or why the fit fell back.
    fallback : bool
        True when the fit could not run and ``hyper`` is the prior.
    """

    hyper: Hyperparameters
    log_likelihood: float
    converged: bool
    n_restarts: int
    message: str
    fallback: bool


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


# --------------------------------------------------------------------------- likelihood


def _lml_from_sqdist(
    d2: NDArray[np.float64],
    y: NDArray[np.float64],
    signal: float,
    length: float,
    noise: float,
    gradient: bool,
    fit_noise: bool,
) -> tuple[float, NDArray[np.float64] | None]:
    """Log marginal likelihood and gradient w.r.t. log-hyperparameters from squared distances.

    One kernel evaluation and one Cholesky factorisation per call; the gradient reuses the
    factor. Raises LinAlgError if K is not positive definite even with jitter.
    """
    n = y.shape[0]
    # ke = s^2 exp(-d2 / (2 l^2)), computed in one buffer.
    ke = d2 * (-0.5 / length**2)
    ke += 2.0 * math.log(signal)
    np.exp(ke, out=ke)
    m = ke * d2 if gradient else None  # l^2 dK/dlog(l) = ke * d2
    k = ke  # ke is not needed any more: turn it into K = ke + noise^2 I in place
    k.flat[:: n + 1] += noise**2
    chol, jitter = _robust_cholesky(k)
    diag_var = noise**2 + jitter  # K = ke + diag_var I exactly as factorised
    # alpha = K^{-1} y by two triangular solves (R&W Algorithm 2.1, lines 2-3).
    alpha, info = lapack.dpotrs(chol, y, lower=1)
    if info != 0:
        raise LinAlgError(f"potrs failed with info={info}")
    y_alpha = float(y @ alpha)
    lml = -0.5 * y_alpha - float(np.log(np.diag(chol)).sum()) - 0.5 * n * _LOG_2PI
    if not gradient:
        return lml, None
    # R&W eq. 5.9: d lml / d theta_j = 0.5 tr((alpha alpha^T - K^{-1}) dK/dtheta_j). The trace
    # needs K^{-1}: its lower triangle comes from the same factor (LAPACK potri), never from
    # inverting K directly. The upper triangle of ``chol`` is zero, so is that of ``kinv``.
    kinv, info = lapack.dpotri(chol, lower=1)
    if info != 0:
        raise LinAlgError(f"potri failed with info={info}")
    tr_kinv = float(np.trace(kinv))
    a_a = float(alpha @ alpha)
    # log s: dK = 2 ke = 2 (K - diag_var I), so the trace terms need only y^T alpha, |alpha|^2
    # and tr(K^{-1}).
    grad_signal = y_alpha - diag_var * a_a - n + diag_var * tr_kinv
    # log l: dK = m / l^2; m is symmetric with a zero diagonal, so
    # tr(K^{-1} m) = 2 sum(tril(K^{-1}) * m).
    assert m is not None
    tr_kinv_m = 2.0 * float(np.vdot(kinv, m))
    grad_length = 0.5 * (float(alpha @ (m @ alpha)) - tr_kinv_m) / length**2
    grads = [grad_signal, grad_length]
    if fit_noise:
        grads.append(noise**2 * (a_a - tr_kinv))  # dK = 2 noise^2 I
    return lml, np.array(grads)


def log_marginal_likelihood(
    x: ArrayLike,
    y: ArrayLike,
    hyper: Hyperparameters,
    *,
    gradient: bool = False,
    fit_noise: bool = True,
) -> float | tuple[float, NDArray[np.float64]]:
    """Log marginal likelihood of the zero-mean SE GP (R&W eq. 2.30), optionally with gradient.

    log p(y | X) = -1/2 y^T K^{-1} y - sum(log diag L) - n/2 log(2 pi), K = K_AA + noise^2 I,
    with log det K = 2 sum(log diag L) from the Cholesky factor L.

    Parameters
    ----------
    x : array_like, shape (n, 2)
    y : array_like, shape (n,)
    hyper : Hyperparameters
    gradient : bool
        Also return the gradient (R&W eq. 5.9) with respect to
        ``(log signal, log length[, log noise])``.
    fit_noise : bool
        Whether the gradient includes the log-noise component (length 3) or not (length 2).

    Returns
    -------
    float, or (float, ndarray)
    """
    px, vy = _data(x, y)
    if px.shape[0] == 0:
        return (0.0, np.zeros(3 if fit_noise else 2)) if gradient else 0.0
    d2 = _sqdist(px, px)
    lml, grad = _lml_from_sqdist(
        d2, vy, hyper.signal, hyper.length, hyper.noise, gradient, fit_noise
    )
    if gradient:
        return lml, grad  # type: ignore[return-value]
    return lml


# --------------------------------------------------------------------------- fitting


def _resolve_bounds(
    bounds: Mapping[str, tuple[float, float]] | None,
) -> dict[str, tuple[float, float]]:
    merged = dict(DEFAULT_BOUNDS)
    if bounds is not None:
        for key, pair in bounds.items():
            if key not in merged:
                raise ValueError(
                    f"bounds key {key!r}: expected one of 'signal', 'length', 'noise'"
                )
            lo, hi = (float(v) for v in pair)
            if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 < lo <= hi):
                raise ValueError(
                    f"bounds[{key!r}]={pair!r}: expected finite 0 < low <= high"
                )
            merged[key] = (lo, hi)
    return merged


def _fallback(initial: Hyperparameters, reason: str, lml: float = math.nan) -> FitResult:
    logger.warning("GP hyperparameter fit fell back to the prior %s: %s", initial, reason)
    return FitResult(initial, lml, False, 0, reason, True)


def fit_hyperparameters(
    x: ArrayLike,
    y: ArrayLike,
    *,
    initial: Hyperparameters | None = None,
    bounds: Mapping[str, tuple[float, float]] | None = None,
    restarts: int = 3,
    seed: int | np.random.Generator | None = None,
    fit_noise: bool = False,
    min_points: int = 5,
) -> FitResult:
    """Maximum-likelihood hyperparameters of the zero-mean SE GP (R&W section 5.4.1).

    Maximises :func:`log_marginal_likelihood` with L-BFGS-B over the log-hyperparameters inside
    finite bounds, using the analytic gradient (R&W eq. 5.9). The first start is ``initial``
    (the previous estimate: a warm start), clipped into the bounds; ``restarts`` more starts are
    drawn log-uniformly within the bounds from ``seed``. Every start is first run with a loose
    tolerance; the best one is then polished with L-BFGS-B's default tolerance.

    Parameters
    ----------
    x : array_like, shape (n, 2)
    y : array_like, shape (n,)
    initial : Hyperparameters, optional
        Warm start and prior; ``Hyperparameters(1.0, 1.0, DEFAULT_NOISE)`` if omitted. Its noise
        is kept fixed unless ``fit_noise``.
    bounds : mapping, optional
        ``{"signal": (lo, hi), "length": (lo, hi), "noise": (lo, hi)}`` in natural units; missing
        keys take :data:`DEFAULT_BOUNDS` (signal 0.01-100, length 0.02-200 m, noise 1e-4-10).
    restarts : int
        Random restarts in addition to the warm start (like scikit-learn's
        ``n_restarts_optimizer``).
    seed : int, Generator or None
        Source of the restart points.
    fit_noise : bool
        Also estimate the noise standard deviation.
    min_points : int
        Fewer observations than this make the fit fall back.

    Returns
    -------
    FitResult
        A fit that cannot run (too few points, non-finite data, every start failing) returns
        ``initial`` with ``fallback=True`` and logs a warning instead of raising, so that a
        mission never stops on an early, unreliable estimate.
    """
    if initial is None:
        initial = Hyperparameters(1.0, 1.0, DEFAULT_NOISE)
    if int(restarts) != restarts or restarts < 0:
        raise ValueError(f"restarts={restarts!r}: expected a non-negative integer")
    restarts = int(restarts)
    box = _resolve_bounds(bounds)
    names = ["signal", "length", "noise"] if fit_noise else ["signal", "length"]
    log_bounds = np.log(np.array([box[name] for name in names]))

    px = _points(x, "X")
    vy = np.asarray(y, dtype=float).ravel()
    if vy.shape[0] != px.shape[0]:
        raise ValueError(f"y has {vy.shape[0]} values for {px.shape[0]} points: expected equal")
    if px.shape[0] < max(int(min_points), 1):
        return _fallback(initial, f"{px.shape[0]} observations, fewer than {min_points}")
    if not (np.all(np.isfinite(px)) and np.all(np.isfinite(vy))):
        return _fallback(initial, "non-finite observations")

    d2 = _sqdist(px, px)
    fixed_noise = initial.noise

    def unpack(theta: NDArray[np.float64]) -> tuple[float, float, float]:
        p = np.exp(theta)
        return float(p[0]), float(p[1]), float(p[2]) if fit_noise else fixed_noise

    def objective(theta: NDArray[np.float64]) -> tuple[float, NDArray[np.float64]]:
        try:
            lml, grad = _lml_from_sqdist(d2, vy, *unpack(theta), True, fit_noise)
        except LinAlgError:
            return 1e25, np.zeros_like(theta)
        if not math.isfinite(lml) or grad is None or not np.all(np.isfinite(grad)):
            return 1e25, np.zeros_like(theta)
        return -lml, -grad

    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    warm = np.log(np.array([getattr(initial, name) for name in names]))
    starts = [np.clip(warm, log_bounds[:, 0], log_bounds[:, 1])]
    for _ in range(restarts):
        starts.append(rng.uniform(log_bounds[:, 0], log_bounds[:, 1]))

    box_list = [tuple(b) for b in log_bounds]
    # Screen every start with a loose tolerance, then polish the best one to L-BFGS-B's default
    # tolerance: the same optimum as running every start to convergence, with about half the
    # likelihood evaluations when there are restarts.
    screen_options = {"ftol": _SCREEN_FTOL} if restarts else {}
    best = None
    for start in starts:
        res = minimize(
            objective, start, jac=True, method="L-BFGS-B", bounds=box_list, options=screen_options
        )
        if res.fun >= 1e25 or not math.isfinite(res.fun):
            continue
        if best is None or res.fun < best.fun:
            best = res
    if best is not None and screen_options:
        polished = minimize(objective, best.x, jac=True, method="L-BFGS-B", bounds=box_list)
        if math.isfinite(polished.fun) and polished.fun <= best.fun:
            best = polished
    if best is None:
        return _fallback(initial, "every optimiser start failed (singular covariance)")
    signal, length, noise = unpack(best.x)
    hyper = Hyperparameters(signal, length, noise)
    message = best.message if isinstance(best.message, str) else str(best.message)
    converged = bool(best.success) or _stationary(best, log_bounds)
    if not converged:
        logger.info("GP fit: best start did not converge: %s", message)
    return FitResult(hyper, float(-best.fun), converged, restarts, message, False)


def _stationary(res: OptimizeResult, log_bounds: NDArray[np.float64]) -> bool:
    """Projected gradient below 1e-5 max(1, |f|): an optimum even if the line search failed.

    L-BFGS-B can end with an "abnormal" line search when started at an optimum, because f no
    longer decreases at machine precision.
    """
    grad = np.asarray(res.jac, dtype=float)
    x = np.asarray(res.x, dtype=float)
    at_low = (x <= log_bounds[:, 0] + 1e-12) & (grad > 0.0)
    at_high = (x >= log_bounds[:, 1] - 1e-12) & (grad < 0.0)
    projected = np.where(at_low | at_high, 0.0, grad)
    return bool(np.max(np.abs(projected)) <= 1e-5 * max(1.0, abs(float(res.fun))))
