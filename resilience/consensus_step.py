"""One round of linear consensus and of W-MSR, on every robot and component at once.

* linear consensus (paper eq. 5, ``equ:linear_consen``):
  ``x_i(t+1) = w_ii x_i(t) + sum_j w_ij x_j(t)``;
* W-MSR (LeBlanc et al. 2013; paper Sec. II-C): per component, drop up to ``F`` received values
  strictly larger than ``x_i`` (the largest) and up to ``F`` strictly smaller (the smallest),
  keep everything else (values equal to ``x_i`` included) and average the rest with ``x_i``.

The checks of the inputs live here too; :func:`rmipp.resilience.consensus.run_consensus` runs
the rounds (and re-exports :func:`linear_step` and :func:`wmsr_step`).

References
----------
.. [1] H. J. LeBlanc, H. Zhang, X. Koutsoukos, S. Sundaram, "Resilient asymptotic consensus in
   robust networks", IEEE JSAC 31(4):766-781, 2013. doi:10.1109/JSAC.2013.130413
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["linear_step", "wmsr_step"]


# ----------------------------------------------------------------------------- validation


def _check_values(values: ArrayLike, name: str = "values") -> NDArray[np.float64]:
    arr = np.asarray(values, dtype=float)
    if arr.ndim != 2:
        raise ValueError(
            f"{name} must be a 2-D array (n robots, d components), got shape {arr.shape}; "
            "reshape a scalar state with values[:, None]"
        )
    if arr.shape[0] < 1 or arr.shape[1] < 1:
        raise ValueError(f"{name} must have at least one robot and one component, got {arr.shape}")
    bad = ~np.isfinite(arr)
    if bad.any():
        i, k = np.argwhere(bad)[0]
        raise ValueError(f"{name} must be finite; found {arr[i, k]} at robot {i}, component {k}")
    return arr


def _check_adjacency(adjacency: ArrayLike, n: int, name: str = "adjacency") -> NDArray[np.bool_]:
    arr = np.asarray(adjacency)
    if arr.shape != (n, n):
        raise ValueError(f"{name} must have shape ({n}, {n}) to match the values, got {arr.shape}")
    if arr.dtype != np.bool_:
        if not np.issubdtype(arr.dtype, np.number):
            raise ValueError(f"{name} must be boolean or 0/1, got dtype {arr.dtype}")
        if not np.isin(arr, (0, 1)).all():
            raise ValueError(f"{name} must be boolean or 0/1 entries, got other values")
        arr = arr != 0
    out = arr.copy()
    np.fill_diagonal(out, False)  # the diagonal is ignored (convention)
    return out


def _check_messages(messages: ArrayLike | None, values: NDArray[np.float64]) -> NDArray:
    n, d = values.shape
    if messages is None:
        return np.broadcast_to(values[:, None, :], (n, n, d))
    arr = np.asarray(messages, dtype=float)
    if arr.shape != (n, n, d):
        raise ValueError(
            f"messages must have shape (n, n, d) = ({n}, {n}, {d}) with messages[j, i] the value "
            f"j sent to i, got {arr.shape}"
        )
    if not np.isfinite(arr).all():
        raise ValueError("messages must be finite")
    return arr


def _check_F(F: int, n: int | None = None) -> int:
    if isinstance(F, bool) or not isinstance(F, int | np.integer) or F < 0:
        raise ValueError(f"F must be a non-negative integer, got {F!r}")
    if n is not None and n < 2 * F + 1:
        raise ValueError(
            f"F={F} needs at least 2F+1={2 * F + 1} robots under the F-total model "
            f"(no graph on fewer is ({F + 1}, {F + 1})-robust), got n={n}"
        )
    return int(F)


# ----------------------------------------------------------------------------- one round


def linear_step(
    values: ArrayLike,
    adjacency: ArrayLike,
    *,
    messages: ArrayLike | None = None,
    weights: ArrayLike | None = None,
) -> NDArray[np.float64]:
    """One round of linear consensus (paper eq. 5, ``equ:linear_consen``).

    ``x_i(t+1) = w_ii x_i(t) + sum_{j in N_i^in} w_ij m_ji`` with ``m_ji`` the value ``j``
    sent to ``i`` (its state unless ``messages`` says otherwise).

    Parameters
    ----------
    values : array_like, shape (n, d)
        Current states.
    adjacency : array_like of bool, shape (n, n)
        ``adjacency[j, i]`` True when ``i`` hears ``j`` this round; diagonal ignored.
    messages : array_like, shape (n, n, d), optional
        ``messages[j, i]`` is what ``j`` sent to ``i``; default: every robot sends its state.
    weights : array_like, shape (n, n), optional
        Row-stochastic ``weights[i, j]``: the weight receiver ``i`` gives sender ``j``
        (``weights[i, i]`` its own state). Weight on a sender not heard this round is moved to
        the robot's own state, so each row still sums to one. Default: equal weights,
        ``w_ij = 1 / (1 + |N_i^in|)``.

    Returns
    -------
    ndarray, shape (n, d)
    """
    x = _check_values(values)
    n = x.shape[0]
    heard = _check_adjacency(adjacency, n)
    m = _check_messages(messages, x)
    w_full = None if weights is None else _check_weights(weights, n)
    return _linear(x, heard, m, w_full)


def _check_weights(weights: ArrayLike, n: int) -> NDArray[np.float64]:
    w = np.asarray(weights, dtype=float)
    if w.shape != (n, n):
        raise ValueError(f"weights must have shape ({n}, {n}), got {w.shape}")
    if not np.isfinite(w).all() or (w < 0).any():
        raise ValueError("weights must be finite and non-negative")
    if not np.allclose(w.sum(axis=1), 1.0, rtol=0.0, atol=1e-9):
        raise ValueError(f"weights rows must sum to 1 (row-stochastic), got {w.sum(axis=1)}")
    return w


def _linear(x: NDArray, heard: NDArray, m: NDArray, weights: NDArray | None) -> NDArray:
    """Linear step on validated input (see :func:`linear_step`)."""
    if weights is None:
        w = heard.T.astype(float)  # w[i, j]: receiver i, sender j
        w /= (1.0 + w.sum(axis=1))[:, None]
    else:
        w = np.where(heard.T, weights, 0.0)
        np.fill_diagonal(w, 0.0)
    self_w = 1.0 - w.sum(axis=1)  # weight of senders not heard moves to the robot itself
    # new[i] = self_w[i] x[i] + sum_j w[i, j] m[j, i]
    return self_w[:, None] * x + np.einsum("ij,jid->id", w, m)


def wmsr_step(
    values: ArrayLike,
    adjacency: ArrayLike,
    F: int,
    *,
    messages: ArrayLike | None = None,
) -> NDArray[np.float64]:
    """One round of W-MSR (LeBlanc et al. 2013; paper Sec. II-C), every component on its own.

    Robot ``i`` collects the values received from its in-neighbours. Among those strictly larger
    than its own value it removes the ``F`` largest (all of them if fewer than ``F``); among
    those strictly smaller it removes the ``F`` smallest (all if fewer); values equal to its own
    are kept. It then averages its own value with the ``k`` kept ones, each weight
    ``1 / (1 + k)``. The trimming is done independently per component.

    Parameters
    ----------
    values : array_like, shape (n, d)
        Current states (each robot's own value).
    adjacency : array_like of bool, shape (n, n)
        ``adjacency[j, i]`` True when ``i`` received a value from ``j``; diagonal ignored.
    F : int
        Number of values trimmed on each side.
    messages : array_like, shape (n, n, d), optional
        ``messages[j, i]`` is the value ``j`` sent to ``i`` (a Byzantine robot may send
        different values to different robots; the sliding window passes remembered values).
        Default: every robot sends its own state.

    Returns
    -------
    ndarray, shape (n, d)

    Notes
    -----
    Vectorised over receivers and components: one sort per (receiver, component) row of
    ``n`` received values, O(n^2 d log n) per round.
    """
    x = _check_values(values)
    F = _check_F(F)
    heard = _check_adjacency(adjacency, x.shape[0])
    m = _check_messages(messages, x)
    return _wmsr(x, heard, m, F)


def _rank(keys: NDArray) -> NDArray[np.intp]:
    """Position of every entry in its row when the last axis is sorted ascending."""
    return np.argsort(np.argsort(keys, axis=-1, kind="stable"), axis=-1, kind="stable")


def _wmsr(x: NDArray, heard: NDArray, m: NDArray, F: int) -> NDArray:
    """W-MSR step on validated input (see :func:`wmsr_step`)."""
    return _wmsr_average(x, *_wmsr_kept(x, heard, m, F))


def _wmsr_average(x: NDArray, recv: NDArray, kept: NDArray) -> NDArray:
    """Each robot's own value averaged with the values it kept, equal weights ``1 / (1 + k)``.

    Only the kept values are summed, so huge trimmed values cannot swamp them.
    """
    total = x + np.where(kept, recv, 0.0).sum(axis=-1)
    return total / (1.0 + kept.sum(axis=-1))


def _wmsr_kept(x: NDArray, heard: NDArray, m: NDArray, F: int) -> tuple[NDArray, NDArray]:
    """The values every robot received and which of them W-MSR keeps (LeBlanc et al. 2013).

    Returns ``recv`` and ``kept``, both (receiver i, component k, sender j): ``recv`` is what
    ``j`` sent ``i``, ``kept`` True where ``i`` heard ``j`` and did not trim that value. Among
    equal values on a trimmed side the lower-indexed sender is trimmed first (any choice leaves
    the same multiset, hence the same average).
    """
    n, d = x.shape
    recv = np.moveaxis(m, 0, -1)  # (receiver i, component k, sender j)
    h = np.broadcast_to(heard.T[:, None, :], (n, d, n))
    own = x[:, :, None]
    greater = h & (recv > own)
    less = h & (recv < own)
    # rank among the strictly larger values, largest first, and among the strictly smaller,
    # smallest first; ties in any order (dropping either of two equal values leaves the same
    # multiset).
    rank_hi = _rank(-np.where(greater, recv, -np.inf))
    rank_lo = _rank(np.where(less, recv, np.inf))
    removed = (greater & (rank_hi < F)) | (less & (rank_lo < F))
    return recv, h & ~removed
