"""Maximum-likelihood hyperparameters of the SE Gaussian process.

The bounded fit with warm start and random restarts that every robot runs on its own readings
(Algorithm 1, line 11) before the resilient consensus on the result. All starts run in lockstep
(:func:`rmipp.planning.likelihood.optimiser.maximise_lockstep`, projected Newton with the
analytic Hessian of :mod:`rmipp.planning.likelihood.evaluation`). A fit that ends on a bound of
the search box (or on the plateau of length scales too short to correlate any two readings) is
restarted from the prior and from a length scale read off the data's variogram, and reported.

References
----------
C. E. Rasmussen and C. K. I. Williams, *Gaussian Processes for Machine Learning*, MIT Press,
2006: section 5.4.1 (fitting by maximum likelihood).
N. Cressie, *Statistics for Spatial Data*, revised ed., Wiley, 1993: section 2.4 (the empirical
semivariogram).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rmipp.planning.gp import DEFAULT_NOISE, Hyperparameters, _points, _sqdist
from rmipp.planning.likelihood.evaluation import Factorised, derivatives, factorise_many
from rmipp.planning.likelihood.optimiser import Outcome, Status, maximise_lockstep

__all__ = ["DEFAULT_BOUNDS", "FitResult", "fit_hyperparameters", "variogram_length"]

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

#: A length scale below this fraction of the closest spacing of two readings leaves every
#: off-diagonal kernel entry below exp(-32) = 1e-14 of s^2: the likelihood no longer depends on
#: it (a plateau as good as the lower bound).
_PLATEAU_SPACING = 1.0 / 8.0
_ON_BOUND_TOL = 1e-9  # in log units
#: The random restarts are screened on a subset of the readings (every k-th one) of
#: ``max(SCREEN_MIN_POINTS, n // SCREEN_DIVISOR)`` points when that is at most half of them;
#: only their distinct end points go on to the full data, with the warm start.
SCREEN_MIN_POINTS = 20
SCREEN_DIVISOR = 3
_SCREEN_OPTIONS = {"gtol": 1e-4, "ftol": 1e-7, "merge_radius": 0.05, "converged_radius": 0.2}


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
        Whether the best start converged: its projected gradient, or the increase a Newton step
        predicts, is negligible (:func:`.optimiser.maximise_lockstep`).
    n_restarts : int
        Number of random restarts run in addition to the warm start.
    message : str
        How the best start ended, or why the fit fell back.
    fallback : bool
        True when the fit could not run and ``hyper`` is the prior.
    on_bound : bool
        True when the estimate lies on a bound of the search box, or its length scale is below
        1/8 of the closest spacing of two readings (a plateau where the likelihood no longer
        depends on it), even after the restarts from the prior and the data's scale. Such an
        estimate is where the box stopped the search, not a maximum of the likelihood.
    """

    hyper: Hyperparameters
    log_likelihood: float
    converged: bool
    n_restarts: int
    message: str
    fallback: bool
    on_bound: bool = False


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


def variogram_length(d2: NDArray[np.float64], y: NDArray[np.float64], noise: float,
                     bins: int = 30) -> float | None:
    """Length scale read off the empirical semivariogram of the readings (Cressie 1993, 2.4).

    For the SE kernel with noise, gamma(h) = noise^2 + s^2 (1 - exp(-h^2 / (2 l^2))), which
    crosses noise^2 + (1 - exp(-1/2)) s^2 at h = l. The empirical gamma (half the mean squared
    difference of the readings, in ``bins`` distance classes up to half the largest distance)
    is interpolated linearly to that level, with s^2 = var(y) - noise^2. Returns half the
    largest distance when gamma never reaches it, None when the readings cannot tell (fewer than
    two distinct points, or no variance above the noise).
    """
    dist = np.sqrt(d2)
    reach = 0.5 * float(np.max(dist))
    sill = float(np.var(y)) - noise**2
    if reach <= 0.0 or sill <= 0.0:
        return None
    pairs = (d2 > 0.0) & (dist <= reach)
    semivariance = 0.5 * np.subtract.outer(y, y) ** 2
    edges = np.linspace(0.0, reach, bins + 1)
    total, _ = np.histogram(dist[pairs], edges, weights=semivariance[pairs])
    count, _ = np.histogram(dist[pairs], edges)
    centres = 0.5 * (edges[1:] + edges[:-1])
    level = noise**2 + (1.0 - math.exp(-0.5)) * sill
    h_prev, g_prev = 0.0, noise**2
    for h, t, c in zip(centres.tolist(), total.tolist(), count.tolist(), strict=True):
        if c == 0:
            continue
        g = t / c
        if g >= level:
            return h_prev + (h - h_prev) * (level - g_prev) / max(g - g_prev, 1e-300)
        h_prev, g_prev = h, g
    return reach


def _on_bound(theta: NDArray[np.float64], log_box: NDArray[np.float64],
              spacing: float) -> bool:
    """Whether ``theta`` (log units) lies on a bound or on the short-length plateau."""
    at_bound = (theta <= log_box[:, 0] + _ON_BOUND_TOL) | (theta >= log_box[:, 1] - _ON_BOUND_TOL)
    return bool(np.any(at_bound)) or math.exp(theta[1]) < _PLATEAU_SPACING * spacing


class _Objective:
    """The log marginal likelihood over log-hyperparameters, for :func:`maximise_lockstep`."""

    def __init__(self, d2: NDArray[np.float64], y: NDArray[np.float64], noise: float,
                 fit_noise: bool) -> None:
        self.d2, self.y, self.noise, self.fit_noise = d2, y, noise, fit_noise

    def natural(self, theta: NDArray[np.float64]) -> NDArray[np.float64]:
        nat = np.exp(np.atleast_2d(theta))
        if not self.fit_noise:
            nat = np.column_stack((nat, np.full(nat.shape[0], self.noise)))
        return nat

    def values(self, theta: NDArray[np.float64]) -> tuple[NDArray[np.float64], list]:
        facs = factorise_many(self.d2, self.y, self.natural(theta))
        return np.array([-math.inf if f is None else f.value for f in facs]), facs

    def derivatives(self, fac: Factorised) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        grad, hess = derivatives(fac, self.d2, self.y, fit_noise=self.fit_noise, hessian=True)
        assert hess is not None
        return grad, hess


def _best(outcomes: Sequence[Outcome]) -> Outcome | None:
    finite = [o for o in outcomes if o.status is not Status.FAILED and math.isfinite(o.value)]
    return max(finite, key=lambda o: o.value) if finite else None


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
    prior: Hyperparameters | None = None,
) -> FitResult:
    """Maximum-likelihood hyperparameters of the zero-mean SE GP (R&W section 5.4.1).

    Maximises the log marginal likelihood over the log-hyperparameters inside finite bounds by
    projected Newton steps with its analytic gradient and Hessian, every start in lockstep. The
    first start is ``initial`` (the previous estimate: a warm start), clipped into the bounds;
    ``restarts`` more starts are drawn log-uniformly within the bounds from ``seed``. If the best
    estimate lies on a bound (see :attr:`FitResult.on_bound`), the fit is run again from
    ``prior`` and from the data's scale (signal from the variance of ``y``, length from its
    variogram, :func:`variogram_length`), and the best of all starts is returned.

    Parameters
    ----------
    x : array_like, shape (n, 2)
    y : array_like, shape (n,)
    initial : Hyperparameters, optional
        Warm start; ``Hyperparameters(1.0, 1.0, DEFAULT_NOISE)`` if omitted. Its noise is kept
        fixed unless ``fit_noise``.
    bounds : mapping, optional
        ``{"signal": (lo, hi), "length": (lo, hi), "noise": (lo, hi)}`` in natural units; missing
        keys take :data:`DEFAULT_BOUNDS` (signal 0.01-100, length 0.02-200 m, noise 1e-4-10).
    restarts : int
        Random restarts in addition to the warm start (like scikit-learn's
        ``n_restarts_optimizer``).
    seed : int, Generator or None
        Source of the restart points (``restarts`` log-uniform draws, nothing else).
    fit_noise : bool
        Also estimate the noise standard deviation.
    min_points : int
        Fewer observations than this make the fit fall back.
    prior : Hyperparameters, optional
        Where to restart a fit that ended on a bound; ``initial`` if omitted.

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
    log_box = np.log(np.array([box[name] for name in names]))

    px = _points(x, "X")
    vy = np.asarray(y, dtype=float).ravel()
    if vy.shape[0] != px.shape[0]:
        raise ValueError(f"y has {vy.shape[0]} values for {px.shape[0]} points: expected equal")
    if px.shape[0] < max(int(min_points), 1):
        return _fallback(initial, f"{px.shape[0]} observations, fewer than {min_points}")
    if not (np.all(np.isfinite(px)) and np.all(np.isfinite(vy))):
        return _fallback(initial, "non-finite observations")

    d2 = _sqdist(px, px)
    n = px.shape[0]
    objective = _Objective(d2, vy, initial.noise, fit_noise)
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    starts = [np.log(np.array([getattr(initial, name) for name in names]))]
    for _ in range(restarts):
        starts.append(rng.uniform(log_box[:, 0], log_box[:, 1]))

    def run(points: list[NDArray[np.float64]], obj: _Objective = objective,
            **tolerances: float) -> list[Outcome]:
        return maximise_lockstep(np.array(points), log_box[:, 0], log_box[:, 1],
                                 obj.values, obj.derivatives, **tolerances)

    screen = max(SCREEN_MIN_POINTS, n // SCREEN_DIVISOR)
    if restarts and 2 * screen <= n:
        sub = np.round(np.linspace(0.0, n - 1.0, screen)).astype(np.intp)
        coarse = _Objective(d2[np.ix_(sub, sub)], vy[sub], initial.noise, fit_noise)
        # The warm start is screened too, so that restarts heading for its optimum merge into
        # it; on the full data it starts again from where it started.
        screened = run(starts, coarse, **_SCREEN_OPTIONS)
        starts = starts[:1] + [o.point for o in screened[1:]
                               if o.status not in (Status.MERGED, Status.FAILED)]
    outcomes = run(starts)
    best = _best(outcomes)
    if best is None:
        return _fallback(initial, "every optimiser start failed (singular covariance)")
    positive = d2[d2 > 0.0]
    spacing = math.sqrt(float(positive.min())) if positive.size else math.inf
    on_bound = _on_bound(best.point, log_box, spacing)
    rescued = ""
    if on_bound:
        extra = _rescue_starts(prior or initial, names, d2, vy, initial.noise)
        outcomes += run(extra)
        best = _best(outcomes)
        assert best is not None
        on_bound = _on_bound(best.point, log_box, spacing)
        rescued = (f"; restarted from the prior and the data's scale: "
                   f"{'still' if on_bound else 'no longer'} on a bound")
        logger.info("GP fit ended on a bound; restarted from the prior and the data's scale, "
                    "now %s", "still on a bound" if on_bound else "inside the box")
    signal, length, noise = objective.natural(best.point)[0].tolist()
    hyper = Hyperparameters(signal, length, noise)
    converged = best.status is Status.CONVERGED
    message = f"{best.status.value} after {best.steps} steps{rescued}"
    if not converged:
        logger.info("GP fit: best start did not converge: %s", message)
    return FitResult(hyper, best.value, converged, restarts, message, False, on_bound)


def _rescue_starts(prior: Hyperparameters, names: list[str], d2: NDArray[np.float64],
                   y: NDArray[np.float64], noise: float) -> list[NDArray[np.float64]]:
    """Starts for a fit that ended on a bound: the prior and the data's own scale."""
    starts = [np.log(np.array([getattr(prior, name) for name in names]))]
    var = float(np.var(y))
    length = variogram_length(d2, y, noise)
    if length is not None and var > 0.0:
        signal = math.sqrt(max(var - noise**2, 0.01 * var))
        scale = {"signal": signal, "length": length, "noise": noise}
        starts.append(np.log(np.array([scale[name] for name in names])))
    return starts
