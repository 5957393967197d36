"""The GP posterior mean as a linear map of the data, for any set of data sources.

For data at locations X with noise variance sigma^2, the zero-mean GP posterior at cells C is
(R&W 2006, eqs. 2.25-2.26; paper eqs. 1-2)

    mu(C) = W y,   W = K_CX (K_XX + sigma^2 I)^{-1},
    var(C) = s^2 - rowsum(W * K_CX).

Keeping W rather than mu makes every fused map a matrix-vector product, so that the screening
(:mod:`.screening`) and the adversary that is designed against it (:mod:`.adversary`) can
evaluate the same set of sources for several value vectors (the readings as sent, a unit attack
direction) at the cost of one factorisation. :class:`GainCache` memoises the gain of every set of
sources: the honest robots of a meeting mostly hold the same sources, so they share the work.

What a set B adds to a set R (the screening's question) needs no new factorisation of R + B:
with P = K_BR (K_RR + sigma^2 I)^{-1}, the predictor of B's readings from R's, and
S = K_BB + sigma^2 I - P K_RB, the variance of B's readings given R's, the posterior of R + B is
(conditioning in two stages, R&W 2006 eq. A.6)

    mu_{R+B}(C) = mu_R(C) + G (y_B - P y_R),      G = (K_CB - W_R K_RB) S^{-1},
    var_R(C) - var_{R+B}(C) = rowsum(G * (K_CB - W_R K_RB)),

which :meth:`GainCache.conditional` returns for |R| k_R and |B| k_B readings at
O(N k_R k_B + k_R^2 k_B + k_B^3) instead of O(k^3 + N k^2) for the whole set.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Hashable, Iterable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import cho_factor, cho_solve

from rmipp.planning.gp import Hyperparameters, se_kernel

__all__ = ["Conditional", "Gain", "GainCache", "Source"]

#: The most recent conditionals a :class:`GainCache` keeps (least recently used go first).
CONDITIONALS_KEPT = 512


@dataclass(frozen=True)
class Source:
    """The readings one originator contributes: ``x`` (k, 2) locations, ``y`` (k,) values.

    ``key`` names the source (a robot index, ``"pilot"``, or ``(robot, meeting)`` for a block);
    ``version`` changes when the originator's data change, so that the cache never mixes them.
    """

    key: Hashable
    x: NDArray[np.float64]
    y: NDArray[np.float64]
    version: int = 0

    def __post_init__(self) -> None:
        x = np.asarray(self.x, dtype=float).reshape(-1, 2)
        y = np.asarray(self.y, dtype=float).ravel()
        if x.shape[0] != y.shape[0]:
            raise ValueError(f"source {self.key!r}: {x.shape[0]} locations for {y.shape[0]} values")
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
            raise ValueError(f"source {self.key!r} holds non-finite locations or values")
        object.__setattr__(self, "x", x)
        object.__setattr__(self, "y", y)

    @property
    def size(self) -> int:
        return int(self.y.shape[0])


@dataclass(frozen=True)
class Gain:
    """The linear GP predictor of one set of sources at the cells.

    Attributes
    ----------
    keys : the sources, in the order their values are stacked.
    offsets : start of each source's values in the stacked vector (len(keys) + 1 entries).
    matrix : (cells, k) gain W; the posterior mean is ``matrix @ y``.
    variance : (cells,) latent posterior variance.
    """

    keys: tuple[Hashable, ...]
    offsets: NDArray[np.intp]
    matrix: NDArray[np.float64]
    variance: NDArray[np.float64]
    positions: NDArray[np.float64] | None = None
    factor: tuple[NDArray[np.float64], bool] | None = None

    def mean(self, values: NDArray[np.float64]) -> NDArray[np.float64]:
        """Posterior mean at the cells for stacked ``values`` (k,)."""
        return self.matrix @ values

    def block(self, key: Hashable) -> slice:
        """The columns of ``matrix`` that belong to source ``key``."""
        i = self.keys.index(key)
        return slice(int(self.offsets[i]), int(self.offsets[i + 1]))


@dataclass(frozen=True)
class Conditional:
    """What a set of sources B adds to a set R at the cells (module docstring).

    Attributes
    ----------
    base : the :class:`Gain` of R.
    keys, offsets : B's sources and where each one's values start in B's stacked vector.
    predictor : (k_B, k_R) P, B's readings predicted from R's.
    innovation : (cells, k_B) G, the change of the mean per unit of B's innovation.
    reduction : (cells,) var_R - var_{R+B}.
    """

    base: Gain
    keys: tuple[Hashable, ...]
    offsets: NDArray[np.intp]
    predictor: NDArray[np.float64]
    innovation: NDArray[np.float64]
    reduction: NDArray[np.float64]

    def change(self, values: dict[Hashable, NDArray[np.float64]]) -> NDArray[np.float64]:
        """mu_{R+B} - mu_R at the cells for values by source key."""
        if not self.keys:
            return np.zeros(self.innovation.shape[0])
        y_b = np.concatenate([np.asarray(values[k], dtype=float) for k in self.keys])
        y_r = GainCache.stack(self.base, values)
        return self.innovation @ (y_b - self.predictor @ y_r)


class GainCache:
    """Gains of sets of sources at fixed cells under fixed hyperparameters, memoised by set.

    Parameters
    ----------
    cells : (N, 2) prediction locations.
    hyper : the GP hyperparameters (the team's consensus values).
    """

    def __init__(self, cells: NDArray[np.float64], hyper: Hyperparameters) -> None:
        self.cells = np.asarray(cells, dtype=float).reshape(-1, 2)
        self.hyper = hyper
        self._gains: dict[frozenset, Gain] = {}
        self._conditionals: OrderedDict[tuple[frozenset, frozenset], Conditional] = OrderedDict()
        self.factorisations = 0

    def gain(self, sources: Iterable[Source]) -> Gain:
        """The :class:`Gain` of ``sources`` (order-free: sources are stacked by sorted key)."""
        chosen = sorted(sources, key=lambda s: repr(s.key))
        ident = frozenset((s.key, s.version, s.size) for s in chosen)
        hit = self._gains.get(ident)
        if hit is not None:
            return hit
        h = self.hyper
        sizes = [s.size for s in chosen]
        offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(np.intp)
        if offsets[-1] == 0:
            gain = Gain(tuple(s.key for s in chosen), offsets,
                        np.zeros((self.cells.shape[0], 0)),
                        np.full(self.cells.shape[0], h.signal**2))
        else:
            x = np.concatenate([s.x for s in chosen])
            k_xx = se_kernel(x, x, h.signal, h.length)
            k_xx[np.diag_indices_from(k_xx)] += h.noise**2
            k_cx = se_kernel(self.cells, x, h.signal, h.length)
            factor = cho_factor(k_xx, lower=True, check_finite=False)
            matrix = cho_solve(factor, k_cx.T, check_finite=False).T
            variance = np.maximum(h.signal**2 - np.einsum("ij,ij->i", matrix, k_cx), 0.0)
            gain = Gain(tuple(s.key for s in chosen), offsets, matrix, variance, x, factor)
            self.factorisations += 1
        self._gains[ident] = gain
        return gain

    def conditional(self, rest: Iterable[Source], extra: Iterable[Source]) -> Conditional:
        """What ``extra`` adds to ``rest`` (module docstring), memoised by the pair of sets."""
        rest = list(rest)
        extra = sorted(extra, key=lambda s: repr(s.key))
        ident = (frozenset((s.key, s.version, s.size) for s in rest),
                 frozenset((s.key, s.version, s.size) for s in extra))
        hit = self._conditionals.get(ident)
        if hit is not None:
            self._conditionals.move_to_end(ident)
            return hit
        h = self.hyper
        base = self.gain(rest)
        xb = (np.concatenate([s.x for s in extra]) if extra else np.zeros((0, 2)))
        k_cb = se_kernel(self.cells, xb, h.signal, h.length)
        k_bb = se_kernel(xb, xb, h.signal, h.length)
        k_bb[np.diag_indices_from(k_bb)] += h.noise**2
        if base.factor is None:
            predictor = np.zeros((xb.shape[0], 0))
            cross = k_cb
            s_bb = k_bb
        else:
            k_rb = se_kernel(base.positions, xb, h.signal, h.length)
            predictor = cho_solve(base.factor, k_rb, check_finite=False).T
            cross = k_cb - base.matrix @ k_rb
            s_bb = k_bb - predictor @ k_rb
        if xb.shape[0]:
            s_factor = cho_factor(s_bb, lower=True, check_finite=False)
            innovation = cho_solve(s_factor, cross.T, check_finite=False).T
        else:
            innovation = np.zeros((self.cells.shape[0], 0))
        reduction = np.maximum(np.einsum("ij,ij->i", innovation, cross), 0.0)
        out = Conditional(base, tuple(s.key for s in extra),
                          np.concatenate([[0], np.cumsum([s.size for s in extra])]).astype(
                              np.intp), predictor, innovation, reduction)
        self._conditionals[ident] = out
        if len(self._conditionals) > CONDITIONALS_KEPT:  # each holds a (cells, k_B) matrix
            self._conditionals.popitem(last=False)
        return out

    def extend(self, rest: Iterable[Source], extra: Iterable[Source]) -> Gain:
        """The :class:`Gain` of ``rest`` + ``extra`` from :meth:`conditional` (no new
        factorisation of the whole: the Cholesky factor grows by a block, L_new = [[L, 0],
        [P L, chol(S)]]), memoised as :meth:`gain` would memoise it."""
        rest, extra = list(rest), sorted(extra, key=lambda s: repr(s.key))
        ident = frozenset((s.key, s.version, s.size) for s in [*rest, *extra])
        hit = self._gains.get(ident)
        if hit is not None:
            return hit
        step = self.conditional(rest, extra)
        base = step.base
        if base.factor is None or not extra or sum(s.size for s in extra) == 0:
            return self.gain([*rest, *extra])
        h = self.hyper
        xb = np.concatenate([s.x for s in extra])
        k_bb = se_kernel(xb, xb, h.signal, h.length)
        k_bb[np.diag_indices_from(k_bb)] += h.noise**2
        low = np.tril(base.factor[0])
        s_bb = k_bb - step.predictor @ se_kernel(base.positions, xb, h.signal, h.length)
        corner = np.linalg.cholesky(s_bb)
        r, b = low.shape[0], xb.shape[0]
        factor = np.zeros((r + b, r + b))
        factor[:r, :r], factor[r:, :r], factor[r:, r:] = low, step.predictor @ low, corner
        matrix = np.hstack([base.matrix - step.innovation @ step.predictor, step.innovation])
        sizes = [s.size for s in extra]
        offsets = np.concatenate([base.offsets, base.offsets[-1] + np.cumsum(sizes)])
        gain = Gain((*base.keys, *step.keys), offsets.astype(np.intp), matrix,
                    np.maximum(base.variance - step.reduction, 0.0),
                    np.concatenate([base.positions, xb]), (factor, True))
        self._gains[ident] = gain
        return gain

    @staticmethod
    def stack(gain: Gain, values: dict[Hashable, NDArray[np.float64]]) -> NDArray[np.float64]:
        """The value vector of ``gain``'s sources, taken from ``values`` by key."""
        if not gain.keys:
            return np.zeros(0)
        return np.concatenate([np.asarray(values[k], dtype=float) for k in gain.keys])
