"""The true radio: a COST 231 multi-wall link model with log-normal shadowing.

:class:`RadioModel` is the ground truth of communication (the communication GPs that the
planner learns from it are :class:`rmipp.sim.physics.comms.CommunicationMap`). The log-distance
path loss plus a loss per obstacle crossed, with log-normal shadowing, gives a closed-form link
success probability; realised communication graphs during a mission are drawn from it at the
robots' *true* positions (:meth:`RadioModel.sample_graph`), each directed edge an independent
Bernoulli trial (paper Assumption 1).

Obstacles enter only through a callable ``count_obstacles(a (k, 2), b (k, 2)) -> (k,) int``
(``sim.world.World.count_obstacles`` in a mission, an analytic counter in tests), so this
module does not depend on PyBullet.

References
----------
COST Action 231, "Digital mobile radio towards future generation systems", final report,
European Commission, 1999, ch. 4.7 (multi-wall model).
T. S. Rappaport, *Wireless Communications*, 2nd ed., 2002, sec. 4.9-4.10 (log-distance path loss,
log-normal shadowing).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rmipp.sim.physics.geometry import as_points

__all__ = ["ObstacleCounter", "RadioModel"]

#: ``count_obstacles(a (k, 2), b (k, 2)) -> (k,)`` number of obstacles each segment crosses.
ObstacleCounter = Callable[[NDArray[np.float64], NDArray[np.float64]], ArrayLike]

def _count(count_obstacles: ObstacleCounter, a: NDArray, b: NDArray) -> NDArray[np.int64]:
    """Call the obstacle counter and check what it returns."""
    if len(a) == 0:
        return np.zeros(0, dtype=np.int64)
    raw = np.asarray(count_obstacles(a, b))
    if raw.shape != (len(a),):
        raise ValueError(
            f"count_obstacles returned shape {raw.shape}, expected ({len(a)},) for {len(a)} pairs"
        )
    walls = raw.astype(np.int64)
    if not np.array_equal(walls, raw) or np.any(walls < 0):
        raise ValueError("count_obstacles must return non-negative integer counts")
    return walls


# --------------------------------------------------------------------------- true radio


@dataclass(frozen=True)
class RadioModel:
    """COST 231 multi-wall path loss with log-normal shadowing (the true radio).

    Path loss at distance ``d`` through ``W`` obstacles (COST 231 multi-wall model, one wall
    type)::

        PL(d, W) = PL(d0) + 10 n log10(max(d, d0) / d0) + W L_w      [dB]

    and a link succeeds when the received power clears the receiver sensitivity under
    log-normal shadowing ``X ~ N(0, sigma^2)`` (dB)::

        P_tx - PL(d, W) - X >= S,

    so its probability has the closed form

        p(d, W) = Phi((P_tx - PL(d, W) - S) / sigma)

    with ``Phi`` the standard normal CDF. The model is reciprocal (``p`` is symmetric in the
    endpoints); matrices still follow the directed convention ``P[u, v]`` = probability that
    u's message reaches v, and realised edges are drawn independently in each direction (paper
    Assumption 1).

    Defaults are for 1 m grid cells (2.4 GHz, indoor): ``PL(1 m) = 40 dB`` (free space),
    exponent 3, 0 dBm transmit power, -70 dBm sensitivity and 4 dB shadowing give
    ``p = 0.99`` at 5 m, 0.5 at 10 m, 0.09 at 15 m and 0.01 at 20 m with no obstacle; each
    obstacle costs 6 dB (a 5 m link through one wall: p = 0.77, two walls: 0.23). For other
    cell sizes, scale ``reference_distance`` or use :meth:`range_for`.

    Parameters
    ----------
    tx_power_dbm : float
        Transmit power P_tx (dBm).
    sensitivity_dbm : float
        Receiver sensitivity S (dBm).
    reference_loss_db : float
        PL(d0), the loss at the reference distance (dB).
    reference_distance : float
        d0 (m), > 0; closer links have the loss of d0.
    path_loss_exponent : float
        n, > 0 (2 in free space, 2-4 indoors).
    wall_loss_db : float
        L_w, loss per obstacle crossed (dB), >= 0.
    shadowing_std_db : float
        sigma, standard deviation of the shadowing (dB), > 0.
    """

    tx_power_dbm: float = 0.0
    sensitivity_dbm: float = -70.0
    reference_loss_db: float = 40.0
    reference_distance: float = 1.0
    path_loss_exponent: float = 3.0
    wall_loss_db: float = 6.0
    shadowing_std_db: float = 4.0

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            try:
                number = float(value)
            except (TypeError, ValueError):
                raise ValueError(f"RadioModel.{f.name}={value!r}: expected a number") from None
            if not math.isfinite(number):
                raise ValueError(f"RadioModel.{f.name}={value!r}: expected a finite number")
            object.__setattr__(self, f.name, number)
        if self.path_loss_exponent <= 0.0:
            raise ValueError(
                f"RadioModel.path_loss_exponent={self.path_loss_exponent!r}: expected > 0 "
                "(loss must grow with distance)"
            )
        if self.shadowing_std_db <= 0.0:
            raise ValueError(
                f"RadioModel.shadowing_std_db={self.shadowing_std_db!r}: expected sigma > 0"
            )
        if self.reference_distance <= 0.0:
            raise ValueError(
                f"RadioModel.reference_distance={self.reference_distance!r}: expected > 0"
            )
        if self.wall_loss_db < 0.0:
            raise ValueError(f"RadioModel.wall_loss_db={self.wall_loss_db!r}: expected >= 0")

    # -- closed form ---------------------------------------------------------------------------

    def path_loss(self, distance: ArrayLike, walls: ArrayLike = 0) -> NDArray[np.float64]:
        """Multi-wall path loss PL(d, W) in dB (elementwise, broadcasting)."""
        d = np.asarray(distance, dtype=float)
        w = np.asarray(walls, dtype=float)
        if np.any(d < 0) or not np.all(np.isfinite(d)):
            raise ValueError("distance must be finite and >= 0")
        if np.any(w < 0) or not np.all(np.isfinite(w)):
            raise ValueError("walls must be finite counts >= 0")
        ratio = np.maximum(d, self.reference_distance) / self.reference_distance
        return (
            self.reference_loss_db
            + 10.0 * self.path_loss_exponent * np.log10(ratio)
            + w * self.wall_loss_db
        )

    def margin(self, distance: ArrayLike, walls: ArrayLike = 0) -> NDArray[np.float64]:
        """Mean link margin ``P_tx - PL(d, W) - S`` in dB."""
        return self.tx_power_dbm - self.path_loss(distance, walls) - self.sensitivity_dbm

    def success_probability(
        self, distance: ArrayLike, walls: ArrayLike = 0
    ) -> NDArray[np.float64]:
        """``Phi(margin / sigma)`` as a function of distance and obstacle count."""
        from scipy.special import ndtr  # here, so that scenario validation loads no scipy

        return ndtr(self.margin(distance, walls) / self.shadowing_std_db)

    def link_probability(
        self, a: ArrayLike, b: ArrayLike, walls: ArrayLike
    ) -> NDArray[np.float64]:
        """Success probability of the links ``a[t] -> b[t]`` crossing ``walls[t]`` obstacles.

        Parameters
        ----------
        a, b : array_like, shape (k, 2)
        walls : array_like, shape (k,) or scalar

        Returns
        -------
        numpy.ndarray, shape (k,)
        """
        pa, pb = as_points(a, "a"), as_points(b, "b")
        if pa.shape != pb.shape:
            raise ValueError(f"a and b must have the same shape, got {pa.shape} and {pb.shape}")
        w = np.broadcast_to(np.asarray(walls), (len(pa),))
        return self.success_probability(np.linalg.norm(pa - pb, axis=1), w)

    def range_for(self, probability: float, walls: int = 0) -> float:
        """Distance at which the success probability drops to ``probability`` (inverse of p)."""
        if not 0.0 < probability < 1.0:
            raise ValueError(f"probability={probability!r}: expected 0 < probability < 1")
        from scipy.special import ndtri

        budget = (
            self.tx_power_dbm
            - self.sensitivity_dbm
            - self.shadowing_std_db * float(ndtri(probability))
            - self.reference_loss_db
            - walls * self.wall_loss_db
        )
        return self.reference_distance * 10.0 ** (budget / (10.0 * self.path_loss_exponent))

    # -- teams ---------------------------------------------------------------------------------

    def probability_matrix(
        self, positions: ArrayLike, count_obstacles: ObstacleCounter
    ) -> NDArray[np.float64]:
        """True link probabilities ``P[u, v]`` between all robots (diagonal 0).

        Obstacles are counted once per unordered pair (the model is reciprocal).

        Parameters
        ----------
        positions : array_like, shape (n, 2)
        count_obstacles : callable
            ``count_obstacles(a, b) -> (k,)`` obstacle counts.

        Returns
        -------
        numpy.ndarray, shape (n, n)
        """
        pos = as_points(positions, "positions")
        n = len(pos)
        iu, ju = np.triu_indices(n, k=1)
        walls = _count(count_obstacles, pos[iu], pos[ju])
        prob = np.zeros((n, n))
        upper = self.success_probability(np.linalg.norm(pos[iu] - pos[ju], axis=1), walls)
        prob[iu, ju] = upper
        prob[ju, iu] = upper
        return prob

    def sample_graph(
        self,
        positions: ArrayLike,
        count_obstacles: ObstacleCounter,
        rng: np.random.Generator,
        *,
        rounds: int | None = None,
    ) -> NDArray[np.bool_]:
        """Realised directed communication graph(s) at the robots' true positions.

        Every directed edge ``u -> v`` exists independently with probability ``P[u, v]``
        (paper Assumption 1); the diagonal is False.

        Parameters
        ----------
        positions : array_like, shape (n, 2)
        count_obstacles : callable
        rng : numpy.random.Generator
        rounds : int or None
            None for one graph ``(n, n)``; an int ``M`` for ``M`` independent communication rounds
            at the same positions, shape ``(M, n, n)``.
        """
        if not isinstance(rng, np.random.Generator):
            raise ValueError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
        prob = self.probability_matrix(positions, count_obstacles)
        n = len(prob)
        if rounds is None:
            adjacency = rng.random((n, n)) < prob
        else:
            if isinstance(rounds, bool) or not isinstance(rounds, int | np.integer) or rounds < 1:
                raise ValueError(f"rounds={rounds!r}: expected a positive int or None")
            adjacency = rng.random((int(rounds), n, n)) < prob
        idx = np.arange(n)
        adjacency[..., idx, idx] = False
        return adjacency
