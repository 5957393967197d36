"""The radio: true link model and the communication GPs the planner learns from it.

Two layers, kept apart on purpose:

* :class:`RadioModel` is the ground truth. A COST 231 multi-wall path loss (log-distance loss plus
  a loss per obstacle crossed) with log-normal shadowing gives a closed-form link success
  probability. Realised communication graphs during a mission are drawn from this model at the
  robots' *true* positions (:meth:`RadioModel.sample_graph`), each directed edge an independent
  Bernoulli trial (paper Assumption 1).
* :class:`CommunicationMap` holds the paper's communication GPs (Section III-B, eq. 7): one GP per
  grid location ``i`` over the target location ``j``, learned from a noisy pilot survey before the
  mission. Its predictions ``p_ij`` are what meeting selection uses; they are estimates and differ
  from the truth by a reported error.

Obstacles enter only through a callable ``count_obstacles(a (k, 2), b (k, 2)) -> (k,) int`` giving
the number of obstacles the segment ``a[t] -> b[t]`` crosses (``sim.world.World.count_obstacles``
in a mission, an analytic counter in tests), so this module does not depend on PyBullet.

References
----------
COST Action 231, "Digital mobile radio towards future generation systems", final report,
European Commission, 1999, ch. 4.7 (multi-wall model).
T. S. Rappaport, *Wireless Communications*, 2nd ed., 2002, sec. 4.9-4.10 (log-distance path loss,
log-normal shadowing).
A. Krause, C. Guestrin, A. Gupta, J. Kleinberg, "Near-optimal sensor placements: maximizing
information while minimizing communication cost", IPSN 2006 (learning link quality with GPs).
C. E. Rasmussen and C. K. I. Williams, *Gaussian Processes for Machine Learning*, 2006, Alg. 2.1.
"""

from __future__ import annotations

import dataclasses
import hashlib
import logging
import math
import os
from collections import OrderedDict
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree

from rmipp.planning.gp import Hyperparameters, fit_hyperparameters
from rmipp.sim.files import atomic_file
from rmipp.sim.fingerprint import source_fingerprint
from rmipp.sim.physics.geometry import as_points
from rmipp.sim.physics.radio import ObstacleCounter, RadioModel, _count

__all__ = [
    "CommunicationMap",
    "ObstacleCounter",
    "RadioModel",
    "clear_memory_cache",
]

log = logging.getLogger(__name__)

_CACHE_VERSION = 1
#: Modules whose source enters the cache key (the GP fit of the communication maps).
FIT_MODULES = ("rmipp.planning.gp", "rmipp.planning.likelihood")
#: ``storage="auto"`` keeps the dense N x N matrix up to this many free cells (8 MiB of
#: float64; the shipped worlds have at most 625 cells), and evaluates pairs on demand above.
DENSE_MAX_CELLS = 1024
#: Pilot-target keys are drawn this many at a time (64 MiB of float64).
_KEY_BLOCK = 8 * 1024**2
_MEMORY_CACHE_SIZE = 8
_memory_cache: OrderedDict[str, CommunicationMap] = OrderedDict()


def clear_memory_cache() -> None:
    """Forget every communication map kept in memory by :meth:`CommunicationMap.build`."""
    _memory_cache.clear()


# --------------------------------------------------------------------------- communication GPs


def _fit_default_hyper(spacing: float, extent: float, pings: int) -> Hyperparameters:
    return Hyperparameters(
        signal=0.5, length=max(0.2 * extent, spacing), noise=0.5 / math.sqrt(pings)
    )


class CommunicationMap:
    """Per-location communication GPs over a set of grid cells (paper Section III-B, eq. 7).

    For each location ``i`` the GP over the target location ``j`` predicts

        p_ij = mu_j + Sigma_{j A_i} Sigma_{A_i A_i}^{-1} (z_{A_i} - mu_{A_i})        (eq. 7)

    where ``A_i`` are the pilot-survey targets of ``i`` and ``z_{A_i}`` the observed link
    success fractions; the prior mean of source ``i``'s GP is zero or one constant ``mu_i``
    (see :meth:`build`), so ``mu_j = mu_{A_i} = mu_i``. Predictions are clipped to [0, 1].
    Build with :meth:`build`.

    Attributes
    ----------
    centres : numpy.ndarray, shape (N, 2)
    free : numpy.ndarray of bool, shape (N,)
        Cells that take part (others have all-zero rows and columns).
    p : numpy.ndarray, shape (N, N)
        ``p[i, j]``: predicted probability that a message sent from cell i reaches cell j. The
        diagonal holds the prediction for two robots in the same cell.
    hyper : planning.gp.Hyperparameters
        The kernel hyperparameters shared by all locations.
    targets : numpy.ndarray of int, shape (N_free, m)
        Pilot-survey target cells of each free source cell (row order of ``sources``).
    observations : numpy.ndarray, shape (N_free, m)
        Observed success fractions of the pilot pings.
    sources : numpy.ndarray of int, shape (N_free,)
        Indices of the free cells, in the order of the rows of ``targets``.
    mean : str
        ``"zero"`` or ``"constant"`` (see :meth:`build`).

    Notes
    -----
    Accuracy with the defaults (64 targets x 20 pings per location, default radio, 1 m cells),
    mean absolute error against the true radio over ordered pairs of distinct free cells: about
    0.03 on an open 15 x 15 grid and 0.04 on the 25 x 25 grid with three walls (by distance:
    0.01 under 3 m, 0.06 at 3-6 m where the GP underestimates by about 0.05, 0.09 at 6-10 m
    where p falls from 0.9 to 0.5, 0.05 at 10-15 m, 0.01 beyond). The zero and constant means
    give errors within 0.003 of each other there.
    """

    def __init__(
        self,
        centres: NDArray[np.float64],
        free: NDArray[np.bool_],
        p: NDArray[np.float64] | None,
        hyper: Hyperparameters,
        targets: NDArray[np.int64],
        observations: NDArray[np.float64],
        mean: str,
        *,
        weights: NDArray[np.float64] | None = None,
        offsets: NDArray[np.float64] | None = None,
    ) -> None:
        if p is None and (weights is None or offsets is None):
            raise ValueError("a communication map without p needs weights and offsets")
        self.centres = centres
        self.free = free
        self._p = p
        self.hyper = hyper
        self.targets = targets
        self.observations = observations
        self.sources = np.flatnonzero(free)
        self.mean = mean
        self.weights = weights
        self.offsets = offsets
        self._row = np.full(len(centres), -1, dtype=np.intp)
        self._row[self.sources] = np.arange(self.sources.size)
        for arr in (self.centres, self.free, p, self.targets, self.observations, weights,
                    offsets):
            if arr is not None:
                arr.setflags(write=False)
        self._tree: cKDTree | None = None

    @property
    def dense(self) -> bool:
        """Whether the full N x N matrix :attr:`p` is kept (else pairs are computed on demand)."""
        return self._p is not None

    @property
    def p(self) -> NDArray[np.float64]:
        """The N x N matrix of predicted link probabilities (dense maps only).

        Raises
        ------
        ValueError
            For a map built with ``storage="on_demand"``: use :meth:`probabilities`.
        """
        if self._p is None:
            raise ValueError(
                f"this communication map of {len(self.centres)} cells keeps no N x N matrix "
                "(storage='on_demand'); expected probabilities(cells_a, cells_b) instead"
            )
        return self._p

    def probabilities(self, cells_a: ArrayLike, cells_b: ArrayLike) -> NDArray[np.float64]:
        """Predicted ``p[a, b]`` (eq. 7) for cell indices, shape (len(a), len(b)).

        Dense maps index :attr:`p`; on-demand maps evaluate eq. 7 for these pairs only,
        ``clip(mu_a + sum_t alpha_at k(x_t, x_b), 0, 1)`` over the m pilot targets t of a
        (O(len(a) len(b) m) work and memory). Rows or columns of blocked cells are zero.
        """
        ia = np.asarray(cells_a, dtype=np.intp).reshape(-1)
        ib = np.asarray(cells_b, dtype=np.intp).reshape(-1)
        if self._p is not None:
            return self._p[np.ix_(ia, ib)]
        return self._evaluate(ia[:, None], ib[None, :])

    def pair_probabilities(self, cells_a: ArrayLike, cells_b: ArrayLike) -> NDArray[np.float64]:
        """Predicted ``p[a[t], b[t]]`` for paired cell indices, shape (k,)."""
        ia = np.asarray(cells_a, dtype=np.intp).reshape(-1)
        ib = np.asarray(cells_b, dtype=np.intp).reshape(-1)
        if ia.shape != ib.shape:
            raise ValueError(f"cells_a {ia.shape} and cells_b {ib.shape}: expected equal shapes")
        if self._p is not None:
            return self._p[ia, ib]
        return self._evaluate(ia, ib)

    def _evaluate(self, ia: NDArray[np.intp], ib: NDArray[np.intp]) -> NDArray[np.float64]:
        """Eq. 7 for the broadcast pairs (ia, ib) of cell indices (on-demand maps)."""
        n = len(self.centres)
        for cells in (ia, ib):
            bad = cells[(cells < 0) | (cells >= n)]
            if bad.size:
                raise ValueError(f"cell {int(bad.flat[0])} out of range: expected 0 <= i < {n}")
        ra, rb = np.broadcast_arrays(self._row[ia], self._row[ib])
        ok = (ra >= 0) & (rb >= 0)
        out = np.zeros(ra.shape)
        rows, cols = ra[ok], rb[ok]
        if rows.size:
            h = self.hyper
            x = self.centres[self.targets[rows]]  # (k, m, 2)
            d2 = np.sum((x - self.centres[self.sources[cols]][:, None, :]) ** 2, axis=-1)
            k = h.signal**2 * np.exp(d2 * (-0.5 / h.length**2))
            pred = np.einsum("km,km->k", self.weights[rows], k) + self.offsets[rows]
            out[ok] = np.clip(pred, 0.0, 1.0)
        return out

    def __repr__(self) -> str:
        return (
            f"CommunicationMap(cells={len(self.centres)}, free={int(self.free.sum())}, "
            f"pilot_samples={self.targets.shape[1]}, hyper={self.hyper})"
        )

    # -- queries -------------------------------------------------------------------------------

    def nearest_cells(self, positions: ArrayLike) -> NDArray[np.int64]:
        """Index of the nearest free cell centre of each position (k, 2)."""
        pos = as_points(positions, "positions")
        if self._tree is None:
            self._tree = cKDTree(self.centres[self.sources])
        _, nearest = self._tree.query(pos)
        return self.sources[np.asarray(nearest, dtype=np.int64)]

    def link_probability(self, pos_a: ArrayLike, pos_b: ArrayLike) -> NDArray[np.float64]:
        """Predicted ``p[a, b]`` for positions mapped to their nearest free cells.

        This is the callable meeting selection consumes.

        Parameters
        ----------
        pos_a : array_like, shape (k, 2)
            Senders.
        pos_b : array_like, shape (l, 2)
            Receivers.

        Returns
        -------
        numpy.ndarray, shape (k, l)
        """
        ia = self.nearest_cells(pos_a)
        ib = self.nearest_cells(pos_b)
        return self.probabilities(ia, ib)

    def mean_absolute_error(self, true_matrix: ArrayLike) -> float:
        """Mean of ``|p - true|`` over ordered pairs of distinct free cells."""
        true = np.asarray(true_matrix, dtype=float)
        n = len(self.centres)
        if true.shape != (n, n):
            raise ValueError(f"true_matrix has shape {true.shape}, expected ({n}, {n})")
        mask = np.outer(self.free, self.free)
        np.fill_diagonal(mask, False)
        return float(np.abs(self.p - true)[mask].mean())

    # -- construction --------------------------------------------------------------------------

    @classmethod
    def build(
        cls,
        centres: ArrayLike,
        radio: RadioModel,
        count_obstacles: ObstacleCounter,
        *,
        free: ArrayLike | None = None,
        pilot_samples: int = 64,
        pings: int = 20,
        hyper: Hyperparameters | None = None,
        fit: bool = True,
        fit_locations: int = 12,
        mean: str = "zero",
        seed: int | None = 0,
        cache_dir: str | os.PathLike[str] | None = None,
        storage: str = "auto",
    ) -> CommunicationMap:
        """Learn the communication GPs of all locations from a simulated pilot survey.

        Survey: every free cell ``i`` pings ``pilot_samples`` distinct other free cells, drawn
        uniformly, ``pings`` times each over the true radio; ``z_ij`` is the fraction of pings
        that got through (a Binomial(pings, p_ij) / pings observation, variance
        ``p (1 - p) / pings``).

        Model: a GP over the target position with the SE kernel (paper eq. 3) and
        hyperparameters shared by all locations. The prior mean is ``mean="zero"`` (default; far
        from any observation the prediction falls back to "no link", the right answer for most
        pairs of a large world) or ``mean="constant"`` (the mean of location i's observations,
        eq. 7's prior mean). With ``fit`` the hyperparameters (signal, length, noise) are fitted by
        maximum likelihood (planning.gp.fit_hyperparameters) on ``fit_locations`` sources drawn
        at random and their per-parameter median is shared by all locations; one shared kernel
        keeps the build to one batched Cholesky solve, and link quality varies over space the
        same way everywhere in this radio model. ``hyper`` is the warm start (or, without
        ``fit``, the value used).

        Vectorisation: the targets of every source are grid cells, so with one kernel all the
        GP weight vectors ``alpha_i`` come from one stacked Cholesky solve of (N, m, m). A dense
        map then predicts all (i, j) in one (N, N) x (N, N) matrix product with the kernel
        matrix of the grid (cost ``O(N m^3 + N^3)``, memory N^2); an on-demand map keeps only
        the weights (N x m) and evaluates eq. 7 for the pairs asked for
        (:meth:`probabilities`, O(m) per pair): the meeting plan and the mission only ask for
        the cells robots stand on. The two agree to rounding (about 1e-15).

        Caching (only with an int ``seed``): the result is a deterministic function of the
        centres, free mask, radio, survey settings, hyperparameter settings, seed and the
        obstacle counts seen by the survey; a SHA-256 of those keys an in-memory cache (last 8
        maps) and, with ``cache_dir``, an ``.npz`` file there (the N x N matrix of a dense map,
        only the N x m weights of an on-demand one: 5 MB at 10,000 cells and m = 64).
        Obstacles therefore enter the key through the counts themselves, so any change of the
        world that the survey can see invalidates the entry. The survey counts are always taken
        (one ``count_obstacles`` call of ``N * m`` segments); the GP fit and solve are what the
        cache saves.

        Parameters
        ----------
        centres : array_like, shape (N, 2)
            Cell centres (m).
        radio : RadioModel
            The true radio the survey pings through.
        count_obstacles : callable
            ``count_obstacles(a (k, 2), b (k, 2)) -> (k,)`` int.
        free : array_like of bool, shape (N,), optional
            Cells robots can occupy (default all). Endpoints inside obstacles are never surveyed.
        pilot_samples : int
            Targets surveyed per location (capped at the number of other free cells).
        pings : int
            Pings per surveyed pair.
        hyper : Hyperparameters, optional
            Kernel hyperparameters (warm start when fitting).
        fit : bool
            Fit the hyperparameters (else use ``hyper``, which is then required).
        fit_locations : int
            Sources used for the shared fit.
        mean : {"zero", "constant"}
            Prior mean of each location's GP.
        seed : int or None
            Survey and fit randomness; None disables caching.
        cache_dir : path, optional
            Directory for the on-disk cache (created if missing).
        storage : {"auto", "dense", "on_demand"}
            Keep the N x N matrix :attr:`p` (``"dense"``), or only the GP weights and compute
            pairs on demand (``"on_demand"``); ``"auto"`` (default) is dense up to
            :data:`DENSE_MAX_CELLS` free cells.
        """
        pts = as_points(centres, "centres")
        n = len(pts)
        mask = np.ones(n, dtype=bool) if free is None else np.asarray(free, dtype=bool)
        if mask.shape != (n,):
            raise ValueError(f"free has shape {np.shape(free)}, expected ({n},)")
        sources = np.flatnonzero(mask)
        nf = len(sources)
        if nf < 2:
            raise ValueError(f"need at least 2 free cells for a communication map, got {nf}")
        for name, value in (("pilot_samples", pilot_samples), ("pings", pings)):
            if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 1:
                raise ValueError(f"{name}={value!r}: expected a positive int")
        if isinstance(fit_locations, bool) or not isinstance(fit_locations, int | np.integer):
            raise ValueError(f"fit_locations={fit_locations!r}: expected a positive int")
        if fit_locations < 1:
            raise ValueError(f"fit_locations={fit_locations!r}: expected a positive int")
        if mean not in ("zero", "constant"):
            raise ValueError(f"mean={mean!r}: expected 'zero' or 'constant'")
        if not isinstance(radio, RadioModel):
            raise ValueError(f"radio must be a RadioModel, got {type(radio).__name__}")
        if not fit and hyper is None:
            raise ValueError("fit=False needs hyper (the kernel hyperparameters to use)")
        if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int | np.integer)):
            raise ValueError(f"seed={seed!r}: expected an int or None")
        m = min(int(pilot_samples), nf - 1)
        dense = _dense(storage, nf)

        sample_ss, ping_ss, fit_ss = np.random.SeedSequence(seed).spawn(3)

        local = _pilot_targets(np.random.default_rng(sample_ss), nf, m)
        targets = sources[local]  # (nf, m) cell indices

        a = np.repeat(pts[sources], m, axis=0)
        b = pts[targets.ravel()]
        walls = _count(count_obstacles, a, b)

        key = None
        if seed is not None:
            key = _cache_key(
                pts, mask, radio, m, int(pings), hyper, fit, int(fit_locations), mean, int(seed),
                walls, dense,
            )
            cached = _load_cached(key, cache_dir, n, dense)
            if cached is not None:
                return cached

        true_p = radio.link_probability(a, b, walls)
        ping_rng = np.random.default_rng(ping_ss)
        observations = (ping_rng.binomial(int(pings), true_p) / pings).reshape(nf, m)

        spacing = _spacing(pts[sources])
        extent = float(np.linalg.norm(np.ptp(pts[sources], axis=0)))
        initial = hyper if hyper is not None else _fit_default_hyper(spacing, extent, int(pings))
        offsets = (
            observations.mean(axis=1) if mean == "constant" else np.zeros(nf)
        )  # mu_i per source
        if fit:
            used = _fit_shared(
                pts, targets, observations - offsets[:, None], initial, spacing, extent,
                int(fit_locations), fit_ss,
            )
        else:
            used = initial

        weights = _weights(pts[sources], local, observations, offsets, used)
        if dense:
            p = np.zeros((n, n))
            p[np.ix_(sources, sources)] = _predict_all(pts[sources], local, weights, offsets,
                                                       used)
        else:
            p = None
        result = cls(pts.copy(), mask.copy(), p, used, targets, observations, mean,
                     weights=weights, offsets=offsets)
        if key is not None:
            _store_cached(key, cache_dir, result)
        return result


def _spacing(pts: NDArray[np.float64]) -> float:
    dist, _ = cKDTree(pts).query(pts, k=2)
    return float(np.median(dist[:, 1]))


def _fit_shared(
    pts: NDArray[np.float64],
    targets: NDArray[np.int64],
    centred: NDArray[np.float64],
    initial: Hyperparameters,
    spacing: float,
    extent: float,
    fit_locations: int,
    fit_ss: np.random.SeedSequence,
) -> Hyperparameters:
    """Median of per-location ML fits over a random subset of sources."""
    nf = len(targets)
    rng = np.random.default_rng(fit_ss)
    chosen = np.sort(rng.choice(nf, size=min(fit_locations, nf), replace=False))
    bounds = {
        "signal": (1e-2, 5.0),
        "length": (0.5 * spacing, max(2.0 * extent, spacing)),
        "noise": (1e-3, 1.0),
    }
    fits = []
    for i in chosen:
        result = fit_hyperparameters(
            pts[targets[i]], centred[i], initial=initial, bounds=bounds, restarts=1,
            seed=rng, fit_noise=True,
        )
        if not result.fallback:
            fits.append(result.hyper.as_array())
    if not fits:
        log.warning("communication GP fit fell back to %s at every location", initial)
        return initial
    hyper = Hyperparameters.from_array(np.exp(np.median(np.log(np.array(fits)), axis=0)))
    log.info("communication GPs: shared hyperparameters %s from %d fits", hyper, len(fits))
    return hyper


def _pilot_targets(rng: np.random.Generator, nf: int, m: int) -> NDArray[np.int64]:
    """m distinct other free cells per source, uniformly: the m smallest of nf uniform keys.

    The keys are drawn in blocks of rows (a Generator fills an array in C order, so the
    values are those of one ``rng.random((nf, nf))`` call, bit for bit) so that memory stays
    O(block x nf) instead of nf^2 (800 MB at 10,000 cells).
    """
    block = max(1, _KEY_BLOCK // max(nf, 1))
    out = np.empty((nf, m), dtype=np.intp)
    for lo in range(0, nf, block):
        keys = rng.random((min(block, nf - lo), nf))
        rows = np.arange(keys.shape[0])
        keys[rows, lo + rows] = np.inf  # never the source itself
        if m < nf - 1:
            out[lo : lo + len(rows)] = np.argpartition(keys, m - 1, axis=1)[:, :m]
        else:
            out[lo : lo + len(rows)] = np.argsort(keys, axis=1)[:, :m]
    out.sort(axis=1)
    return out


def _dense(storage: str, nf: int) -> bool:
    """Whether the map keeps the full N x N matrix (``storage``, see :meth:`build`)."""
    if storage not in ("auto", "dense", "on_demand"):
        raise ValueError(f"storage={storage!r}: expected 'auto', 'dense' or 'on_demand'")
    return storage == "dense" or (storage == "auto" and nf <= DENSE_MAX_CELLS)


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
    free_pts: NDArray[np.float64],
    local: NDArray[np.int64],
    alpha: NDArray[np.float64],
    offsets: NDArray[np.float64],
    hyper: Hyperparameters,
) -> NDArray[np.float64]:
    """Eq. 7 for every source at every free cell: one (nf, nf) x (nf, nf) product."""
    nf, _ = local.shape
    scale = -0.5 / hyper.length**2
    weights = np.zeros((nf, nf))
    np.put_along_axis(weights, local, alpha, axis=1)
    sq = np.sum(free_pts**2, axis=1)
    d2_grid = np.maximum(sq[:, None] + sq[None, :] - 2.0 * free_pts @ free_pts.T, 0.0)
    k_grid = hyper.signal**2 * np.exp(d2_grid * scale)
    pred = weights @ k_grid + offsets[:, None]
    return np.clip(pred, 0.0, 1.0)


# --------------------------------------------------------------------------- caching


def _cache_key(
    pts: NDArray[np.float64],
    mask: NDArray[np.bool_],
    radio: RadioModel,
    m: int,
    pings: int,
    hyper: Hyperparameters | None,
    fit: bool,
    fit_locations: int,
    mean: str,
    seed: int,
    walls: NDArray[np.int64],
    dense: bool = True,
) -> str:
    h = hashlib.sha256()
    settings = (
        _CACHE_VERSION, dataclasses.astuple(radio), m, pings,
        None if hyper is None else tuple(hyper.as_array().tolist()), fit, fit_locations, mean,
        seed, pts.shape,
    )
    if not dense:  # dense maps keep the key (and the cache files) of before
        settings = (*settings, "on_demand")
    h.update(repr(settings).encode())
    # the communication GPs are fitted by this code: a change of it is a miss
    h.update(source_fingerprint(FIT_MODULES).encode())
    h.update(np.ascontiguousarray(pts, dtype="<f8").tobytes())
    h.update(np.ascontiguousarray(mask, dtype=np.uint8).tobytes())
    h.update(np.ascontiguousarray(walls, dtype="<i8").tobytes())
    return h.hexdigest()


def _load_cached(
    key: str, cache_dir: str | os.PathLike[str] | None, n: int, dense: bool = True
) -> CommunicationMap | None:
    hit = _memory_cache.get(key)
    if hit is not None:
        _memory_cache.move_to_end(key)
        log.debug("communication map %s from memory", key[:12])
        return hit
    if cache_dir is None:
        return None
    path = Path(cache_dir) / f"commmap-{key[:32]}.npz"
    if not path.exists():
        return None
    try:
        with np.load(path, allow_pickle=False) as data:
            if str(data["key"]) != key or data["centres"].shape != (n, 2):
                return None
            if dense:
                if data["p"].shape != (n, n):
                    return None
                extra = {"p": data["p"]}
            else:
                extra = {"p": None, "weights": data["weights"], "offsets": data["offsets"]}
            p = extra.pop("p")
            result = CommunicationMap(
                data["centres"], data["free"], p, Hyperparameters.from_array(data["hyper"]),
                data["targets"], data["observations"], str(data["mean"]), **extra,
            )
    except (OSError, KeyError, ValueError) as exc:
        log.warning("ignoring unreadable communication-map cache %s: %s", path, exc)
        return None
    log.info("communication map loaded from %s", path)
    _remember(key, result)
    return result


def _remember(key: str, result: CommunicationMap) -> None:
    _memory_cache[key] = result
    _memory_cache.move_to_end(key)
    while len(_memory_cache) > _MEMORY_CACHE_SIZE:
        _memory_cache.popitem(last=False)


def _store_cached(
    key: str, cache_dir: str | os.PathLike[str] | None, result: CommunicationMap
) -> None:
    _remember(key, result)
    if cache_dir is None:
        return
    directory = Path(cache_dir)
    directory.mkdir(parents=True, exist_ok=True)
    path = directory / f"commmap-{key[:32]}.npz"
    # Written whole or not at all, so concurrent builds never see a partial file.
    with atomic_file(path, "wb") as fh:
        # A dense map stores its N x N matrix (as before); an on-demand one its weights.
        arrays = {"p": result.p} if result.dense else {
            "weights": result.weights, "offsets": result.offsets}
        np.savez(
            fh, key=np.array(key), centres=result.centres, free=result.free,
            hyper=result.hyper.as_array(), targets=result.targets,
            observations=result.observations, mean=np.array(result.mean), **arrays,
        )
    log.info("communication map cached in %s", path)
