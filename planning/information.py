"""Greedy mutual-information sensing locations (Krause, Singh and Guestrin 2008).

The paper's planner (Section III-D) picks, for each robot, the location q of highest mutual
information (paper eq. 4) in the area it explores, given what is already sensed. This module
works on a prior covariance matrix over all N locations V (the caller builds it from the robot's
hyperparameters on the grid cell centres, with measurement noise on the diagonal if wanted).

Gains are reported as the mutual-information increase in nats,

    gain(y) = MI(A + y) - MI(A) = H(y | A) - H(y | V \\ (A + y))
            = 0.5 * log( sigma^2(y | A) / sigma^2(y | V \\ (A + y)) ),

Krause et al. 2008, eq. (6) / Algorithm 1, line 3 (the log of their ratio delta_y). Positions
that are not candidates, or already sensed, get ``-inf``.

References
----------
A. Krause, A. Singh, C. Guestrin, "Near-optimal sensor placements in Gaussian processes: theory,
efficient algorithms and empirical studies", JMLR 9:235-284, 2008.
"""

from __future__ import annotations

import heapq
import logging
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.linalg import blas, lapack, solve_triangular

__all__ = [
    "Selection",
    "greedy_mi",
    "information_gains",
    "lazy_greedy_mi",
    "naive_greedy_mi",
]

logger = logging.getLogger(__name__)

_TIE_RTOL = 1e-10  # gains within this (relative to max(1, |best|)) count as tied
_MAX_JITTER = 1e-4  # relative to the mean diagonal


@dataclass(frozen=True, eq=False)
class Selection:
    """Result of a greedy selection.

    Attributes
    ----------
    indices : ndarray of int, shape (k,)
        Picked locations, in picking order. Shorter than requested when candidates ran out.
    gains : ndarray of float, shape (k,)
        Mutual-information gain (nats) of each pick when it was picked.
    """

    indices: NDArray[np.intp]
    gains: NDArray[np.float64]


# --------------------------------------------------------------------------- inputs


def _factor(k: NDArray[np.float64]) -> NDArray[np.float64] | None:
    """Lower Cholesky factor (zero upper triangle, Fortran order) or None if not PD.

    ``k`` is a symmetric C-order block the caller owns (a fancy-indexed copy): its transpose is
    the same matrix in Fortran order, factorised in place without the transposing copy LAPACK
    would otherwise need; ``k`` is overwritten.
    """
    chol, info = lapack.dpotrf(k.T, lower=1, clean=1, overwrite_a=1)
    return chol if info == 0 else None


def _validate(covariance: ArrayLike, check: bool = True) -> NDArray[np.float64]:
    """Check shape, finiteness and symmetry; returns the matrix (symmetrised if needed).

    With ``check=False`` only the shape is checked: for matrices the code built itself,
    finite and exactly symmetric by construction (an SE kernel of the cell centres).
    """
    sigma = np.asarray(covariance, dtype=float)
    if sigma.ndim != 2 or sigma.shape[0] != sigma.shape[1]:
        raise ValueError(f"covariance of shape {sigma.shape}: expected a square (N, N) matrix")
    if not check:
        return sigma
    if not np.all(np.isfinite(sigma)):
        raise ValueError("covariance contains NaN or infinite values: expected finite")
    if sigma.shape[0] == 0:
        return sigma
    scale = float(np.mean(np.diag(sigma)))
    if scale <= 0.0:
        raise ValueError(f"covariance diagonal mean {scale}: expected positive variances")
    if np.array_equal(sigma, sigma.T):  # the common case, without the temporaries below
        return sigma
    asym = float(np.max(np.abs(sigma - sigma.T)))
    if asym > 1e-8 * max(scale, float(np.max(np.abs(sigma)))):
        raise ValueError(f"covariance is not symmetric (max |S - S^T| = {asym:.3g})")
    if asym > 0.0:
        sigma = 0.5 * (sigma + sigma.T)
    return sigma


def _jittered(sigma: NDArray[np.float64], eps: float) -> NDArray[np.float64]:
    out = sigma.copy()
    out.flat[:: out.shape[0] + 1] += eps * float(np.mean(np.diag(sigma)))
    return out


def _jitter_levels() -> list[float]:
    """Relative jitters tried in turn: none, then 1e-10, 1e-9, ..., 1e-4 of the mean variance."""
    return [0.0, *(10.0**e for e in range(-10, -3))]


def _index_set(values: ArrayLike | None, n: int, name: str) -> NDArray[np.bool_]:
    """Boolean mask (n,) from a mask or an index array (duplicates allowed)."""
    mask = np.zeros(n, dtype=bool)
    if values is None:
        return mask
    arr = np.asarray(values)
    if arr.dtype == bool:
        if arr.shape != (n,):
            raise ValueError(f"{name} mask of shape {arr.shape}: expected ({n},)")
        return arr.copy()
    arr = arr.ravel()
    if arr.size == 0:
        return mask
    if not np.issubdtype(arr.dtype, np.integer):
        if not np.all(np.isfinite(arr)) or not np.all(arr == np.round(arr)):
            raise ValueError(f"{name} {arr!r}: expected integer indices or a boolean mask")
        arr = arr.astype(np.intp)
    bad = arr[(arr < 0) | (arr >= n)]
    if bad.size:
        raise ValueError(f"{name} index {int(bad[0])} out of range: expected 0 <= i < {n}")
    mask[arr] = True
    return mask


def _inputs(
    covariance: ArrayLike, candidates: ArrayLike | None, sensed: ArrayLike | None,
    check: bool = True,
) -> tuple[NDArray[np.float64], NDArray[np.bool_], NDArray[np.bool_]]:
    sigma = _validate(covariance, check)
    n = sigma.shape[0]
    cand = np.ones(n, dtype=bool) if candidates is None else _index_set(candidates, n, "candidates")
    sens = _index_set(sensed, n, "sensed")
    return sigma, cand & ~sens, sens


def _check_k(k: int) -> int:
    if int(k) != k or k < 0:
        raise ValueError(f"k={k!r}: expected a non-negative integer")
    return int(k)


def _pick(gains: NDArray[np.float64]) -> int:
    """Index of the largest gain; near-ties (within _TIE_RTOL) go to the lowest index."""
    best = float(np.max(gains))
    tol = _TIE_RTOL * max(1.0, abs(best))
    return int(np.flatnonzero(gains >= best - tol)[0])


def _log_ratio(var_a: NDArray[np.float64], prec: NDArray[np.float64], floor: float) -> NDArray:
    """0.5 log(sigma^2(y|A) / sigma^2(y|rest)) with sigma^2(y|rest) = 1 / precision."""
    return 0.5 * (np.log(np.maximum(var_a, floor)) + np.log(np.maximum(prec, floor)))


# --------------------------------------------------------------------------- fast state


class _GreedyState:
    """Conditional variances for Krause's greedy step, kept current by rank-one updates.

    ``prec`` is the precision matrix inv(S_UU) of the unsensed set U = V \\ A (compact, indexed
    by position in U; rows and columns of locations moved to A are zeroed), so that
    sigma^2(y | U - y) = 1 / prec[y, y] for every y at once. ``cond`` is the covariance of the
    candidates conditioned on A, S_CC - S_CA inv(S_AA) S_AC (compact, indexed by position in
    the candidate set C). With ``full=False`` only the diagonal of ``prec`` is formed (enough
    for one pick, half the cost) and :meth:`add` is unavailable.

    If a block is not numerically positive definite, a jitter (1e-10 ... 1e-4 of the mean
    variance) is added to the whole diagonal and both blocks are factorised again.
    """

    def __init__(
        self,
        sigma: NDArray[np.float64],
        cand: NDArray[np.bool_],
        sens: NDArray[np.bool_],
        *,
        full: bool = True,
    ) -> None:
        n = sigma.shape[0]
        self.n = n
        self.full = full
        self.floor = 1e-300
        self.cand_idx = np.flatnonzero(cand)
        self.cpos = np.full(n, -1, dtype=np.intp)
        self.cpos[self.cand_idx] = np.arange(self.cand_idx.size)
        self.unsensed = np.flatnonzero(~sens)
        self.upos = np.full(n, -1, dtype=np.intp)
        self.upos[self.unsensed] = np.arange(self.unsensed.size)
        self.alive = cand.copy()  # candidates not yet sensed
        sensed_idx = np.flatnonzero(sens)
        for eps in _jitter_levels():
            mat = _jittered(sigma, eps) if eps else sigma
            if self._build(mat, sensed_idx):
                if eps:
                    logger.debug("covariance jittered by %.3g of its mean variance", eps)
                self.sigma = mat
                return
        raise ValueError(
            f"covariance is not positive definite even with jitter {_MAX_JITTER:g} of the "
            "mean variance"
        )

    def _build(self, sigma: NDArray[np.float64], sensed_idx: NDArray[np.intp]) -> bool:
        u = self.unsensed
        if u.size:
            chol = _factor(sigma[np.ix_(u, u)])
            if chol is None:
                return False
            if self.full:
                # lower triangle of inv(S_UU), the upper one zero as in the factor
                prec, info = lapack.dpotri(chol, lower=1, overwrite_c=1)
                if info != 0:
                    return False
                prec += prec.T  # the full matrix, its diagonal doubled (exactly)
                prec.flat[:: prec.shape[0] + 1] *= 0.5
                self.prec = prec
                self.prec_diag = np.diag(prec)
            else:
                # inv(S_UU) = inv(L)^T inv(L), in place of the factor
                inv_l, info = lapack.dtrtri(chol, lower=1, overwrite_c=1)
                if info != 0:
                    return False
                self.prec_diag = np.einsum("ij,ij->j", inv_l, inv_l)
        else:
            self.prec = np.zeros((0, 0), order="F")
            self.prec_diag = np.zeros(0)
        ci = self.cand_idx
        # S_CC and S_AC in Fortran order as the transposes of their (symmetric) C-order copies
        cond = sigma[np.ix_(ci, ci)].T if self.full else None
        cond_diag = np.diag(sigma)[ci].copy()
        if sensed_idx.size and ci.size:
            chol = _factor(sigma[np.ix_(sensed_idx, sensed_idx)])
            if chol is None:
                return False
            w = solve_triangular(chol, sigma[np.ix_(ci, sensed_idx)].T, lower=True,
                                 overwrite_b=True, check_finite=False)
            cond_diag -= np.einsum("ij,ij->j", w, w)
            if cond is not None:
                cond -= w.T @ w
        self.cond = cond
        self.cond_diag = cond_diag
        return True

    def gains(self) -> NDArray[np.float64]:
        """Gains (N,) for every location, -inf outside the live candidates."""
        out = np.full(self.n, -np.inf)
        ci = self.cand_idx[self.alive[self.cand_idx]]
        out[ci] = _log_ratio(
            self.cond_diag[self.cpos[ci]], self.prec_diag[self.upos[ci]], self.floor
        )
        return out

    def gain(self, y: int) -> float:
        return float(
            _log_ratio(self.cond_diag[self.cpos[y]], self.prec_diag[self.upos[y]], self.floor)
        )

    def add(self, y: int) -> None:
        """Move location y from the unsensed set into A (two rank-one updates, O(N^2))."""
        if not self.full:
            raise RuntimeError("state built with full=False cannot be updated")
        # Precision of U - y (Krause 2008 section 5; block inverse / Schur complement):
        # Q' = Q_{-y,-y} - Q_{-y,y} Q_{y,-y} / Q_yy.
        u = self.upos[y]
        q = self.prec[:, u].copy()
        if q[u] > 0.0:
            self.prec = blas.dger(-1.0 / q[u], q, q, a=self.prec, overwrite_a=1)
        self.prec[u, :] = 0.0
        self.prec[:, u] = 0.0
        self.prec_diag = np.diag(self.prec).copy()
        # Conditioning on one more point: C' = C - c c^T / c_yy (paper eq. 2, one point at a time).
        p = self.cpos[y]
        c = self.cond[:, p].copy()
        if c[p] > 0.0:
            self.cond = blas.dger(-1.0 / c[p], c, c, a=self.cond, overwrite_a=1)
        self.cond[p, :] = 0.0
        self.cond[:, p] = 0.0
        self.cond_diag = np.diag(self.cond).copy()
        self.alive[y] = False


# --------------------------------------------------------------------------- public


def information_gains(
    covariance: ArrayLike,
    *,
    candidates: ArrayLike | None = None,
    sensed: ArrayLike | None = None,
    check: bool = True,
) -> NDArray[np.float64]:
    """Mutual-information gain of sensing each location next (Krause et al. 2008, eq. 6).

    Parameters
    ----------
    covariance : array_like, shape (N, N)
        Prior covariance over all locations V (symmetric positive semi-definite; a tiny jitter
        is added to the diagonal only if it is not numerically positive definite).
    candidates : bool mask (N,) or index array, optional
        Locations that may be picked (e.g. the robot's area); all if omitted.
    sensed : index array (duplicates allowed) or bool mask, optional
        The sensed set A (own measurements and paths planned by earlier robots).
    check : bool
        Check that the covariance is finite and symmetric (default). ``False`` skips both
        passes over the N x N matrix, for a covariance the caller built itself and knows to be
        finite and exactly symmetric (as :func:`~rmipp.planning.gp.se_kernel` returns it).

    Returns
    -------
    ndarray, shape (N,)
        0.5 log(sigma^2(y | A) / sigma^2(y | V \\ (A + y))) in nats; -inf where y is not a
        candidate or already sensed.

    Notes
    -----
    sigma^2(y | V \\ (A + y)) for all y at once is 1 / diag(inv(S_UU)), U = V \\ A, from one
    Cholesky factorisation; sigma^2(y | A) = S_yy - |L_A^{-1} S_Ay|^2 with L_A = chol(S_AA).
    Cost O(|U|^3 + |A|^3 + |A|^2 N).
    """
    sigma, cand, sens = _inputs(covariance, candidates, sensed, check)
    return _GreedyState(sigma, cand, sens, full=False).gains()


def greedy_mi(
    covariance: ArrayLike,
    k: int,
    *,
    candidates: ArrayLike | None = None,
    sensed: ArrayLike | None = None,
) -> Selection:
    """k greedy mutual-information picks (Krause et al. 2008, Algorithm 1).

    Each step picks argmax_y gain(y) (see :func:`information_gains`), ties within a relative
    1e-10 broken by the lowest index, then adds y to the sensed set. Candidates that run out
    end the selection early.

    Parameters
    ----------
    covariance, candidates, sensed
        As in :func:`information_gains`.
    k : int
        Number of picks.

    Returns
    -------
    Selection

    Notes
    -----
    The precision matrix of the unsensed set and the conditional covariance of the candidates
    are factorised once (O(N^3)) and then kept current by rank-one updates, O(N^2) per pick,
    instead of O(N^3) per candidate per pick for the direct computation
    (:func:`naive_greedy_mi`).
    """
    k = _check_k(k)
    sigma, cand, sens = _inputs(covariance, candidates, sensed)
    state = _GreedyState(sigma, cand, sens, full=k > 1)
    picks: list[int] = []
    gains: list[float] = []
    for _ in range(k):
        g = state.gains()
        if not np.any(np.isfinite(g)):
            logger.info("greedy_mi: candidates exhausted after %d picks", len(picks))
            break
        y = _pick(g)
        picks.append(y)
        gains.append(float(g[y]))
        if len(picks) < k:
            state.add(y)
    return Selection(np.array(picks, dtype=np.intp), np.array(gains, dtype=float))


def lazy_greedy_mi(
    covariance: ArrayLike,
    k: int,
    *,
    candidates: ArrayLike | None = None,
    sensed: ArrayLike | None = None,
) -> Selection:
    """k greedy picks with lazy evaluations (Krause et al. 2008, section 5.1).

    Keeps the last computed gain of every candidate in a priority queue as an upper bound and
    re-evaluates only the top entry until a fresh one comes first. This is exact when gains can
    only decrease as A grows (submodularity). Mutual information is only approximately
    submodular (Krause et al. 2008, section 4), so the result may differ from
    :func:`greedy_mi` when some gain increases; they agree when every candidate's gain is
    non-increasing along the greedy sequence. Near-ties resolve to the lowest index as in
    :func:`greedy_mi`.

    Notes
    -----
    The saving is in evaluations; the state is kept current by the same O(N^2) rank-one
    updates as :func:`greedy_mi`, so each lazy evaluation costs O(1).
    """
    k = _check_k(k)
    sigma, cand, sens = _inputs(covariance, candidates, sensed)
    state = _GreedyState(sigma, cand, sens, full=k > 1)
    g0 = state.gains()
    heap = [(-float(g0[i]), int(i), 0) for i in np.flatnonzero(np.isfinite(g0))]
    heapq.heapify(heap)
    picks: list[int] = []
    gains: list[float] = []
    for step in range(k):
        if not heap:
            logger.info("lazy_greedy_mi: candidates exhausted after %d picks", len(picks))
            break
        while heap[0][2] != step:  # refresh stale bounds until a fresh entry is on top
            _, i, _ = heapq.heappop(heap)
            heapq.heappush(heap, (-state.gain(i), i, step))
        best = -heap[0][0]
        tol = _TIE_RTOL * max(1.0, abs(best))
        tied: list[tuple[int, float]] = []
        while heap and -heap[0][0] >= best - tol:  # gather every entry that may be tied
            neg, i, stamp = heapq.heappop(heap)
            if stamp != step:
                heapq.heappush(heap, (-state.gain(i), i, step))
            else:
                tied.append((i, -neg))
        top = max(g for _, g in tied)
        y, gy = min((i, g) for i, g in tied if g >= top - _TIE_RTOL * max(1.0, abs(top)))
        for i, g in tied:
            if i != y:
                heapq.heappush(heap, (-g, i, step))
        picks.append(y)
        gains.append(gy)
        if len(picks) < k:
            state.add(y)
    return Selection(np.array(picks, dtype=np.intp), np.array(gains, dtype=float))


def _naive_gain(sigma: NDArray[np.float64], y: int, sensed: NDArray[np.bool_]) -> float:
    """0.5 log(sigma^2(y|A) / sigma^2(y|V - A - y)) by direct solves (paper eq. 2)."""

    def cond_var(given: NDArray[np.intp]) -> float:
        if given.size == 0:
            return float(sigma[y, y])
        s_gy = sigma[given, y]
        return float(sigma[y, y] - s_gy @ np.linalg.solve(sigma[np.ix_(given, given)], s_gy))

    a = np.flatnonzero(sensed)
    rest = np.flatnonzero(~sensed)
    rest = rest[rest != y]
    return 0.5 * (math.log(max(cond_var(a), 1e-300)) - math.log(max(cond_var(rest), 1e-300)))


def naive_greedy_mi(
    covariance: ArrayLike,
    k: int,
    *,
    candidates: ArrayLike | None = None,
    sensed: ArrayLike | None = None,
) -> Selection:
    """Reference greedy selection: both conditional variances solved directly per candidate.

    Same contract and tie rule as :func:`greedy_mi`; O(k N^4). Kept as the test oracle.
    """
    k = _check_k(k)
    sigma, cand, sens = _inputs(covariance, candidates, sensed)
    # The same (possibly jittered) matrix as the fast methods use.
    sigma = _GreedyState(sigma, cand, sens, full=False).sigma
    n = sigma.shape[0]
    sens = sens.copy()
    picks: list[int] = []
    gains: list[float] = []
    for _ in range(k):
        g = np.full(n, -np.inf)
        for y in np.flatnonzero(cand & ~sens):
            g[y] = _naive_gain(sigma, int(y), sens)
        if not np.any(np.isfinite(g)):
            break
        y = _pick(g)
        picks.append(y)
        gains.append(float(g[y]))
        sens[y] = True
    return Selection(np.array(picks, dtype=np.intp), np.array(gains, dtype=float))
