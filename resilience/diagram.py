"""Exact probability of (r, s)-robustness from a binary decision diagram.

Every edge u -> v of the random digraph is present independently with probability ``P[u, v]``
(the paper's Assumption 1). The robustness indicator (LeBlanc et al. 2013, Def. 5) as a function
of the uncertain edges is built once as a BDD with CUDD through ``dd.cudd`` (``dd.autoref`` where
CUDD is unavailable) and then evaluated exactly for any probability matrix with the same pattern
of fixed edges: ``P_r``, the paper's eq. 6, and its gradient. :func:`select_diagram` decides
between this exact method and Monte Carlo (:mod:`rmipp.resilience.montecarlo`) for the public
functions of :mod:`rmipp.resilience.probability`.
"""

from __future__ import annotations

import functools
import io
import logging
import os
import tempfile
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rmipp.resilience.robustness import MAX_NODES, disjoint_subset_pairs, validate_rs

__all__ = [
    "DEFAULT_MAX_UNCERTAIN",
    "DEFAULT_NODE_BUDGET",
    "METHODS",
    "DiagramTooLarge",
    "Method",
    "RobustnessDiagram",
    "check_method",
    "diagram_for",
    "edge_pattern",
    "select_diagram",
    "validate_probabilities",
]

log = logging.getLogger(__name__)

#: ``method="auto"`` goes straight to Monte Carlo above this many uncertain edges (n = 6 with every
#: edge uncertain has 30; its (2, 2) diagram has about 676,000 nodes).
DEFAULT_MAX_UNCERTAIN = 30

#: ``method="auto"`` abandons a diagram build whose intermediate result exceeds this many nodes.
DEFAULT_NODE_BUDGET = 2_000_000

Method = Literal["auto", "exact", "monte_carlo"]
METHODS = ("auto", "exact", "monte_carlo")


class DiagramTooLarge(RuntimeError):
    """A diagram build exceeded its node budget."""


def validate_probabilities(P: ArrayLike) -> NDArray[np.float64]:
    """Return ``P`` as a float (n, n) matrix with a zero diagonal, or raise ValueError."""
    arr = np.asarray(P)
    if arr.ndim != 2 or arr.shape[0] != arr.shape[1]:
        raise ValueError(f"P must be a square (n, n) probability matrix, got shape {arr.shape}")
    n = arr.shape[0]
    if n < 2:
        raise ValueError(f"P must have n >= 2 robots, got n = {n}")
    if n > MAX_NODES:
        raise ValueError(f"P has n = {n} robots; at most {MAX_NODES} are supported")
    if not (np.issubdtype(arr.dtype, np.number) or arr.dtype == np.bool_):
        raise ValueError(f"P must be numeric, got dtype {arr.dtype}")
    arr = arr.astype(np.float64)
    off = ~np.eye(n, dtype=bool)
    if not np.all(np.isfinite(arr[off])):
        raise ValueError("P must be finite, found NaN or infinity")
    if np.any((arr[off] < 0) | (arr[off] > 1)):
        bad = arr[off][(arr[off] < 0) | (arr[off] > 1)][0]
        raise ValueError(f"P entries must lie in [0, 1], found {float(bad)}")
    np.fill_diagonal(arr, 0.0)
    return arr


def edge_pattern(P: NDArray[np.float64]) -> NDArray[np.int8]:
    """-1 for uncertain edges, 0 / 1 for edges fixed absent / present (diagonal 0)."""
    pattern = np.full(P.shape, -1, dtype=np.int8)
    pattern[P == 0.0] = 0
    pattern[P == 1.0] = 1
    np.fill_diagonal(pattern, 0)
    return pattern


def _bdd_module(backend: str):
    if backend not in ("auto", "cudd", "autoref"):
        raise ValueError(f"backend must be 'auto', 'cudd' or 'autoref', got {backend!r}")
    if backend in ("auto", "cudd"):
        try:
            import dd.cudd as module
        except ImportError:
            if backend == "cudd":
                raise
            log.warning("dd.cudd is unavailable; falling back to the pure-Python dd.autoref")
        else:
            return module, "cudd"
    import dd.autoref as module

    return module, "autoref"


class _Builder:
    """Builds the robustness indicator as a BDD over the uncertain edges."""

    def __init__(self, bdd, n: int, r: int, s: int, pattern: NDArray[np.int8], budget: int | None):
        self.bdd, self.n, self.r, self.s = bdd, n, r, s
        self.pattern = pattern
        self.budget = budget
        self.edges: list[tuple[int, int]] = []
        # Variables grouped by receiving robot v: the in-edges of v form one block.
        for v in range(n):
            for u in range(n):
                if u != v and pattern[u, v] == -1:
                    self.edges.append((u, v))
        names = [f"e{u}_{v}" for u, v in self.edges]
        bdd.declare(*names)
        self.var = {e: bdd.var(name) for e, name in zip(self.edges, names, strict=True)}
        self._at_least: dict[tuple[int, int], object] = {}

    def at_least(self, i: int, outside: int):
        """Node i has at least r in-neighbours among the nodes of bitmask ``outside``."""
        key = (i, outside)
        if key in self._at_least:
            return self._at_least[key]
        b = self.bdd
        known, free = 0, []
        for u in range(self.n):
            if u != i and outside >> u & 1:
                if self.pattern[u, i] == 1:
                    known += 1
                elif self.pattern[u, i] == -1:
                    free.append(u)
        need = self.r - known
        # Counting diagram: f[c] = "at least c of the remaining edges are present", built from
        # the bottom variable up so that each ite tests a variable above its branches.
        f = [b.true] + [b.false] * max(need, 0)
        for u in reversed(free):
            x = self.var[u, i]
            f = [b.true] + [b.ite(x, f[c - 1], f[c]) for c in range(1, need + 1)]
        result = b.true if need <= 0 else f[need]
        self._at_least[key] = result
        return result

    def pair(self, a: int, c: int):
        """Conditions 1-3 of LeBlanc 2013, Def. 5 for the pair (S1, S2) = (a, c) as one BDD.

        A small automaton over the nodes of S1 and S2 (state: every node of S1 so far in X, every
        node of S2 so far in X, |X_S1| + |X_S2| so far capped at s), composed from the last robot
        up so that each test sits above the diagrams it selects between.
        """
        b, n, s = self.bdd, self.n, self.s
        full = (1 << n) - 1
        states = [(fa, fc, k) for fa in (0, 1) for fc in (0, 1) for k in range(s + 1)]
        F = {st: (b.true if st[0] or st[1] or st[2] >= s else b.false) for st in states}
        for i in reversed(range(n)):
            in_a, in_c = a >> i & 1, c >> i & 1
            if not (in_a or in_c):
                continue
            x = self.at_least(i, full ^ (a if in_a else c))
            G = {}
            for fa, fc, k in states:
                hi = F[fa, fc, min(s, k + 1)]
                lo = F[0, fc, k] if in_a else F[fa, 0, k]
                G[fa, fc, k] = hi if hi == lo else b.ite(x, hi, lo)
            F = G
        return F[1, 1, 0]

    def build(self):
        first, second = disjoint_subset_pairs(self.n)
        terms = []
        for a, c in zip(first.tolist(), second.tolist(), strict=True):
            g = self.pair(a, c)
            if g == self.bdd.false:
                return g
            if g != self.bdd.true:
                terms.append(g)
        # Balanced conjunction: far cheaper than a running product (about 2 s instead of 14 s
        # for n = 6, (2, 2), every edge uncertain).
        while len(terms) > 1:
            nxt = []
            for k in range(0, len(terms) - 1, 2):
                g = terms[k] & terms[k + 1]
                if g == self.bdd.false:
                    return g
                if self.budget is not None and len(g) > self.budget:
                    raise DiagramTooLarge(
                        f"diagram exceeded the node budget of {self.budget} nodes"
                    )
                nxt.append(g)
            if len(terms) % 2:
                nxt.append(terms[-1])
            terms = nxt
        return terms[0] if terms else self.bdd.true


def _export_generic(f, level_of) -> tuple[NDArray, NDArray, NDArray, int]:
    """Node table of ``f`` by traversal: rows (var, then, else) with signed child ids.

    Ids: 1 is the true terminal, children precede parents; a negative id is a complemented edge.
    """
    ids: dict[int, int] = {}
    rows: list[tuple[int, int, int]] = []

    def regular(u):
        return ~u if u.negated else u

    def ref(u) -> int:
        k = ids[int(regular(u))]
        return -k if u.negated else k

    stack = [regular(f)]
    while stack:
        u = stack[-1]
        key = int(u)
        if key in ids:
            stack.pop()
            continue
        if u.var is None:
            ids[key] = 1
            stack.pop()
            continue
        lo, hi = u.low, u.high
        pending = [w for w in (regular(lo), regular(hi)) if int(w) not in ids]
        if pending:
            stack.extend(pending)
            continue
        stack.pop()
        ids[key] = len(rows) + 2
        rows.append((level_of(u.var), ref(hi), ref(lo)))
    table = np.asarray(rows, dtype=np.int64).reshape(-1, 3)
    return table[:, 0], table[:, 1], table[:, 2], ref(f)


def _export_dddmp(bdd, f) -> tuple[NDArray, NDArray, NDArray, int]:
    """Node table of ``f`` through CUDD's DDDMP text dump (C speed; same layout as generic)."""
    fd, path = tempfile.mkstemp(suffix=".dddmp")
    os.close(fd)
    try:
        bdd.dump(path, [f])
        with open(path) as fh:
            text = fh.read()
    finally:
        os.unlink(path)
    header, body = text.split(".nodes\n", 1)
    fields = {ln.split()[0]: ln.split()[1:] for ln in header.splitlines() if ln.strip()}
    root = int(fields[".rootids"][0])
    # Node lines give the variable as a position in the support list ``.ids``.
    support = np.asarray(fields[".ids"], dtype=np.int64)
    body = body.split("\n.end", 1)[0]
    first, _, rest = body.partition("\n")
    if first.split()[1] != "T":
        raise RuntimeError("unexpected DDDMP layout: node 1 is not the terminal")
    num = np.loadtxt(io.StringIO(rest), dtype=np.int64, usecols=(0, 2, 3, 4), ndmin=2)
    if not np.array_equal(num[:, 0], np.arange(2, len(num) + 2)):
        raise RuntimeError("unexpected DDDMP layout: node ids are not consecutive")
    return support[num[:, 1]], num[:, 2], num[:, 3], root


class RobustnessDiagram:
    """BDD of the (r, s)-robustness indicator over the uncertain edges of an n-robot team.

    Built once for ``(n, r, s)`` and a pattern of fixed edges, then evaluated for any probability
    matrix that shares the pattern (:meth:`probability`, :meth:`gradient`).

    Parameters
    ----------
    n, r, s : int
        Team size and robustness parameters (LeBlanc et al. 2013, Def. 5).
    pattern : array_like of int, shape (n, n)
        ``-1`` for an uncertain edge (one BDD variable), ``0`` / ``1`` for an edge fixed absent /
        present (substituted as a constant before the build). Diagonal ignored.
    backend : {"auto", "cudd", "autoref"}
        ``auto`` uses CUDD and falls back to ``dd.autoref`` when ``dd.cudd`` cannot be imported.
    node_budget : int, optional
        Raise :class:`DiagramTooLarge` when an intermediate conjunction exceeds this many nodes.

    Notes
    -----
    Variables are ordered by receiving robot (the in-edges of robot 0, then of robot 1, ...),
    dynamic reordering is off. The diagram is the conjunction over all pairs of nonempty disjoint
    node sets of the disjunction of the three conditions of Def. 5; each "node i has at least r
    in-neighbours outside S" is a counting diagram over the in-edges of i. After the build the
    node table is copied into numpy arrays and the BDD manager is released; evaluation is a
    level-by-level pass over those arrays (the probability of a complemented edge is ``1 - p``),
    vectorised over a batch of probability matrices.
    """

    def __init__(
        self,
        n: int,
        r: int,
        s: int,
        pattern: ArrayLike,
        *,
        backend: str = "auto",
        node_budget: int | None = None,
    ) -> None:
        if n < 2 or n > MAX_NODES:
            raise ValueError(f"n must be in [2, {MAX_NODES}], got n = {n}")
        self.n = int(n)
        self.r, self.s = validate_rs(r, s, self.n)
        pat = np.array(pattern, dtype=np.int8)
        if pat.shape != (n, n) or not np.all(np.isin(pat, (-1, 0, 1))):
            raise ValueError(f"pattern must be an ({n}, {n}) array of -1, 0, 1")
        np.fill_diagonal(pat, 0)
        pat.setflags(write=False)
        self.pattern = pat
        module, self.backend = _bdd_module(backend)
        bdd = module.BDD()
        bdd.configure(reordering=False)
        builder = _Builder(bdd, self.n, self.r, self.s, pat, node_budget)
        self.edges: tuple[tuple[int, int], ...] = tuple(builder.edges)
        f = builder.build()
        self.constant: bool | None = None
        if f == bdd.true or f == bdd.false:
            self.constant = f == bdd.true
            var = then = other = np.zeros(0, dtype=np.int64)
            root = 1 if self.constant else -1
        elif self.backend == "cudd":
            var, then, other, root = _export_dddmp(bdd, f)
        else:
            var, then, other, root = _export_generic(f, bdd.level_of_var)
        del f, builder, bdd
        self._setup(var, then, other, root)

    def _setup(self, var, then, other, root) -> None:
        self.node_count = len(var)
        self._root, self._root_neg = abs(int(root)) - 1, root < 0
        # Internal index: 0 = true terminal, node id k -> k - 1.
        self._hi, self._hi_neg = np.abs(then) - 1, then < 0
        self._lo, self._lo_neg = np.abs(other) - 1, other < 0
        self._var = np.asarray(var, dtype=np.int64)
        order = np.argsort(self._var, kind="stable")
        bounds = np.searchsorted(self._var[order], np.arange(len(self.edges) + 1))
        self._levels = [
            order[bounds[k] : bounds[k + 1]] + 1
            for k in range(len(self.edges))
            if bounds[k + 1] > bounds[k]
        ]
        self._level_var = [int(self._var[idx[0] - 1]) for idx in self._levels]

    def __repr__(self) -> str:
        return (
            f"RobustnessDiagram(n={self.n}, r={self.r}, s={self.s}, "
            f"uncertain={len(self.edges)}, nodes={self.node_count}, backend={self.backend!r})"
        )

    def _edge_probabilities(self, P: ArrayLike) -> NDArray[np.float64]:
        arr = np.asarray(P, dtype=np.float64)
        single = arr.ndim == 2
        arr = arr[None] if single else arr
        if arr.shape[1:] != (self.n, self.n):
            raise ValueError(f"P must have shape ({self.n}, {self.n}), got {arr.shape[1:]}")
        if self.edges:
            u, v = np.asarray(self.edges).T
            return arr[:, u, v]
        return np.zeros((arr.shape[0], 0))

    def _forward(self, q: NDArray[np.float64]) -> NDArray[np.float64]:
        """Probability of every node being true, shape (node_count + 1, B)."""
        prob = np.empty((self.node_count + 1, q.shape[0]))
        prob[0] = 1.0
        for idx, var in zip(reversed(self._levels), reversed(self._level_var), strict=True):
            k = idx - 1
            ph = prob[self._hi[k]]
            ph = np.where(self._hi_neg[k, None], 1.0 - ph, ph)
            pl = prob[self._lo[k]]
            pl = np.where(self._lo_neg[k, None], 1.0 - pl, pl)
            prob[idx] = pl + q[None, :, var] * (ph - pl)
        return prob

    def probability(self, P: ArrayLike) -> float | NDArray[np.float64]:
        """``P_r`` for one (n, n) matrix (a float) or a stack (B, n, n) (an array).

        Only the uncertain edges of the pattern are read from ``P``; fixed edges keep the value
        the diagram was built with.
        """
        single = np.ndim(P) == 2
        q = self._edge_probabilities(P)
        if self.constant is not None:
            out = np.full(q.shape[0], float(self.constant))
        else:
            top = self._forward(q)[self._root]
            out = 1.0 - top if self._root_neg else top
        return float(out[0]) if single else out

    def gradient(self, P: ArrayLike) -> NDArray[np.float64]:
        """``dP_r / dp_uv`` for the uncertain edges, shape (n, n) (0 for fixed edges).

        Reverse-mode pass over the same node table: the diagram is multilinear in the edge
        probabilities, so each derivative equals ``P(f | e = 1) - P(f | e = 0)``.
        """
        q = self._edge_probabilities(P)[:1]
        grad = np.zeros((self.n, self.n))
        if self.constant is not None or not self.edges:
            return grad
        prob = self._forward(q)[:, 0]
        adj = np.zeros(self.node_count + 1)
        adj[self._root] = -1.0 if self._root_neg else 1.0
        gvar = np.zeros(len(self.edges))
        for idx, var in zip(self._levels, self._level_var, strict=True):
            k = idx - 1
            a = adj[idx]
            sh = np.where(self._hi_neg[k], -1.0, 1.0)
            sl = np.where(self._lo_neg[k], -1.0, 1.0)
            ph = np.where(self._hi_neg[k], 1.0 - prob[self._hi[k]], prob[self._hi[k]])
            pl = np.where(self._lo_neg[k], 1.0 - prob[self._lo[k]], prob[self._lo[k]])
            p = q[0, var]
            gvar[var] += np.dot(a, ph - pl)
            np.add.at(adj, self._hi[k], a * p * sh)
            np.add.at(adj, self._lo[k], a * (1.0 - p) * sl)
        u, v = np.asarray(self.edges).T
        grad[u, v] = gvar
        return grad


@functools.lru_cache(maxsize=64)
def _cached_diagram(
    n: int, r: int, s: int, pattern: bytes, backend: str, budget: int | None
) -> RobustnessDiagram:
    pat = np.frombuffer(pattern, dtype=np.int8).reshape(n, n)
    return RobustnessDiagram(n, r, s, pat, backend=backend, node_budget=budget)


def diagram_for(
    P: ArrayLike, r: int, s: int, *, backend: str = "auto", node_budget: int | None = None
) -> RobustnessDiagram:
    """The (cached) diagram for the fixed-edge pattern of ``P``: entries exactly 0 or 1 are fixed.

    An LRU cache keyed by ``(n, r, s, pattern, backend)`` keeps the last 64 diagrams, so repeated
    evaluations of the same meeting configuration reuse the build.
    """
    arr = validate_probabilities(P)
    n = arr.shape[0]
    r, s = validate_rs(r, s, n)
    return _cached_diagram(n, r, s, edge_pattern(arr).tobytes(), backend, node_budget)


def check_method(method: str) -> None:
    """Raise ValueError unless ``method`` is one of :data:`METHODS`."""
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")


def select_diagram(
    P: NDArray[np.float64], r: int, s: int, method: str, node_budget: int | None, backend: str
) -> RobustnessDiagram | None:
    """The diagram when ``method`` asks for or ``auto`` affords it, else None (Monte Carlo).

    ``exact`` always builds (no budget); ``auto`` builds when at most
    :data:`DEFAULT_MAX_UNCERTAIN` edges are uncertain and the build stays within ``node_budget``
    (default :data:`DEFAULT_NODE_BUDGET`) nodes; ``monte_carlo`` never builds.
    """
    if method == "monte_carlo":
        return None
    if method == "exact":
        return diagram_for(P, r, s, backend=backend, node_budget=None)
    uncertain = int(np.count_nonzero(edge_pattern(P) == -1))
    if uncertain > DEFAULT_MAX_UNCERTAIN:
        log.info("%d uncertain edges: using Monte Carlo", uncertain)
        return None
    budget = DEFAULT_NODE_BUDGET if node_budget is None else node_budget
    try:
        return diagram_for(P, r, s, backend=backend, node_budget=budget)
    except DiagramTooLarge:
        log.info("diagram exceeds %d nodes: using Monte Carlo", budget)
        return None
