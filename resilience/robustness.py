"""Deterministic (r, s)-robustness of directed graphs.

A digraph on ``n`` nodes is *(r, s)-robust* (LeBlanc, Zhang, Koutsoukos, Sundaram, "Resilient
asymptotic consensus in robust networks", IEEE JSAC 31(4), 2013, Def. 5,
doi:10.1109/JSAC.2013.130413) when for every pair of nonempty, disjoint node sets S1, S2 at least
one of the following holds, where ``X_S^r`` is the set of nodes of S with at least r in-neighbours
outside S:

1. ``|X_S1^r| = |S1|``;
2. ``|X_S2^r| = |S2|``;
3. ``|X_S1^r| + |X_S2^r| >= s``.

An r-robust digraph is an (r, 1)-robust one (LeBlanc 2013, Def. 4). W-MSR resilient consensus
under the F-total model needs (F+1, F+1)-robustness (LeBlanc 2013, Thm. 6), the condition the
paper's meetings aim for.

Orientation follows the project convention: ``adjacency[u, v]`` is true when u's message reaches
v (edge u -> v, v hears u); the diagonal is ignored.
"""

from __future__ import annotations

import functools
import logging

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rmipp.resilience.certificates import anchor_witnesses, small_set_certificates
from rmipp.resilience.milp import (
    degree_certificate,
    degree_conditions,
    milp_violating_pair,
    rs_robust_milp,
)

__all__ = [
    "CERTIFICATE_MIN_NODES",
    "ENUMERATION_MAX_NODES",
    "MAX_NODES",
    "PAIR_LIST_MAX_NODES",
    "ROBUST_CERTIFICATE_MIN_NODES",
    "SPLIT_MIN_NODES",
    "disjoint_subset_pairs",
    "is_rs_robust",
    "max_robustness",
    "pair_count",
    "subset_membership",
    "subset_values",
    "validate_adjacency",
    "validate_rs",
    "violating_pair",
]

log = logging.getLogger(__name__)

#: Largest team size accepted.
MAX_NODES = 20

#: Above this many nodes :func:`is_rs_robust` would use the MILP of :mod:`rmipp.resilience.milp`
#: instead of enumerating all 2**n subsets. Measured here, the enumeration wins up to
#: :data:`MAX_NODES` (n = 20: about 0.3 s a graph; the MILP 0.03 s to tens of seconds, slowest
#: when the graph is robust or nearly so), so it is used throughout.
ENUMERATION_MAX_NODES = MAX_NODES

#: Above this many nodes :func:`violating_pair` does not scan the list of all 3**n / 2 pairs:
#: it takes a degree certificate or the MILP's pair.
PAIR_LIST_MAX_NODES = 14

#: From this many nodes on :func:`is_rs_robust` looks for a cheap violating pair
#: (:func:`rmipp.resilience.certificates.anchor_witnesses`, tens of microseconds a graph) before
#: it enumerates; below, the enumeration is about as cheap (0.005 ms a graph at n = 7).
CERTIFICATE_MIN_NODES = 12

#: From this many nodes on :func:`is_rs_robust` runs the pruned small-set search
#: (:func:`rmipp.resilience.certificates.small_set_certificates`) before the enumeration.
#: Measured on unions of two rounds of a meeting-like matrix: 1.9 against 3.1 ms a graph at
#: 16 nodes, 7.7 against 15.1 at 18, 14.8 against 73.8 at 20.
ROBUST_CERTIFICATE_MIN_NODES = 16

#: Number of float32 entries of one chunk of in-neighbour counts (small chunks stay in cache).
_CHUNK_ENTRIES = 1 << 16
#: From this many nodes on :func:`subset_values` uses split tables instead of a matrix product.
SPLIT_MIN_NODES = 12
#: Subsets times graphs of one chunk of :func:`subset_values` (uint8 counts: 4 MiB).
_SPLIT_CHUNK_ENTRIES = 1 << 22


def pair_count(n: int) -> int:
    """Number of unordered pairs of nonempty disjoint subsets of ``n`` nodes.

    Each node goes to S1, S2 or neither (3**n ways); removing the assignments with S1 or S2
    empty and halving for the order gives ``(3**n - 2**(n+1) + 1) / 2``.
    """
    return (3**n - 2 ** (n + 1) + 1) // 2


@functools.lru_cache(maxsize=32)
def subset_membership(n: int) -> NDArray[np.bool_]:
    """Boolean matrix (2**n, n): row ``mask`` marks the nodes of subset ``mask`` (bit i = node i).

    The returned array is cached and read-only.
    """
    masks = np.arange(1 << n, dtype=np.int64)
    member = ((masks[:, None] >> np.arange(n)) & 1).astype(bool)
    member.setflags(write=False)
    return member


@functools.lru_cache(maxsize=16)
def disjoint_subset_pairs(n: int) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """All unordered pairs of nonempty disjoint subsets of ``n`` nodes, as bitmask arrays.

    Returns ``(first, second)`` with ``first[k] < second[k]`` and ``first[k] & second[k] == 0``;
    there are :func:`pair_count` ``(n)`` of them. Cached, read-only.
    """
    full = (1 << n) - 1
    first: list[int] = []
    second: list[int] = []
    for a in range(1, full):
        rest = full ^ a
        b = rest
        while b:  # every nonempty submask of the complement of a
            if b > a:
                first.append(a)
                second.append(b)
            b = (b - 1) & rest
    out = (np.asarray(first, dtype=np.int64), np.asarray(second, dtype=np.int64))
    for arr in out:
        arr.setflags(write=False)
    return out


def validate_adjacency(adjacency: ArrayLike) -> NDArray[np.bool_]:
    """Return ``adjacency`` as a boolean (n, n) or (M, n, n) array with an empty diagonal.

    Raises
    ------
    ValueError
        If the array is not square, not 0/1 valued, or has fewer than 2 or more than
        :data:`MAX_NODES` nodes.
    """
    arr = np.asarray(adjacency)
    if arr.ndim not in (2, 3) or arr.shape[-1] != arr.shape[-2]:
        raise ValueError(
            f"adjacency must be a square (n, n) matrix or a stack (M, n, n), got shape {arr.shape}"
        )
    n = arr.shape[-1]
    if n < 2:
        raise ValueError(f"adjacency must have n >= 2 nodes, got n = {n}")
    if n > MAX_NODES:
        raise ValueError(f"adjacency has n = {n} nodes; at most {MAX_NODES} are supported")
    if arr.dtype != np.bool_:
        if not (np.issubdtype(arr.dtype, np.number) or arr.dtype == object):
            raise ValueError(f"adjacency must be boolean or 0/1, got dtype {arr.dtype}")
        bad = ~((arr == 0) | (arr == 1))
        if np.any(bad):
            value = arr[np.nonzero(bad)][0]
            raise ValueError(f"adjacency must be boolean or 0/1, found the value {value!r}")
        arr = arr.astype(bool)
    else:
        arr = arr.copy()
    idx = np.arange(n)
    arr[..., idx, idx] = False
    return arr


def validate_rs(r: int, s: int, n: int) -> tuple[int, int]:
    """Check the robustness parameters: integers with ``r >= 1`` and ``1 <= s <= n``."""
    for name, value in (("r", r), ("s", s)):
        if isinstance(value, bool) or not isinstance(value, int | np.integer):
            raise ValueError(f"{name} must be an integer, got {value!r}")
    if r < 1:
        raise ValueError(f"r must be >= 1, got r = {r}")
    if s < 1:
        raise ValueError(f"s must be >= 1, got s = {s}")
    if s > n:
        raise ValueError(f"s must be <= n = {n}, got s = {s}")
    return int(r), int(s)


def subset_values(adjacency: NDArray[np.bool_], r: int) -> NDArray[np.uint8]:
    """Per-subset value ``v[S]`` for a stack of graphs, shape (2**n, M).

    ``v[S] = n`` when every node of S has at least r in-neighbours outside S (condition 1 or 2 of
    LeBlanc 2013, Def. 5 holds for S), otherwise ``|X_S^r|``. A pair (S1, S2) then satisfies the
    definition exactly when ``v[S1] + v[S2] >= s`` (because ``s <= n``).

    ``adjacency`` must be a validated boolean stack (M, n, n). Two exact routes give the same
    array: a float32 matrix product below :data:`SPLIT_MIN_NODES` nodes, split tables from
    there on (per graph here: 0.26 ms against 0.49 ms at 12 nodes, 6 ms against 46 ms at 16,
    about 60 ms against 600 ms at 20).
    """
    if adjacency.shape[-1] >= SPLIT_MIN_NODES:
        return _values_by_split_tables(adjacency, r)
    return _values_by_product(adjacency, r)


def _values_by_product(adjacency: NDArray[np.bool_], r: int) -> NDArray[np.uint8]:
    """:func:`subset_values` as one float32 matrix product per chunk (faster up to 11 nodes)."""
    m, n, _ = adjacency.shape
    member = subset_membership(n)
    size = member.sum(axis=1)
    # Left factor (2**n, 2n): the first n columns select the in-neighbours outside S; the last n
    # add a large negative offset to nodes not in S so that they never count as reaching r.
    left = np.concatenate(
        [(~member).astype(np.float32), np.where(member, 0.0, -float(n + 1)).astype(np.float32)],
        axis=1,
    )
    ones = np.ones(n, dtype=np.uint8)
    values = np.empty((1 << n, m), dtype=np.uint8)
    chunk = max(1, _CHUNK_ENTRIES // ((1 << n) * n))
    right = np.empty((2 * n, min(chunk, m) * n), dtype=np.float32)
    right[n:] = np.tile(np.eye(n, dtype=np.float32), min(chunk, m))
    for start in range(0, m, chunk):
        block = adjacency[start : start + chunk]
        k = block.shape[0]
        # counts[S, (g, i)] = in-neighbours of node i outside S in graph g (minus the offset):
        # one matrix product over all subsets and all graphs of the chunk.
        right[:n, : k * n] = block.transpose(1, 0, 2).reshape(n, k * n)
        counts = left @ right[:, : k * n]
        hits = (counts >= r).view(np.uint8).reshape(-1, n)
        xs = (hits @ ones).reshape(1 << n, k)  # |X_S^r|
        full = xs == size[:, None]
        values[:, start : start + k] = np.where(full, np.uint8(n), xs)
    return values


def _values_by_split_tables(adjacency: NDArray[np.bool_], r: int) -> NDArray[np.uint8]:
    """:func:`subset_values` by split tables (faster from 12 nodes on).

    Write a subset as ``S = (H, L)``, its nodes among the high ``n - n // 2`` and
    the low ``n // 2`` indices. Node i has ``d_i - c_i(H) - c_i(L)`` in-neighbours outside S,
    ``c_i`` counting its in-neighbours in each half, so i is in ``X_S^r`` exactly when
    ``c_i(L) <= d_i - r - c_i(H)``: one broadcast comparison of a ``2**|L|`` table against a
    ``2**|H|`` one (over all subsets for a low node, over those that hold i for a high one),
    about ``3 n / 4`` byte passes over the ``2**n`` subsets in all; the in-neighbour counts of
    every (subset, node) are never formed.
    """
    m, n, _ = adjacency.shape
    lb = n // 2
    hb = n - lb
    low, high = 1 << lb, 1 << hb
    member = subset_membership(n)
    size = member.sum(axis=1, dtype=np.uint8)
    adj = adjacency.astype(np.int16)
    deg = adj.sum(axis=1)  # (M, n): in-degree d_i (column sums, edges u -> i)
    # c_i(L) and c_i(H): in-neighbours of i among the low / high nodes of each half-subset.
    c_low = np.einsum("ab,mbi->mai", subset_membership(lb).astype(np.int16), adj[:, :lb, :])
    c_high = np.einsum("ab,mbi->mai", subset_membership(hb).astype(np.int16), adj[:, lb:, :])
    # low_member[L, i]: low node i is in L (True for the high nodes, which L never holds).
    low_member = np.ones((low, n), dtype=bool)
    low_member[:, :lb] = subset_membership(lb)
    values = np.empty((1 << n, m), dtype=np.uint8)
    chunk = max(1, _SPLIT_CHUNK_ENTRIES >> n)
    for start in range(0, m, chunk):
        sl = slice(start, min(start + chunk, m))
        k = sl.stop - sl.start
        xs = np.zeros((k, high, low), dtype=np.uint8)  # |X_S^r|, S = H * 2**lb + L
        lo, hi = c_low[sl], c_high[sl]
        rhs = deg[sl, None, :] - r - hi  # (k, high, n): d_i - r - c_i(H)
        # A low node i outside L never counts: its table entry is raised above any right side.
        lo = np.where(low_member, lo, np.int16(n + 1))
        for i in range(n):
            if i < lb:  # a low node: one contiguous pass (the raised entries compare false)
                xs += lo[:, None, :, i] <= rhs[:, :, i, None]
                continue
            j = i - lb  # a high node: only the H with bit j set (blocks of 2**j * 2**lb)
            view = xs.reshape(k, high >> (j + 1), 2, 1 << j, low)[:, :, 1, :, :]
            right = rhs[:, :, i].reshape(k, high >> (j + 1), 2, 1 << j)[:, :, 1, :, None]
            view += lo[:, None, None, :, i] <= right
        flat = xs.reshape(k, 1 << n)
        values[:, sl] = np.where(flat == size, np.uint8(n), flat).T
    return values


def _min_over_submasks(values: NDArray[np.uint8]) -> NDArray[np.uint8]:
    """``g[T] = min over nonempty S subset of T of values[S]`` along axis 0 (g[0] = 255).

    The subset-minimum (zeta) transform in ``n`` passes: pass ``b`` views the masks as
    ``(high, bit b, low)`` and folds every mask without bit b into the one with it, a strided
    operation on contiguous blocks (no index arrays).
    """
    n = int(values.shape[0]).bit_length() - 1
    g = values.copy()
    g[0] = np.iinfo(np.uint8).max
    rest = g.shape[1:]
    for bit in range(n):
        view = g.reshape((1 << (n - bit - 1), 2, 1 << bit, *rest))
        np.minimum(view[:, 1], view[:, 0], out=view[:, 1])
    return g


def _robust_from_values(values: NDArray[np.uint8], s: int) -> NDArray[np.bool_]:
    n = int(values.shape[0]).bit_length() - 1
    full = (1 << n) - 1
    g = _min_over_submasks(values)
    # For each S1 (1 .. full - 1) the worst partner S2 is the disjoint set with the smallest
    # value: g at the complement full ^ S1, which runs from full - 1 down to 1. Both terms are
    # at most n <= 20 there (g[0] = 255 is never read), so uint8 does not overflow.
    worst = values[1:full] + g[full - 1 : 0 : -1]
    return np.all(worst >= s, axis=0)


def is_rs_robust(adjacency: ArrayLike, r: int, s: int) -> bool | NDArray[np.bool_]:
    """Exact (r, s)-robustness test (LeBlanc et al. 2013, Def. 5).

    Parameters
    ----------
    adjacency : array_like, shape (n, n) or (M, n, n)
        Boolean or 0/1 adjacency, ``adjacency[u, v]`` true for the edge u -> v. Diagonal ignored.
    r, s : int
        Robustness parameters, ``r >= 1`` and ``1 <= s <= n``.

    Returns
    -------
    bool or ndarray of bool, shape (M,)
        A plain ``bool`` for one matrix, an array for a stack.

    Notes
    -----
    Vectorised over the stack: the in-neighbour counts from outside every subset are one matrix
    product per memory-bounded chunk of graphs. With ``v[S] = n`` when condition 1 holds for S and
    ``|X_S^r|`` otherwise, a pair is fine exactly when ``v[S1] + v[S2] >= s``; instead of scanning
    all :func:`pair_count` ``(n)`` pairs, the worst partner of each S1, the minimum of ``v`` over
    nonempty subsets of its complement, comes from a subset-minimum transform in ``n`` passes.
    Cost O(M n^2 2^n) time and O(chunk n 2^n) memory.

    Before that, the in-degree conditions of :func:`rmipp.resilience.milp.degree_conditions`
    settle the graphs they can (O(n^2) each), and from :data:`CERTIFICATE_MIN_NODES` nodes on
    an explicit violating pair of :func:`rmipp.resilience.certificates.anchor_witnesses`
    (verified against the definition) settles a graph as not robust, and from
    :data:`ROBUST_CERTIFICATE_MIN_NODES` on the small-set search of
    :func:`rmipp.resilience.certificates.small_set_certificates` proves the robust ones it
    can; only the graphs left are enumerated. Above :data:`ENUMERATION_MAX_NODES` nodes the
    graphs left over go to the mixed-integer programme of Usevitch and Panagou (Automatica
    2020, :func:`rmipp.resilience.milp.rs_robust_milp`) instead of the enumeration; both are
    exact, so the answer does not depend on the route.
    """
    arr = validate_adjacency(adjacency)
    n = arr.shape[-1]
    r, s = validate_rs(r, s, n)
    single = arr.ndim == 2
    stack = arr[None] if single else arr
    if stack.shape[0] == 0:
        return np.zeros(0, dtype=bool)
    if n > ENUMERATION_MAX_NODES:
        result = rs_robust_milp(stack, r, s)
        return bool(result[0]) if single else result
    verdict = degree_conditions(stack, r, s)
    result = verdict == 1
    todo = np.flatnonzero(verdict < 0)
    if todo.size and n >= CERTIFICATE_MIN_NODES:
        # A verified violating pair settles a graph as not robust; the rest are enumerated.
        found = anchor_witnesses(stack[todo], r, s)[0]
        todo = todo[~found]
    if todo.size and n >= ROBUST_CERTIFICATE_MIN_NODES:
        settled = small_set_certificates(stack[todo], r, s)
        result[todo[settled == 1]] = True
        todo = todo[settled < 0]
    if todo.size:
        rest = stack[todo] if todo.size < stack.shape[0] else stack
        m = rest.shape[0]
        step = max(1, (_CHUNK_ENTRIES * 16) // ((1 << n) * n))
        for start in range(0, m, step):
            block = rest[start : start + step]
            result[todo[start : start + block.shape[0]]] = _robust_from_values(
                subset_values(block, r), s
            )
    return bool(result[0]) if single else result


def violating_pair(
    adjacency: ArrayLike, r: int, s: int
) -> tuple[frozenset[int], frozenset[int]] | None:
    """A pair (S1, S2) of nonempty disjoint node sets that breaks (r, s)-robustness, or None.

    The pair is a certificate: none of the three conditions of LeBlanc et al. 2013, Def. 5 holds
    for it. ``adjacency`` is one (n, n) matrix. Scans all :func:`disjoint_subset_pairs` and
    returns the first failing pair in that order. Above :data:`PAIR_LIST_MAX_NODES` nodes the
    pair is a degree certificate (:func:`rmipp.resilience.milp.degree_certificate`), an anchor
    pair (:func:`rmipp.resilience.certificates.anchor_witnesses`) or the MILP's
    (:func:`rmipp.resilience.milp.milp_violating_pair`).
    """
    arr = validate_adjacency(adjacency)
    if arr.ndim != 2:
        raise ValueError(f"violating_pair takes one (n, n) matrix, got shape {arr.shape}")
    n = arr.shape[-1]
    r, s = validate_rs(r, s, n)
    if n > PAIR_LIST_MAX_NODES:
        pair = degree_certificate(arr, r, s)
        if pair is None:
            found, s1, s2 = anchor_witnesses(arr[None], r, s)
            if found[0]:
                pair = (
                    frozenset(np.flatnonzero(s1[0]).tolist()),
                    frozenset(np.flatnonzero(s2[0]).tolist()),
                )
        return pair or milp_violating_pair(arr, r, s)
    values = subset_values(arr[None], r)[:, 0].astype(np.int16)
    first, second = disjoint_subset_pairs(n)
    bad = np.flatnonzero(values[first] + values[second] < s)
    if bad.size == 0:
        return None
    a, b = int(first[bad[0]]), int(second[bad[0]])
    return (
        frozenset(i for i in range(n) if a >> i & 1),
        frozenset(i for i in range(n) if b >> i & 1),
    )


def max_robustness(adjacency: ArrayLike) -> tuple[int, int]:
    """The largest r for which the digraph is r-robust, and for it the largest s.

    Returns ``(r, s)`` such that the graph is (r, s)-robust but neither (r + 1, 1)-robust nor,
    when ``s < n``, (r, s + 1)-robust (robustness is monotone: (r, s) implies (r - 1, s) and
    (r, s - 1), LeBlanc et al. 2013).

    Convention: every digraph is trivially (0, s)-robust for every s (with r = 0 every node of
    any S counts in ``X_S^0``), so a graph that is not even 1-robust (it has no rooted spanning
    out-tree) returns ``(0, n)``. No digraph is r-robust for ``r > ceil(n / 2)``, so ``r`` never
    exceeds that; the complete digraph gives ``(ceil(n / 2), n)``.
    """
    arr = validate_adjacency(adjacency)
    if arr.ndim != 2:
        raise ValueError(f"max_robustness takes one (n, n) matrix, got shape {arr.shape}")
    n = arr.shape[-1]
    best_r = 0
    values = None
    for r in range(1, n):
        v = subset_values(arr[None], r)
        if not _robust_from_values(v, 1)[0]:
            break
        best_r, values = r, v
    if values is None:
        return 0, n
    best_s = 1
    for s in range(2, n + 1):
        if not _robust_from_values(values, s)[0]:
            break
        best_s = s
    return best_r, best_s
