"""The information of whole paths: the set functions the budgeted planner maximises.

A robot senses at every cell its path passes (the mission reads at every planned cell), so a
path is worth the information of its set of cells. Both criteria start from a prior
covariance S over all N cells with the measurement noise on the diagonal (the covariance of
the readings), as :mod:`rmipp.planning.information` does, and keep the covariance of the
readings given the sensed set A, ``C = S_VV|A``, current by rank-one updates.

``"mi"``: Krause, Singh and Guestrin's (2008) mutual information between the sensed cells
and the rest of the world, F(A) = I(Y_A; Y_{V \\ A}). Adding a set B gains (chain rule of
entropy, Krause 2008 eq. 5 for a set at once)

    F(A + B) - F(A) = H(Y_B | Y_A) - H(Y_B | Y_{V \\ (A + B)})
                    = 0.5 log det C_BB + 0.5 log det Q_BB,

with Q = inv(S_UU) the precision of the unsensed cells U = V \\ A, since
S_BB|U\\B = inv(Q_BB); for one cell it is Krause's ``0.5 log(sigma^2(y | A) /
sigma^2(y | V \\ (A + y)))``. F is not monotone: once A holds a good part of V, sensing
more lowers it (Krause 2008 section 4), so it stops rewarding coverage in a densely sensed
world.

``"variance"``: the reduction of the total predictive variance over the target cells T (the
free cells), ``G(A) = sum_{v in T} Var(y_v) - Var(y_v | Y_A)``, the A-optimal (average
variance) design criterion (Krause 2008 section 2 lists it; Das and Kempe, "Algorithms for
subset selection in linear regression", STOC 2008, for when it is submodular). Adding B gains

    G(A + B) - G(A) = trace(inv(C_BB) C_BT C_TB),

monotone and, for the squared exponential kernel, close to submodular; it measures what the
map's expected squared error loses, so it is the default of the budgeted planner.

:class:`PathInformation` is written here, not taken from :mod:`rmipp.planning.information`
(whose greedy state is private and being rewritten); its single-cell MI gains are tested
against :func:`rmipp.planning.information.information_gains` and both criteria's set gains
against their definitions computed by direct solves (tests/planning/test_planners_information.py).

References
----------
A. Krause, A. Singh, C. Guestrin, "Near-optimal sensor placements in Gaussian processes",
JMLR 9:235-284, 2008.
A. Das, D. Kempe, "Algorithms for subset selection in linear regression", STOC 2008.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.linalg import blas, lapack, solve_triangular

__all__ = ["CRITERIA", "PathInformation"]

#: The criteria :class:`PathInformation` knows.
CRITERIA = ("mi", "variance")

logger = logging.getLogger(__name__)

#: Relative jitters tried in turn when a block is not numerically positive definite.
_JITTERS = (0.0, 1e-10, 1e-8, 1e-6, 1e-4)
_FLOOR = 1e-300


def _precision(sigma: NDArray[np.float64]) -> NDArray[np.float64] | None:
    chol, info = lapack.dpotrf(sigma, lower=1, clean=1)
    if info != 0:
        return None
    inv, info = lapack.dpotri(chol, lower=1)
    if info != 0:
        return None
    return np.asfortranarray(inv + np.tril(inv, -1).T)


class PathInformation:
    """The information of a growing sensed set, with gains of whole legs (module doc).

    Parameters
    ----------
    covariance : array_like, shape (N, N)
        Prior covariance of the readings over all cells (noise on the diagonal); symmetric
        positive definite (a jitter up to 1e-4 of the mean variance is added if it is not
        numerically so).
    sensed : array_like of int, optional
        The cells already sensed (duplicates allowed).
    criterion : {"variance", "mi"}
        The set function (module doc).
    targets : bool mask (N,), optional
        The cells whose variance counts for ``"variance"`` (default: all).

    Notes
    -----
    Memory one N x N matrix (two for ``"mi"``); construction O(N^2 |A| + |A|^3) (plus
    O(|U|^3) for ``"mi"``); :meth:`commit` O(N^2) per new cell; a leg's gain O(|B|^3 + |T|
    |B|^2).
    """

    def __init__(self, covariance: ArrayLike, sensed: ArrayLike | None = None, *,
                 criterion: str = "variance", targets: ArrayLike | None = None) -> None:
        if criterion not in CRITERIA:
            raise ValueError(f"criterion {criterion!r}: expected one of {', '.join(CRITERIA)}")
        sigma = np.asarray(covariance, dtype=float)
        n = sigma.shape[0] if sigma.ndim == 2 else -1
        if sigma.ndim != 2 or sigma.shape != (n, n) or n == 0:
            raise ValueError(f"covariance of shape {sigma.shape}: expected a square (N, N) matrix")
        if not np.all(np.isfinite(sigma)):
            raise ValueError("covariance contains NaN or infinite values: expected finite")
        self.n = n
        self.criterion = criterion
        self.targets = (np.ones(n, dtype=bool) if targets is None
                        else np.asarray(targets, dtype=bool).reshape(-1))
        if self.targets.shape != (n,):
            raise ValueError(f"targets mask of shape {self.targets.shape}: expected ({n},)")
        self.sensed = np.zeros(n, dtype=bool)
        if sensed is not None:
            idx = np.asarray(sensed, dtype=np.intp).reshape(-1)
            if idx.size and (idx.min() < 0 or idx.max() >= n):
                raise ValueError(f"sensed cells must lie in [0, {n}), got {idx.min()}..{idx.max()}")
            self.sensed[idx] = True
        scale = float(np.mean(np.diag(sigma)))
        if not scale > 0.0:
            raise ValueError(f"covariance diagonal mean {scale:g}: expected positive variances")
        self.scale = scale
        for eps in _JITTERS:
            mat = sigma + eps * scale * np.eye(n) if eps else sigma
            if self._build(mat):
                if eps:
                    logger.debug("covariance jittered by %.3g of its mean variance", eps)
                return
        raise ValueError("covariance is not positive definite even with a jitter of 1e-4 of "
                         "its mean variance")

    def _build(self, sigma: NDArray[np.float64]) -> bool:
        a = np.flatnonzero(self.sensed)
        u = np.flatnonzero(~self.sensed)
        self.prec = None
        if self.criterion == "mi":
            prec = np.zeros((self.n, self.n), order="F")
            if u.size:
                inner = _precision(np.asfortranarray(sigma[np.ix_(u, u)]))
                if inner is None:
                    return False
                prec[np.ix_(u, u)] = inner
            self.prec = prec
        cond = np.array(sigma, order="F", copy=True)
        if a.size:
            chol, info = lapack.dpotrf(np.asfortranarray(sigma[np.ix_(a, a)]), lower=1, clean=1)
            if info != 0:
                return False
            w = solve_triangular(chol, sigma[a, :], lower=True, check_finite=False)
            cond -= w.T @ w
            cond[a, :] = 0.0
            cond[:, a] = 0.0
        self.cond = np.asfortranarray(cond)
        self._gains: NDArray[np.float64] | None = None
        if self.criterion == "variance":
            self._column_norms()
        return True

    def _column_norms(self) -> None:
        """``colsq[j] = sum over targets t of C_tj^2`` (the single gains' numerators)."""
        self.colsq = np.einsum("i,ij,ij->j", self.targets.astype(float), self.cond, self.cond)

    # ------------------------------------------------------------------ queries
    def gains(self) -> NDArray[np.float64]:
        """Gain of sensing each cell alone next, shape (N,); -inf where sensed (read-only,
        kept until the next :meth:`commit`)."""
        if self._gains is None:
            self._gains = self._single_gains()
            self._gains.setflags(write=False)
        return self._gains

    def _single_gains(self) -> NDArray[np.float64]:
        out = np.full(self.n, -np.inf)
        u = ~self.sensed
        diag = np.maximum(np.diag(self.cond)[u], _FLOOR)
        if self.criterion == "mi":
            out[u] = 0.5 * (np.log(diag) + np.log(np.maximum(np.diag(self.prec)[u], _FLOOR)))
        else:
            out[u] = self.colsq[u] / diag
        return out

    def new_cells(self, cells: ArrayLike) -> NDArray[np.intp]:
        """The distinct cells of ``cells`` not yet sensed, in order of first appearance."""
        idx = np.asarray(cells, dtype=np.intp).reshape(-1)
        _, first = np.unique(idx, return_index=True)
        idx = idx[np.sort(first)]
        return idx[~self.sensed[idx]]

    def gain(self, cells: ArrayLike) -> float:
        """The criterion's increase for B the unsensed cells of ``cells`` (0 for none)."""
        return float(self.gain_many([cells])[0])

    def gain_many(self, legs: Sequence[ArrayLike]) -> NDArray[np.float64]:
        """:meth:`gain` of several cell sets at once (batched factorisations)."""
        sets = [self.new_cells(c) for c in legs]
        width = max((len(s) for s in sets), default=0)
        out = np.zeros(len(sets))
        if width == 0:
            return out
        pad = np.zeros((len(sets), width), dtype=np.intp)
        real = np.zeros((len(sets), width), dtype=bool)
        for i, s in enumerate(sets):
            pad[i, : len(s)] = s
            real[i, : len(s)] = True
        both = real[:, :, None] & real[:, None, :]
        eye = np.broadcast_to(np.eye(width, dtype=bool), both.shape) & ~both
        block = np.where(both, self.cond[pad[:, :, None], pad[:, None, :]], 0.0)
        block[eye] = 1.0  # padded rows are the identity
        if self.criterion == "mi":
            for mat in (block, np.where(both, self.prec[pad[:, :, None], pad[:, None, :]], 0.0)):
                mat[eye] = 1.0  # log det unchanged
                sign, logdet = np.linalg.slogdet(mat)
                out += 0.5 * np.where(sign > 0, logdet, np.log(_FLOOR))
            return out
        # rows of C (symmetric) for every cell of every set, target columns only, padding zero
        cross = self.cond.T[pad] * (real[:, :, None] * self.targets[None, None, :])
        moment = cross @ cross.transpose(0, 2, 1)  # C_BT C_TB, (K, w, w)
        return np.trace(np.linalg.solve(block, moment), axis1=1, axis2=2)

    # ------------------------------------------------------------------ updates
    def commit(self, cells: ArrayLike) -> float:
        """Add the unsensed cells B of ``cells`` to A; returns their gain.

        One block update per call (Schur complements, Krause 2008 section 5 for one cell):
        the covariance given A + B is ``C - C_B inv(C_BB) C_B^T`` and (``"mi"``) the
        precision of U - B is ``Q - Q_B inv(Q_BB) Q_B^T``.
        """
        new = self.new_cells(cells)
        if new.size == 0:
            return 0.0
        w, logdet_c = _whiten(self.cond, new)
        total = 0.0
        if self.criterion == "variance":
            total = float(np.einsum("ij,ij->", w[:, self.targets], w[:, self.targets]))
        if self.prec is not None:
            wq, logdet_q = _whiten(self.prec, new)
            total = 0.5 * (logdet_c + logdet_q)
            self.prec = _downdate(self.prec, wq)
            self.prec[new, :] = 0.0
            self.prec[:, new] = 0.0
        if self.criterion == "variance":
            # sum_t (C_tj - (W^T W)_tj)^2 = colsq_j - 2 sum_i W_ij (W_T C_T)_ij
            #                                + sum_i W_ij (W_T W_T^T W)_ij,  W_T = W's targets
            w_t = w * self.targets
            cross = w_t @ self.cond
            self.colsq += np.einsum("ij,ij->j", w, (w_t @ w_t.T) @ w - 2.0 * cross)
        self.cond = _downdate(self.cond, w)
        self.cond[new, :] = 0.0
        self.cond[:, new] = 0.0
        self.sensed[new] = True
        self._gains = None
        if self.criterion == "variance":
            self.colsq[new] = 0.0
        return total


def _downdate(mat: NDArray[np.float64], w: NDArray[np.float64]) -> NDArray[np.float64]:
    """``mat - w^T w`` in place (one BLAS rank-k update of the Fortran-ordered matrix)."""
    wt = np.asfortranarray(w.T)
    return blas.dgemm(-1.0, wt, wt, beta=1.0, c=mat, trans_b=1, overwrite_c=1)


def _whiten(mat: NDArray[np.float64], cells: NDArray[np.intp]) -> tuple[NDArray, float]:
    """``W = inv(L) M_B^T`` with ``L L^T = M_BB`` (so ``W^T W = M_B inv(M_BB) M_B^T``) and
    log det M_BB; a jitter of up to 1e-4 of the block's mean diagonal if it is not numerically
    positive definite."""
    block = mat[np.ix_(cells, cells)]
    scale = max(float(np.mean(np.diag(block))), _FLOOR)
    for eps in _JITTERS:
        chol, info = lapack.dpotrf(block + eps * scale * np.eye(len(cells)), lower=1, clean=1)
        if info == 0:
            w = solve_triangular(chol, mat[:, cells].T, lower=True, check_finite=False)
            return w, 2.0 * float(np.log(np.diag(chol)).sum())
    raise ValueError("a block of the conditional covariance is not positive definite")
