"""Log marginal likelihood of the SE Gaussian process and maximum-likelihood hyperparameters.

The likelihood of the paper's GP model (section II-B, kernel eq. 3) with its analytic gradient,
and the bounded L-BFGS-B fit with warm start and random restarts that every robot runs on its
own readings (Algorithm 1, line 11) before the resilient consensus on the result.

References
----------
C. E. Rasmussen and C. K. I. Williams, *Gaussian Processes for Machine Learning*, MIT Press,
2006: eq. 2.30 (log marginal likelihood), eq. 5.9 (its gradient), section 5.4.1 (fitting).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.linalg import LinAlgError, lapack
from scipy.optimize import OptimizeResult, minimize

from rmipp.planning.gp import (
    _LOG_2PI,
    DEFAULT_NOISE,
    Hyperparameters,
    _data,
    _points,
    _robust_cholesky,
    _sqdist,
)

__all__ = [
    "DEFAULT_BOUNDS",
    "FitResult",
    "fit_hyperparameters",
    "log_marginal_likelihood",
]

# The fit logs under the GP module's name, as it did before the likelihood had its own module.
logger = logging.getLogger("rmipp.planning.gp")

#: Default search box of :func:`fit_hyperparameters`, natural units (standard deviations and
#: metres). It comfortably contains fields with s_k in 0.1-10 and l_k in 0.1-50 m while keeping
#: the optimiser away from degenerate corners (zero noise, length scales of kilometres).
DEFAULT_BOUNDS: Mapping[str, tuple[float, float]] = {
    "signal": (1e-2, 1e2),
    "length": (2e-2, 2e2),
    "noise": (1e-4, 1e1),
}

_SCREEN_FTOL = 1e-3  # L-BFGS-B relative-reduction tolerance while screening restarts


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
