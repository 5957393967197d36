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

import logging
import os

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree

from rmipp.planning.gp import Hyperparameters, fit_hyperparameters
from rmipp.sim.physics.comms_cache import (
    FIT_MODULES,
    _cache_key,
    _load_cached,
    _store_cached,
    clear_memory_cache,
)
from rmipp.sim.physics.comms_prediction import (
    _evaluate,
    _fit_default_hyper,
    _predict_all,
    _spacing,
    _weights,
)
from rmipp.sim.physics.geometry import as_points
from rmipp.sim.physics.radio import ObstacleCounter, RadioModel, _count

__all__ = [
    "DENSE_MAX_CELLS",
    "FIT_MODULES",
    "CommunicationMap",
    "ObstacleCounter",
    "RadioModel",
    "clear_memory_cache",
]

log = logging.getLogger(__name__)

#: ``storage="auto"`` keeps the dense N x N matrix up to this many free cells (8 MiB of
#: float64; the shipped worlds have at most 625 cells), and evaluates pairs on demand above.
DENSE_MAX_CELLS = 1024
#: Pilot-target keys are drawn this many at a time (64 MiB of float64).
_KEY_BLOCK = 8 * 1024**2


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
            out[ok] = _evaluate(self.centres, self.sources, self.targets, self.weights,
                                self.offsets, self.hyper, rows, cols)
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
        cls, centres: ArrayLike, radio: RadioModel, count_obstacles: ObstacleCounter, *,
        free: ArrayLike | None = None, pilot_samples: int = 64, pings: int = 20,
        hyper: Hyperparameters | None = None, fit: bool = True, fit_locations: int = 12,
        mean: str = "zero", seed: int | None = 0,
        cache_dir: str | os.PathLike[str] | None = None, storage: str = "auto",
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
        at random and their per-parameter median is shared by all locations
        (:mod:`~rmipp.sim.physics.comms_prediction`: one batched Cholesky solve of every location's
        GP). ``hyper`` is the warm start (or, without ``fit``, the value used).

        Caching (only with an int ``seed``; :mod:`~rmipp.sim.physics.comms_cache`): keyed on
        every input and on the obstacle counts the survey saw (always taken: one
        ``count_obstacles`` call of ``N * m`` segments), in memory and, with ``cache_dir``, on
        disk; the GP fit and solve are what it saves.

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
        mask = _check_build(pts, free, radio, pilot_samples, pings, hyper, fit, fit_locations,
                            mean, seed)
        n, sources = len(pts), np.flatnonzero(mask)
        nf = len(sources)
        m = min(int(pilot_samples), nf - 1)
        dense = _dense(storage, nf)

        sample_ss, ping_ss, fit_ss = np.random.SeedSequence(seed).spawn(3)

        local = _pilot_targets(np.random.default_rng(sample_ss), nf, m)
        targets = sources[local]  # (nf, m) cell indices
        a, b = np.repeat(pts[sources], m, axis=0), pts[targets.ravel()]
        walls = _count(count_obstacles, a, b)

        key = None
        if seed is not None:
            key = _cache_key(
                pts, mask, radio, m, int(pings), hyper, fit, int(fit_locations), mean, int(seed),
                walls, dense,
            )
            cached = _load_cached(key, cache_dir, n, dense, cls)
            if cached is not None:
                return cached

        true_p = radio.link_probability(a, b, walls)
        observations = np.random.default_rng(ping_ss).binomial(int(pings), true_p) / pings
        observations = observations.reshape(nf, m)
        offsets = observations.mean(axis=1) if mean == "constant" else np.zeros(nf)  # mu_i
        used = _shared_hyper(pts, sources, targets, observations - offsets[:, None], hyper, fit,
                             int(pings), int(fit_locations), fit_ss)

        weights = _weights(pts[sources], local, observations, offsets, used)
        p = _predict_all(n, pts, sources, local, weights, offsets, used) if dense else None
        result = cls(pts.copy(), mask.copy(), p, used, targets, observations, mean,
                     weights=weights, offsets=offsets)
        if key is not None:
            _store_cached(key, cache_dir, result)
        return result


def _check_build(
    pts: NDArray[np.float64],
    free: ArrayLike | None,
    radio: RadioModel,
    pilot_samples: int,
    pings: int,
    hyper: Hyperparameters | None,
    fit: bool,
    fit_locations: int,
    mean: str,
    seed: int | None,
) -> NDArray[np.bool_]:
    """The free mask of :meth:`CommunicationMap.build`'s arguments, or ValueError naming the
    first bad one."""
    n = len(pts)
    mask = np.ones(n, dtype=bool) if free is None else np.asarray(free, dtype=bool)
    if mask.shape != (n,):
        raise ValueError(f"free has shape {np.shape(free)}, expected ({n},)")
    nf = int(np.count_nonzero(mask))
    if nf < 2:
        raise ValueError(f"need at least 2 free cells for a communication map, got {nf}")
    counts = (("pilot_samples", pilot_samples), ("pings", pings), ("fit_locations", fit_locations))
    for name, value in counts:
        if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 1:
            raise ValueError(f"{name}={value!r}: expected a positive int")
    if mean not in ("zero", "constant"):
        raise ValueError(f"mean={mean!r}: expected 'zero' or 'constant'")
    if not isinstance(radio, RadioModel):
        raise ValueError(f"radio must be a RadioModel, got {type(radio).__name__}")
    if not fit and hyper is None:
        raise ValueError("fit=False needs hyper (the kernel hyperparameters to use)")
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int | np.integer)):
        raise ValueError(f"seed={seed!r}: expected an int or None")
    return mask


def _shared_hyper(
    pts: NDArray[np.float64],
    sources: NDArray[np.int64],
    targets: NDArray[np.int64],
    centred: NDArray[np.float64],
    hyper: Hyperparameters | None,
    fit: bool,
    pings: int,
    fit_locations: int,
    fit_ss: np.random.SeedSequence,
) -> Hyperparameters:
    """The kernel hyperparameters of every location: ``hyper`` (or the default warm start),
    fitted to the centred observations when ``fit`` (:func:`_fit_shared`)."""
    spacing = _spacing(pts[sources])
    extent = float(np.linalg.norm(np.ptp(pts[sources], axis=0)))
    initial = hyper if hyper is not None else _fit_default_hyper(spacing, extent, pings)
    if not fit:
        return initial
    return _fit_shared(pts, targets, centred, initial, spacing, extent, fit_locations, fit_ss)


def _dense(storage: str, nf: int) -> bool:
    """Whether the map keeps the full N x N matrix (``storage``, see :meth:`build`)."""
    if storage not in ("auto", "dense", "on_demand"):
        raise ValueError(f"storage={storage!r}: expected 'auto', 'dense' or 'on_demand'")
    return storage == "dense" or (storage == "auto" and nf <= DENSE_MAX_CELLS)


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
    """Median of per-location ML fits over a random subset of sources.

    One kernel shared by all locations keeps the build to one batched Cholesky solve
    (:func:`_weights`), and link quality varies over space the same way everywhere in this
    radio model."""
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
