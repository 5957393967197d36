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
"""

from __future__ import annotations

from collections.abc import Hashable, Iterable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import cho_factor, cho_solve

from rmipp.planning.gp import Hyperparameters, se_kernel

__all__ = ["Gain", "GainCache", "Source"]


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

    def mean(self, values: NDArray[np.float64]) -> NDArray[np.float64]:
        """Posterior mean at the cells for stacked ``values`` (k,)."""
        return self.matrix @ values

    def block(self, key: Hashable) -> slice:
        """The columns of ``matrix`` that belong to source ``key``."""
        i = self.keys.index(key)
        return slice(int(self.offsets[i]), int(self.offsets[i + 1]))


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
            gain = Gain(tuple(s.key for s in chosen), offsets, matrix, variance)
            self.factorisations += 1
        self._gains[ident] = gain
        return gain

    @staticmethod
    def stack(gain: Gain, values: dict[Hashable, NDArray[np.float64]]) -> NDArray[np.float64]:
        """The value vector of ``gain``'s sources, taken from ``values`` by key."""
        if not gain.keys:
            return np.zeros(0)
        return np.concatenate([np.asarray(values[k], dtype=float) for k in gain.keys])
