"""Cheap certificates of NON-robustness: explicit violating pairs found in O(n^2) per graph.

A digraph fails (r, s)-robustness (LeBlanc, Zhang, Koutsoukos, Sundaram, IEEE JSAC 31(4),
2013, Def. 5) exactly when some pair of nonempty disjoint node sets (S1, S2) breaks all three
conditions: ``X_S1 != S1``, ``X_S2 != S2`` and ``|X_S1| + |X_S2| < s``, where ``X_S`` holds the
nodes of S with at least r in-neighbours outside S. The exact check of
:mod:`rmipp.resilience.robustness` enumerates all 2**n subsets (about 60 ms a graph at n = 20);
most sampled meeting graphs of a big team fail, and this module settles those in microseconds
by constructing such a pair. A pair is returned only when it has been verified against the
definition, so a graph with a witness is not robust; a graph without one is left to the exact
check (the verdicts stay exact).

Construction (the ``anchor`` pair). Pick a node i of small in-degree ``d_i``. Let S1 be i with
``max(0, d_i - r + 1)`` of its in-neighbours: then i has at most ``r - 1`` in-neighbours outside
S1, so ``i`` is not in ``X_S1`` and condition 1 fails. For S2 take the *r-core* of the rest,
the largest set ``K`` inside ``V \\ S1`` whose every node has at most ``r - 1`` in-neighbours
outside ``K``: then ``X_S2`` is empty and condition 2 fails as soon as K is nonempty, and
condition 3 fails when ``|X_S1| < s`` (always so when ``d_i <= r + s - 2``, because then
``|X_S1| <= |S1| - 1 <= s - 1``). The sets with that property are closed under union (a node's
in-neighbours outside a union are among those outside its own set), so the largest one is
unique and peeling finds it, as for the k-core of Seidman ("Network structure and minimum
degree", Social Networks 5, 1983): repeatedly drop the nodes with r or more in-neighbours
outside the current set. Any violating pair whose S2 has an empty ``X_S2`` can be widened to
``(S1, core(V \\ S1))``, so for the anchor sets tried nothing is lost by the choice of S2.

The in-neighbours joining i are the ones with the most in-neighbours among i's in-neighbours
(so that they, too, tend to stay out of ``X_S1``); several anchors (the lowest in-degrees) are
tried per graph. The pair is the degree certificate of
:func:`rmipp.resilience.milp.degree_certificate` widened: there ``d_i < r`` and S1 = {i}.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "anchor_witnesses",
    "is_violating_pair",
    "r_core",
    "small_set_certificates",
    "x_counts",
]

#: Anchors (lowest in-degree nodes) tried per graph by :func:`anchor_witnesses`.
ANCHORS = 3


def x_counts(
    adjacency: NDArray[np.bool_], member: NDArray[np.bool_], r: int
) -> NDArray[np.bool_]:
    """``X_S^r`` of one set per graph: (M, n) mask of the nodes of S with >= r in-neighbours
    outside S.

    ``adjacency`` (M, n, n) boolean, ``member`` (M, n) boolean marks S in each graph.
    """
    outside = ~member
    # in-neighbours of v outside S: sum_u A[u, v] [u not in S]
    counts = np.einsum("mu,muv->mv", outside.astype(np.int16), adjacency.astype(np.int16))
    return member & (counts >= r)


def r_core(adjacency: NDArray[np.bool_], within: NDArray[np.bool_], r: int) -> NDArray[np.bool_]:
    """Largest K inside ``within`` (M, n) whose nodes all have < r in-neighbours outside K.

    Peeling (see the module notes); (M, n) boolean, all False where no such set exists.
    """
    adj = adjacency.astype(np.int16)
    core = within.copy()
    for _ in range(adjacency.shape[-1]):
        counts = np.einsum("mu,muv->mv", (~core).astype(np.int16), adj)
        drop = core & (counts >= r)
        if not drop.any():
            break
        core &= ~drop
    return core


def anchor_witnesses(
    adjacency: NDArray[np.bool_], r: int, s: int, anchors: int = ANCHORS
) -> tuple[NDArray[np.bool_], NDArray[np.bool_], NDArray[np.bool_]]:
    """Verified violating pairs of the anchor construction (module notes), one per graph.

    Parameters
    ----------
    adjacency : ndarray of bool, shape (M, n, n)
        Validated stack (empty diagonal), ``adjacency[m, u, v]`` for the edge u -> v.
    r, s : int
        Robustness parameters (validated).
    anchors : int
        Lowest in-degree nodes tried as the anchor i, per graph.

    Returns
    -------
    found, S1, S2 : ndarray of bool, shapes (M,), (M, n), (M, n)
        ``found[m]`` when graph m has a witness; then ``(S1[m], S2[m])`` violates Def. 5 of
        LeBlanc et al. 2013 (checked here by :func:`is_violating_pair`). Rows without a witness
        are all False.
    """
    m, n, _ = adjacency.shape
    found = np.zeros(m, dtype=bool)
    s1_out = np.zeros((m, n), dtype=bool)
    s2_out = np.zeros((m, n), dtype=bool)
    if m == 0:
        return found, s1_out, s2_out
    adj16 = adjacency.astype(np.int16)
    deg = adj16.sum(axis=1)  # (M, n) in-degrees
    order = np.argsort(deg, axis=1, kind="stable")
    for a in range(min(anchors, n)):
        todo = np.flatnonzero(~found)
        if todo.size == 0:
            break
        g = adjacency[todo]
        g16 = adj16[todo]
        i = order[todo, a]
        d_i = deg[todo, i]
        need = np.maximum(d_i - r + 1, 0)  # in-neighbours of i that join S1
        inn = g[np.arange(todo.size), :, i]  # (k, n): in-neighbours of i
        # Rank i's in-neighbours by their in-neighbours among N_in(i) + i (ties: lower index).
        pool = inn.copy()
        pool[np.arange(todo.size), i] = True
        score = np.einsum("ku,kuv->kv", pool.astype(np.int16), g16)
        score = np.where(inn, score, -1)
        rank = np.argsort(-score, axis=1, kind="stable")
        pick = np.arange(n)[None, :] < need[:, None]
        s1 = np.zeros((todo.size, n), dtype=bool)
        np.put_along_axis(s1, rank, pick, axis=1)
        s1 &= inn
        s1[np.arange(todo.size), i] = True
        s2 = r_core(g, ~s1, r)
        ok = is_violating_pair(g, s1, s2, r, s)
        hit = todo[ok]
        found[hit] = True
        s1_out[hit] = s1[ok]
        s2_out[hit] = s2[ok]
    return found, s1_out, s2_out


def is_violating_pair(
    adjacency: NDArray[np.bool_],
    s1: NDArray[np.bool_],
    s2: NDArray[np.bool_],
    r: int,
    s: int,
) -> NDArray[np.bool_]:
    """True where (S1, S2) breaks all three conditions of LeBlanc et al. 2013, Def. 5.

    Stacks: ``adjacency`` (M, n, n), ``s1`` and ``s2`` (M, n). Both sets must be nonempty
    and disjoint (else False).
    """
    x1 = x_counts(adjacency, s1, r)
    x2 = x_counts(adjacency, s2, r)
    n1, n2 = s1.sum(axis=1), s2.sum(axis=1)
    k1, k2 = x1.sum(axis=1), x2.sum(axis=1)
    valid = (n1 > 0) & (n2 > 0) & ~np.any(s1 & s2, axis=1)
    return valid & (k1 < n1) & (k2 < n2) & (k1 + k2 < s)


#: Frontier entries (sets times graphs) of one step of :func:`small_set_certificates`.
_FRONTIER_ENTRIES = 1 << 19


def small_set_certificates(adjacency: NDArray[np.bool_], r: int, s: int) -> NDArray[np.int8]:
    """Verdicts of a pruned search over small sets: 1 robust, 0 not robust, -1 undecided; (M,).

    Write ``v[S] = n`` when ``X_S = S`` and ``|X_S|`` otherwise; a pair (S1, S2) breaks
    Def. 5 of LeBlanc et al. 2013 exactly when ``v[S1] + v[S2] < s`` (``s <= n``), so both
    ``v[S1] < s`` and ``v[S2] < s``, and the smaller set has at most ``K = floor(n / 2)``
    nodes. A graph in which no set of at most K nodes has ``v < s`` is therefore robust; a
    small set with ``v = s - 1`` is harmless when the r-core of its complement is empty
    (its partner would need ``v = 0``, an r-closed set outside it, and every such set lies in
    that core; see :func:`r_core`). In general a small set with ``v[S] = t`` is harmless when
    the ``(r + s - 1 - t)``-core of its complement is empty: a partner S2 with
    ``v[S2] = w <= s - 1 - t`` has ``T = S2 - X_S2`` nonempty, and every node of T has at most
    ``r - 1`` in-neighbours outside S2 plus the ``w`` nodes of ``X_S2``, so T lies in the
    ``(r + w)``-core of the complement, which grows with w. The
    search grows sets in increasing node order (each set once) and prunes a set when every
    extension of at most K nodes keeps ``s`` or more nodes with r in-neighbours outside (then
    ``v >= s`` for all of them): node u of S can only lose that status when it gains inside
    in-neighbours, at most ``min(K - |S|, later_u)`` of them, ``later_u`` its in-neighbours
    of higher index. A small set S with ``v < s`` whose complement has a nonempty r-core K
    gives the violating pair (S, K) (``v[K] = 0``): 0, not robust. Otherwise -1 proves
    nothing (a small set with ``v < s - 1``, no closed partner and a nonempty wider core; the
    exact check decides).
    Cost: tens of thousands of sets for the dense 20-node graphs of meetings (about 16 ms a
    graph against 60-100 ms for the enumeration).

    ``adjacency`` is a validated boolean stack (M, n, n), ``s <= n``.
    """
    m, n, _ = adjacency.shape
    if m == 0:
        return np.zeros(0, dtype=np.int8)
    k_max = n // 2
    # Relabel each graph by decreasing in-degree (robustness does not depend on the labels):
    # sets of high-degree nodes, which keep their outside in-neighbours, are pruned early
    # (measured: 16 ms against 30 ms a graph at n = 20).
    order = np.argsort(-adjacency.sum(axis=1), axis=1, kind="stable")
    rows = np.arange(m)[:, None, None]
    adjacency = adjacency[rows, order[:, :, None], order[:, None, :]]
    adj = adjacency.astype(np.int8)
    # slack[u] = need_u - (in-neighbours of u inside S), need_u = d_u - r + 1: u has at most
    # r - 1 in-neighbours outside S (it is "bad", not in X_S) exactly when slack <= 0.
    need = (adj.sum(axis=1, dtype=np.int16) - r + 1).astype(np.int8)  # (M, n)
    # later[g, j, u]: in-neighbours of u with index > j in graph g (at most n - 1: int8)
    later = np.flip(np.cumsum(np.flip(adj, axis=1), axis=1, dtype=np.int8), axis=1)
    later = np.concatenate([later[:, 1:], np.zeros((m, 1, n), np.int8)], axis=1)
    # the empty set as the root of every graph's search
    gid = np.arange(m)
    member = np.zeros((m, n), dtype=bool)
    slack = need.copy()
    top = np.full(m, -1)
    failed = np.zeros(m, dtype=bool)
    witnessed = np.zeros(m, dtype=bool)
    nodes = np.arange(n)
    for size in range(1, k_max + 1):
        if gid.size == 0:
            break
        rem = k_max - size
        gain = np.minimum(later, np.int8(rem))  # inside in-neighbours still to come, at most
        out_g, out_m, out_i, out_t = [], [], [], []
        step = max(1, _FRONTIER_ENTRIES // n)
        for start in range(0, gid.size, step):
            sl = slice(start, start + step)
            fi, ji = np.nonzero(nodes[None, :] > top[sl, None])
            fi += start
            g = gid[fi]
            keep = ~(failed | witnessed)[g]
            fi, ji, g = fi[keep], ji[keep], g[keep]
            mem = member[fi]
            mem[np.arange(fi.size), ji] = True
            sla = slack[fi] - adj[g, ji, :]
            bad = mem & (sla <= 0)
            nbad = bad.sum(axis=1)
            hit = nbad >= max(1, size - s + 1)  # v[S] < s: a small set a pair may start from
            if hit.any():
                hit = _partnered(adjacency, g, mem, hit, size - nbad, r, s, witnessed)
                failed[np.unique(g[hit])] = True
            if rem == 0:
                continue
            # members that may still become bad; the others stay in X_S in every extension
            possible = (mem & (sla <= gain[g, ji, :])).sum(axis=1)
            alive = (size - possible < s) & ~(failed | witnessed)[g]
            out_g.append(g[alive])
            out_m.append(mem[alive])
            out_i.append(sla[alive])
            out_t.append(ji[alive])
        if not out_g:
            break
        gid = np.concatenate(out_g)
        member = np.concatenate(out_m)
        slack = np.concatenate(out_i)
        top = np.concatenate(out_t)
    verdict = np.where(failed, np.int8(-1), np.int8(1))
    verdict[witnessed] = 0
    return verdict


def _partnered(adjacency: NDArray[np.bool_], g: NDArray[np.intp], mem: NDArray[np.bool_],
               hit: NDArray[np.bool_], v: NDArray[np.intp], r: int, s: int,
               witnessed: NDArray[np.bool_]) -> NDArray[np.bool_]:
    """The small sets of ``hit`` (``v[S] < s``, graphs ``g``, members ``mem``) that may still
    have a partner; the graphs where a violating pair is found are marked in ``witnessed``.

    See :func:`small_set_certificates` for why an empty core of the complement leaves a set
    without partner and a nonempty one gives the pair.
    """
    hit = hit.copy()
    # A partner with v = 0 is an r-closed set outside S; one exists exactly when the r-core
    # of the complement is nonempty, and then (S, core) is a violating pair. Without it,
    # v[S] = s - 1 leaves no partner at all.
    k = np.flatnonzero(hit)
    core = r_core(adjacency[g[k]], ~mem[k], r).any(axis=1)
    witnessed[np.unique(g[k[core]])] = True
    # A partner with v = w <= s - 1 - v[S] keeps w nodes with r outside in-neighbours; the
    # others have at most r - 1 + w outside the rest, so they lie in the (r + w)-core of the
    # complement: without it, S has no partner.
    slack_v = s - 1 - v[k]
    harmless = ~core & (slack_v == 0)
    # A wider core K_w (w <= s - 1 - v[S]) with |X_K| <= s - 1 - v[S] and X_K != K is itself
    # such a partner: (S, K_w) is a violating pair.
    for q in np.unique(slack_v[~core & (slack_v > 0)]):
        sel = np.flatnonzero(~core & (slack_v == q))
        sub, outside = adjacency[g[k[sel]]], ~mem[k[sel]]
        for w in range(1, int(q) + 1):
            wide = r_core(sub, outside, r + w)
            size_k = wide.sum(axis=1)
            x = x_counts(sub, wide, r).sum(axis=1)
            pair = (size_k > 0) & (x <= q) & (x < size_k)
            witnessed[np.unique(g[k[sel[pair]]])] = True
        harmless[sel[size_k == 0]] = True
    hit[k[harmless]] = False
    return hit
