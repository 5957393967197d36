"""How well a map predicts the truth: MAE, RMSE, SMSE and NLPD over a set of locations.

One definition for every map the project scores (a robot's own map, a fused map, the centralised
baseline), following Rasmussen & Williams (2006), section 2.5:

- ``mae``: mean absolute error of the predictive mean, the paper's err(y) (Section IV);
- ``rmse``: root mean squared error of the predictive mean;
- ``smse``: standardised MSE, the MSE divided by the variance of the true values, so that
  predicting the truth's own mean everywhere scores 1 and a perfect map 0;
- ``nlpd``: mean negative log predictive density of the true values under independent Gaussian
  marginals N(mean, var) at every location,
  ``0.5 log(2 pi var) + (truth - mean)^2 / (2 var)``, averaged.

The truth here is the latent field (no sensor noise), so ``var`` is the latent posterior variance;
it is floored at :data:`VARIANCE_FLOOR` so that a map that claims certainty where it is wrong
scores a large, finite NLPD rather than infinity.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
from numpy.typing import ArrayLike

__all__ = ["VARIANCE_FLOOR", "MapScores", "map_scores"]

#: Smallest predictive variance used in the NLPD (in the field's squared units).
VARIANCE_FLOOR = 1e-9


@dataclass(frozen=True)
class MapScores:
    """Scores of one map against the truth (see the module docstring for each)."""

    mae: float
    rmse: float
    smse: float
    nlpd: float

    def as_dict(self, suffix: str = "") -> dict[str, float]:
        """The scores by name, each with ``suffix`` appended (``"_fused"`` -> ``rmse_fused``)."""
        return {f"{k}{suffix}": v for k, v in asdict(self).items()}


def map_scores(mean: ArrayLike, var: ArrayLike, truth: ArrayLike) -> MapScores:
    """Score the predictive marginals N(``mean``, ``var``) against ``truth``.

    Parameters
    ----------
    mean, var, truth : array_like, shape (k,)
        Predictive means and latent variances of the map, and the true field, at k locations.

    Returns
    -------
    MapScores

    Raises
    ------
    ValueError
        On mismatched or empty inputs, non-finite values or negative variances.
    """
    mean = np.asarray(mean, dtype=float).ravel()
    var = np.asarray(var, dtype=float).ravel()
    truth = np.asarray(truth, dtype=float).ravel()
    if not (mean.shape == var.shape == truth.shape):
        raise ValueError(
            f"mean, var and truth must have one shape, got {mean.shape}, {var.shape}, "
            f"{truth.shape}"
        )
    if mean.size == 0:
        raise ValueError("cannot score a map on zero locations")
    for name, values in (("mean", mean), ("var", var), ("truth", truth)):
        if not np.all(np.isfinite(values)):
            raise ValueError(f"{name} holds non-finite values")
    if np.any(var < 0):
        raise ValueError(f"var must be non-negative, got a minimum of {float(var.min())}")
    err = mean - truth
    mse = float(np.mean(err**2))
    spread = float(np.var(truth))
    v = np.maximum(var, VARIANCE_FLOOR)
    nlpd = float(np.mean(0.5 * np.log(2.0 * math.pi * v) + err**2 / (2.0 * v)))
    return MapScores(
        mae=float(np.mean(np.abs(err))),
        rmse=math.sqrt(mse),
        smse=mse / spread if spread > 0 else math.inf,
        nlpd=nlpd,
    )
