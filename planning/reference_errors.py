"""Readings of the paper's errors beside |mu - f|: against a reference GP, signed, centralised.

The paper (Section IV) scores err(y) as "the absolute error between the predicted and actual
value of the Gaussian Process mean at every location". The project's err(y) reads "actual" as
the true field, ``mean |mu_robot - f|``. Three other readings, each a function here:

* :func:`err_mean_reference`: "actual" as the GP mean the robot *would* have with the reference
  hyperparameters, from the **same readings**: ``mean_c |mu_robot(c) - mu_ref(c)|`` over the
  cells ``c`` of interest, where both means condition on the robot's own data (paper eq. 1) and
  differ only in ``(s_k, l_k)`` (the noise is the robot's own, which it does not learn). It
  isolates what the learned hyperparameters, i.e. consensus, do to the map, and is zero when the
  robot's ``(s_k, l_k)`` are the reference's.
* :func:`hyperparameter_bias`: the signed errors ``s_k - s_ref`` and ``l_k - l_ref``, whose run
  averages show a drift (the attacker shortening NR's length scale) that the absolute errors
  hide.
* :func:`centralised_gp`: the GP of all honest robots' readings and the pilot readings, its
  hyperparameters fitted to them: the map a team without attackers or radio limits could
  share (the baseline of :mod:`rmipp.planning.fusion`, here computed for every run).

References
----------
Rasmussen & Williams, *Gaussian Processes for Machine Learning*, 2006, eq. 2.25 (posterior
mean), section 5.4.1 (maximum-likelihood hyperparameters).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from rmipp.planning.gp import GPPosterior, Hyperparameters, condition, fit_hyperparameters

__all__ = ["centralised_gp", "err_mean_reference", "hyperparameter_bias"]


def err_mean_reference(
    x: ArrayLike,
    y: ArrayLike,
    hyper: Hyperparameters,
    reference_signal: float,
    reference_length: float,
    cells: ArrayLike,
) -> float:
    """``mean_c |mu(c | x, y; hyper) - mu(c | x, y; reference)|`` over ``cells``.

    Parameters
    ----------
    x, y : the robot's readings, (k, 2) positions as it tagged them and (k,) values.
    hyper : the robot's hyperparameters; its noise is used for both means.
    reference_signal, reference_length : the reference ``(s_k, l_k)`` (the drawn ones of a GP
        field, the full-field fit of a raster).
    cells : (N, 2) the locations of interest (the free cell centres).

    Returns
    -------
    float
        0 when ``(hyper.signal, hyper.length)`` equal the reference (the same posterior).
    """
    reference = hyper.replace(signal=reference_signal, length=reference_length)
    pts = np.asarray(cells, dtype=float)
    mu = condition(x, y, hyper).mean(pts)
    mu_ref = mu if reference == hyper else condition(x, y, reference).mean(pts)
    return float(np.mean(np.abs(mu - mu_ref)))


def hyperparameter_bias(
    hyper: Hyperparameters, reference_signal: float, reference_length: float
) -> tuple[float, float]:
    """The signed errors ``(s_k - s_ref, l_k - l_ref)``; their absolute values are the paper's
    err(s_k) and err(l_k)."""
    return float(hyper.signal - reference_signal), float(hyper.length - reference_length)


def centralised_gp(
    x: ArrayLike,
    y: ArrayLike,
    start: Hyperparameters,
    *,
    fit_noise: bool,
    rng: np.random.Generator,
) -> tuple[GPPosterior, Hyperparameters]:
    """The GP of the pooled readings ``(x, y)``, hyperparameters fitted by maximum likelihood
    from ``start`` without restarts (R&W 5.4.1), and the fitted hyperparameters.

    Parameters
    ----------
    x, y : every honest robot's readings and the pilot readings, stacked.
    start : where the fit starts (its noise is kept unless ``fit_noise``).
    fit_noise : also fit the noise level.
    rng : the fit's random stream (used only by restarts; given for a reproducible call).
    """
    fit = fit_hyperparameters(x, y, initial=start, restarts=0, fit_noise=fit_noise, seed=rng)
    return condition(x, y, fit.hyper), fit.hyper
