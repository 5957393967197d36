"""Probability that a random digraph is (r, s)-robust, expected rounds, link sensitivity.

Every edge u -> v is present independently with probability ``P[u, v]`` (the paper's
Assumption 1). The probability of (r, s)-robustness (the paper's eq. 5, ``P_r``) is computed

* exactly, from a binary decision diagram (BDD) of the robustness indicator as a function of the
  uncertain edges (:class:`RobustnessDiagram`, built with CUDD through ``dd.cudd``; ``dd.autoref``
  where CUDD is unavailable), or
* by Monte Carlo, sampling graphs and checking them with the vectorised exact checker
  :func:`resilience.robustness.is_rs_robust`.

:func:`expected_rounds` gives the expected number of independent communication rounds until the
union of the realised graphs is robust (the paper's ``#_t``, section V; the union criterion is
that of Saldana et al., "Resilient consensus for time-varying networks of dynamic agents",
ACC 2017), and :func:`link_sensitivity` the derivative of ``P_r`` with respect to every link.
"""

from __future__ import annotations

import functools
import io
import logging
import math
import os
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rmipp.resilience.robustness import (
    MAX_NODES,
    disjoint_subset_pairs,
    is_rs_robust,
    validate_rs,
)

__all__ = [
    "DEFAULT_MAX_UNCERTAIN",
    "DEFAULT_NODE_BUDGET",
    "DiagramTooLarge",
    "ExpectedRounds",
    "RobustnessDiagram",
    "RobustnessProbability",
    "diagram_for",
    "expected_rounds",
    "link_sensitivity",
    "probability_rs_robust",
    "validate_probabilities",
]

log = logging.getLogger(__name__)

#: ``method="auto"`` goes straight to Monte Carlo above this many uncertain edges (n = 6 with every
#: edge uncertain has 30; its (2, 2) diagram has about 676,000 nodes).
DEFAULT_MAX_UNCERTAIN = 30

#: ``method="auto"`` abandons a diagram build whose intermediate result exceeds this many nodes.
DEFAULT_NODE_BUDGET = 2_000_000

#: Graphs per Monte Carlo chunk (bounds the memory of one sampled stack).
_MC_CHUNK = 1 << 15

Method = Literal["auto", "exact", "monte_carlo"]
_METHODS = ("auto", "exact", "monte_carlo")


class DiagramTooLarge(RuntimeError):
    """A diagram build exceeded its node budget."""


@dataclass(frozen=True)
class RobustnessProbability:
    """Probability of (r, s)-robustness.

    Attributes
    ----------
    value : float
        ``P_r`` (paper eq. 5).
    stderr : float
        Standard error, ``sqrt(p (1 - p) / M)`` for ``M`` Monte Carlo samples, 0 when exact.
    method : str
        ``"exact"`` or ``"monte_carlo"``: the method actually used.
    samples : int
        Number of sampled graphs (0 when exact).
    node_count : int
        Number of diagram nodes (0 for Monte Carlo).
    """

    value: float
    stderr: float
    method: str
    samples: int = 0
    node_count: int = 0


@dataclass(frozen=True)
class ExpectedRounds:
    """Expected number of rounds until the union of realised graphs is (r, s)-robust.

    Attributes
    ----------
    value : float
        ``E[min(T, max_rounds)]``; ``inf`` when robustness is impossible (``possible`` False).
        Equal to ``E[T]`` up to the stopping tolerance when ``truncated`` is False; a lower bound
        on ``E[T]`` when it is True.
    stderr : float
        Standard error of ``value`` (0 when exact).
    method : str
        ``"exact"`` or ``"monte_carlo"``.
    max_rounds : int
        The cap on the number of rounds.
    truncated : bool
        True when the union after ``max_rounds`` rounds still fails with probability above the
        tolerance (``tail``): the rounds past the cap are not counted.
    tail : float
        Probability that the union of ``max_rounds`` rounds is not robust (exact), or the
        fraction of simulated runs not robust by then.
    possible : bool
        False when even the union of infinitely many rounds (every edge with ``p > 0`` present)
        is not robust.
    """

    value: float
    stderr: float
    method: str
    max_rounds: int
    truncated: bool
    tail: float
    possible: bool = True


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
        raise ValueError(f"P entries must lie in [0, 1], found {bad!r}")
    np.fill_diagonal(arr, 0.0)
    return arr


def _pattern(P: NDArray[np.float64]) -> NDArray[np.int8]:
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
    return _cached_diagram(n, r, s, _pattern(arr).tobytes(), backend, node_budget)


def _check_method(method: str) -> None:
    if method not in _METHODS:
        raise ValueError(f"method must be one of {_METHODS}, got {method!r}")


def _check_samples(samples: int) -> int:
    if isinstance(samples, bool) or not isinstance(samples, int | np.integer) or samples < 1:
        raise ValueError(f"samples must be a positive integer, got {samples!r}")
    return int(samples)


def _try_exact(
    P: NDArray[np.float64], r: int, s: int, method: str, node_budget: int | None, backend: str
) -> RobustnessDiagram | None:
    """The diagram when ``method`` asks for or ``auto`` affords it, else None."""
    if method == "monte_carlo":
        return None
    if method == "exact":
        return diagram_for(P, r, s, backend=backend, node_budget=None)
    uncertain = int(np.count_nonzero(_pattern(P) == -1))
    if uncertain > DEFAULT_MAX_UNCERTAIN:
        log.info("%d uncertain edges: using Monte Carlo", uncertain)
        return None
    budget = DEFAULT_NODE_BUDGET if node_budget is None else node_budget
    try:
        return diagram_for(P, r, s, backend=backend, node_budget=budget)
    except DiagramTooLarge:
        log.info("diagram exceeds %d nodes: using Monte Carlo", budget)
        return None


def _sample_chunks(
    P: NDArray[np.float64], samples: int, rng: np.random.Generator
) -> Iterator[NDArray[np.bool_]]:
    n = P.shape[0]
    for start in range(0, samples, _MC_CHUNK):
        m = min(_MC_CHUNK, samples - start)
        yield rng.random((m, n, n)) < P


def probability_rs_robust(
    P: ArrayLike,
    r: int,
    s: int,
    method: Method = "auto",
    samples: int = 100_000,
    seed: int | np.random.Generator | None = None,
    node_budget: int | None = None,
    backend: str = "auto",
) -> RobustnessProbability:
    """Probability that the random digraph with edge probabilities ``P`` is (r, s)-robust.

    Parameters
    ----------
    P : array_like, shape (n, n)
        ``P[u, v]`` is the probability of the edge u -> v; edges independent (paper Assumption 1,
        eq. 5). Diagonal ignored.
    r, s : int
        Robustness parameters (LeBlanc et al. 2013, Def. 5).
    method : {"auto", "exact", "monte_carlo"}
        ``exact`` builds (or reuses) the :class:`RobustnessDiagram`; ``monte_carlo`` samples
        ``samples`` graphs; ``auto`` is exact when at most :data:`DEFAULT_MAX_UNCERTAIN` edges are
        uncertain and the diagram stays within ``node_budget`` nodes, Monte Carlo otherwise.
    samples : int
        Number of sampled graphs for Monte Carlo.
    seed : int, numpy.random.Generator or None
        Randomness of Monte Carlo.
    node_budget : int, optional
        Node budget of ``auto`` (default :data:`DEFAULT_NODE_BUDGET`).
    backend : {"auto", "cudd", "autoref"}
        BDD package of the exact method.

    Returns
    -------
    RobustnessProbability
        ``value``, ``stderr`` (``sqrt(p (1 - p) / M)``, 0 when exact) and the ``method`` used.
    """
    arr = validate_probabilities(P)
    n = arr.shape[0]
    r, s = validate_rs(r, s, n)
    _check_method(method)
    diagram = _try_exact(arr, r, s, method, node_budget, backend)
    if diagram is not None:
        value = float(diagram.probability(arr))
        return RobustnessProbability(value, 0.0, "exact", 0, diagram.node_count)
    samples = _check_samples(samples)
    rng = np.random.default_rng(seed)
    hits = sum(
        int(np.count_nonzero(is_rs_robust(g, r, s))) for g in _sample_chunks(arr, samples, rng)
    )
    p = hits / samples
    return RobustnessProbability(p, math.sqrt(p * (1.0 - p) / samples), "monte_carlo", samples, 0)


def _check_rounds(max_rounds: int) -> int:
    if isinstance(max_rounds, bool) or not isinstance(max_rounds, int | np.integer):
        raise ValueError(f"max_rounds must be a positive integer, got {max_rounds!r}")
    if max_rounds < 1:
        raise ValueError(f"max_rounds must be >= 1, got {max_rounds}")
    return int(max_rounds)


def expected_rounds(
    P: ArrayLike,
    r: int,
    s: int,
    *,
    method: Method = "auto",
    max_rounds: int = 1000,
    samples: int = 10_000,
    seed: int | np.random.Generator | None = None,
    tol: float = 1e-12,
    node_budget: int | None = None,
    backend: str = "auto",
) -> ExpectedRounds:
    """Expected number of i.i.d. rounds ``T`` until the union of realised graphs is robust.

    The paper's ``#_t`` (section V): robots retry communication rounds until the union of the
    graphs realised so far is (r, s)-robust (the union criterion of Saldana et al. 2017). Rounds
    are independent draws of the random digraph ``P``, so the union of k rounds is the random
    digraph with edge probabilities ``1 - (1 - P)**k`` and

        E[T] = sum_{k >= 0} Pr[union of k rounds not robust]    (the k = 0 term is 1).

    Parameters
    ----------
    P, r, s
        As in :func:`probability_rs_robust`.
    method : {"auto", "exact", "monte_carlo"}
        ``exact`` re-evaluates one :class:`RobustnessDiagram` (the fixed-edge pattern does not
        change with k) for k = 1, 2, ... until a term drops below ``tol``; ``monte_carlo``
        simulates ``samples`` independent runs of rounds; ``auto`` as in
        :func:`probability_rs_robust`.
    max_rounds : int
        Explicit cap. Rounds past it are not counted: ``value`` is ``E[min(T, max_rounds)]``, the
        result says ``truncated`` and gives the ``tail`` probability of not being robust after
        ``max_rounds`` rounds. When the sum stops at ``tol`` before the cap, ``value`` is ``E[T]``
        up to the neglected terms (each below ``tol`` and non-increasing).
    samples, seed
        Number of simulated runs and their randomness (Monte Carlo).
    tol : float
        Stopping tolerance of the exact sum.

    Returns
    -------
    ExpectedRounds
        ``value = inf`` (``possible=False``) when the graph of all edges with ``p > 0``, the
        limit of the union, is not robust: no number of rounds suffices.
    """
    arr = validate_probabilities(P)
    n = arr.shape[0]
    r, s = validate_rs(r, s, n)
    _check_method(method)
    max_rounds = _check_rounds(max_rounds)
    if not is_rs_robust(arr > 0, r, s):
        return ExpectedRounds(math.inf, 0.0, "exact", max_rounds, False, 1.0, possible=False)
    diagram = _try_exact(arr, r, s, method, node_budget, backend)
    if diagram is not None:
        total, k, term, batch = 1.0, 1, 1.0, 16
        while k < max_rounds and term >= tol:
            ks = np.arange(k, min(k + batch, max_rounds))
            stack = 1.0 - (1.0 - arr[None]) ** ks[:, None, None]
            terms = np.clip(1.0 - diagram.probability(stack), 0.0, 1.0)
            for t in terms:
                term = float(t)
                if term < tol:
                    break
                total += term
                k += 1
            batch = min(2 * batch, 256)
        if term >= tol:  # stopped at the cap: the tail is the next term
            last = 1.0 - (1.0 - arr) ** max_rounds
            term = float(np.clip(1.0 - diagram.probability(last), 0.0, 1.0))
        truncated = k >= max_rounds and term >= tol
        return ExpectedRounds(
            total, 0.0, "exact", max_rounds, truncated, term if truncated else max(term, 0.0)
        )
    samples = _check_samples(samples)
    rng = np.random.default_rng(seed)
    rounds = np.full(samples, max_rounds, dtype=np.int64)
    union = np.zeros((samples, n, n), dtype=bool)
    active = np.arange(samples)
    for k in range(1, max_rounds + 1):
        union[active] |= rng.random((active.size, n, n)) < arr
        done = is_rs_robust(union[active], r, s)
        rounds[active[done]] = k
        active = active[~done]
        if active.size == 0:
            break
    tail = active.size / samples
    stderr = float(rounds.std(ddof=1) / math.sqrt(samples)) if samples > 1 else math.nan
    return ExpectedRounds(
        float(rounds.mean()), stderr, "monte_carlo", max_rounds, active.size > 0, tail
    )


def link_sensitivity(
    P: ArrayLike,
    r: int,
    s: int,
    *,
    backend: str = "auto",
) -> NDArray[np.float64]:
    """``dP_r / dp_uv`` for every edge, shape (n, n), zero on the diagonal.

    ``P_r`` is multilinear in the edge probabilities, so ``dP_r / dp_e = P_r(e present) -
    P_r(e absent)``, whatever the current ``p_e``. Uncertain edges get it from one reverse pass
    over the diagram (:meth:`RobustnessDiagram.gradient`). An edge fixed at 0 or 1 is not a
    variable of that diagram; its derivative is the difference between the diagram with the
    edge fixed the other way and the current value (one extra, cached, build per fixed edge).
    Exact only (no node budget): slow past n = 6 with most edges uncertain.
    """
    arr = validate_probabilities(P)
    n = arr.shape[0]
    r, s = validate_rs(r, s, n)
    diagram = diagram_for(arr, r, s, backend=backend)
    grad = diagram.gradient(arr)
    base = float(diagram.probability(arr))
    fixed = np.argwhere((_pattern(arr) != -1) & ~np.eye(n, dtype=bool))
    for u, v in fixed:
        flipped = arr.copy()
        flipped[u, v] = 1.0 - arr[u, v]
        other = float(diagram_for(flipped, r, s, backend=backend).probability(flipped))
        grad[u, v] = base - other if arr[u, v] == 1.0 else other - base
    return grad
