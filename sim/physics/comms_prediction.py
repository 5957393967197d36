"""The communication GPs' weights and predictions (paper eq. 7), for every location at once.

:func:`_weights` solves every location's GP in one batched Cholesky solve; :func:`_predict_all`
predicts every pair of a dense map, :func:`_evaluate` the pairs asked of an on-demand one
(:class:`rmipp.sim.physics.comms.CommunicationMap`); :func:`_fit_default_hyper` is the kernel's
warm start.

Vectorisation: the targets of every source are grid cells, so with one kernel all the GP weight
vectors ``alpha_i`` come from one stacked Cholesky solve of (N, m, m). A dense map then predicts
all (i, j) in one (N, N) x (N, N) matrix product with the kernel matrix of the grid (cost
``O(N m^3 + N^3)``, memory N^2); an on-demand map keeps only the weights (N x m) and evaluates
eq. 7 for the pairs asked for (O(m) per pair): the meeting plan and the mission only ask for the
cells robots stand on. The two agree to rounding (about 1e-15).
"""

from __future__ import annotations

import logging
import math

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from rmipp.planning.gp import Hyperparameters

log = logging.getLogger(__name__)

def _fit_default_hyper(spacing: float, extent: float, pings: int) -> Hyperparameters:
    return Hyperparameters(
        signal=0.5, length=max(0.2 * extent, spacing), noise=0.5 / math.sqrt(pings)
    )


def _spacing(pts: NDArray[np.float64]) -> float:
    dist, _ = cKDTree(pts).query(pts, k=2)
    return float(np.median(dist[:, 1]))


def _weights(
    free_pts: NDArray[np.float64],
    local: NDArray[np.int64],
    observations: NDArray[np.float64],
    offsets: NDArray[np.float64],
    hyper: Hyperparameters,
) -> NDArray[np.float64]:
    """alpha_i = K_{A_i A_i}^-1 (z_{A_i} - mu_i) of every source, one batched solve (eq. 7)."""
    _, m = local.shape
    scale = -0.5 / hyper.length**2
    x = free_pts[local]  # (nf, m, 2)
    d2 = np.sum((x[:, :, None, :] - x[:, None, :, :]) ** 2, axis=-1)
    k = hyper.signal**2 * np.exp(d2 * scale)
    k[:, np.arange(m), np.arange(m)] += hyper.noise**2
    chol = np.linalg.cholesky(k)
    resid = (observations - offsets[:, None])[:, :, None]
    # alpha = L^T \ (L \ y), batched
    return np.linalg.solve(np.swapaxes(chol, 1, 2), np.linalg.solve(chol, resid))[:, :, 0]


def _predict_all(
    n: int,
    pts: NDArray[np.float64],
    sources: NDArray[np.int64],
    local: NDArray[np.int64],
    alpha: NDArray[np.float64],
    offsets: NDArray[np.float64],
    hyper: Hyperparameters,
) -> NDArray[np.float64]:
    """Eq. 7 for every source at every free cell: one (nf, nf) x (nf, nf) product; the (n, n)
    matrix of a dense map (rows and columns of blocked cells zero)."""
    free_pts = pts[sources]
    nf, _ = local.shape
    scale = -0.5 / hyper.length**2
    weights = np.zeros((nf, nf))
    np.put_along_axis(weights, local, alpha, axis=1)
    sq = np.sum(free_pts**2, axis=1)
    d2_grid = np.maximum(sq[:, None] + sq[None, :] - 2.0 * free_pts @ free_pts.T, 0.0)
    k_grid = hyper.signal**2 * np.exp(d2_grid * scale)
    pred = weights @ k_grid + offsets[:, None]
    p = np.zeros((n, n))
    p[np.ix_(sources, sources)] = np.clip(pred, 0.0, 1.0)
    return p


def _evaluate(
    centres: NDArray[np.float64],
    sources: NDArray[np.int64],
    targets: NDArray[np.int64],
    weights: NDArray[np.float64],
    offsets: NDArray[np.float64],
    hyper: Hyperparameters,
    rows: NDArray[np.intp],
    cols: NDArray[np.intp],
) -> NDArray[np.float64]:
    """Eq. 7 for the pairs (source row ``rows[k]``, free cell ``cols[k]``) of an on-demand map:
    ``clip(mu_a + sum_t alpha_at k(x_t, x_b), 0, 1)`` over the m pilot targets t of a."""
    x = centres[targets[rows]]  # (k, m, 2)
    d2 = np.sum((x - centres[sources[cols]][:, None, :]) ** 2, axis=-1)
    k = hyper.signal**2 * np.exp(d2 * (-0.5 / hyper.length**2))
    pred = np.einsum("km,km->k", weights[rows], k) + offsets[rows]
    return np.clip(pred, 0.0, 1.0)
