"""Behaviours of compromised robots in consensus: the paper's, stubborn and Byzantine attackers.

The F-total model (LeBlanc et al. 2013; paper Sec. III-A): at most ``F`` compromised robots
anywhere in the team, unknown to the normal ones. :func:`rmipp.resilience.consensus.run_consensus`
calls an :class:`Attacker` for every compromised robot in every round.

References
----------
.. [1] H. J. LeBlanc, H. Zhang, X. Koutsoukos, S. Sundaram, "Resilient asymptotic consensus in
   robust networks", IEEE JSAC 31(4):766-781, 2013. doi:10.1109/JSAC.2013.130413
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["Attacker", "ByzantineAttacker", "PaperAttacker", "StubbornAttacker"]



@runtime_checkable
class Attacker(Protocol):
    """Behaviour of one compromised robot (F-total model, LeBlanc et al. 2013).

    The paper (Sec. III-A) adopts the F-total model: at most F compromised robots in the team.

    The run calls, for the robot it is attached to:

    * ``start(state)`` once: the value the robot holds at round 0, given its entry of
      ``initial``;
    * ``send(t, state, receivers, rng)`` in each round ``t``: the values sent to the robots in
      ``receivers`` (its out-neighbours this round, ascending), shape ``(len(receivers), d)``
      (a ``(d,)`` value is sent to all of them);
    * ``update(t, state, proposed)`` after each round: its new state, given what the rule of the
      run would have made of it (``proposed``).

    ``rng`` is the robot's own generator (spawned from the run's seed).
    """

    def start(self, state: NDArray[np.float64]) -> ArrayLike: ...

    def send(
        self,
        t: int,
        state: NDArray[np.float64],
        receivers: NDArray[np.intp],
        rng: np.random.Generator,
    ) -> ArrayLike: ...

    def update(
        self, t: int, state: NDArray[np.float64], proposed: NDArray[np.float64]
    ) -> ArrayLike: ...


@dataclass(frozen=True)
class PaperAttacker:
    """Protocol-following robot with a corrupted starting value (the paper's attack model).

    In the paper (Sec. III-A) a compromised robot's sensor readings carry a false-data-injection
    offset, so the hyperparameters it learns are corrupted, but it runs the same algorithm as
    everybody: it sends its state to all neighbours and updates it with the run's rule.

    Parameters
    ----------
    offset : array_like, shape (d,) or scalar
        Added to the robot's entry of ``initial`` at round 0 (``epsilon_i``); default 0, for
        when ``initial`` already holds the corrupted value.
    """

    offset: ArrayLike = 0.0

    def start(self, state: NDArray[np.float64]) -> ArrayLike:
        return state + np.asarray(self.offset, dtype=float)

    def send(
        self,
        t: int,
        state: NDArray[np.float64],
        receivers: NDArray[np.intp],
        rng: np.random.Generator,
    ) -> ArrayLike:
        return state

    def update(
        self, t: int, state: NDArray[np.float64], proposed: NDArray[np.float64]
    ) -> ArrayLike:
        return proposed


@dataclass(frozen=True)
class StubbornAttacker:
    """Keeps a constant value and sends it to every neighbour (malicious, LeBlanc et al. 2013).

    A single such robot drags linear consensus to its value (paper Sec. II-C, after eq. 5).

    Parameters
    ----------
    value : array_like, shape (d,) or scalar, optional
        The value held from round 0 on; default: the robot's entry of ``initial``.
    """

    value: ArrayLike | None = None

    def start(self, state: NDArray[np.float64]) -> ArrayLike:
        return state if self.value is None else np.asarray(self.value, dtype=float)

    def send(
        self,
        t: int,
        state: NDArray[np.float64],
        receivers: NDArray[np.intp],
        rng: np.random.Generator,
    ) -> ArrayLike:
        return state

    def update(
        self, t: int, state: NDArray[np.float64], proposed: NDArray[np.float64]
    ) -> ArrayLike:
        return state


@dataclass(frozen=True)
class ByzantineAttacker:
    """Sends different values to different neighbours (Byzantine, LeBlanc et al. 2013).

    Each round every receiver gets either ``low`` or ``high``. With ``split`` given, the robots
    in ``split`` always get ``high`` and all others ``low`` (an attempt to pull two groups
    apart); otherwise each receiver's value is drawn independently, with probability 1/2, from
    the robot's ``rng``. Its own state stays constant.

    Parameters
    ----------
    low, high : array_like, shape (d,) or scalar
        The two values sent.
    split : iterable of int, optional
        Robots that receive ``high``.
    """

    low: ArrayLike
    high: ArrayLike
    split: frozenset[int] | None = field(default=None)

    def __post_init__(self) -> None:
        for name in ("low", "high"):
            v = np.asarray(getattr(self, name), dtype=float)
            if not np.isfinite(v).all():
                raise ValueError(f"ByzantineAttacker {name} must be finite, got {v}")
        if self.split is not None:
            object.__setattr__(self, "split", frozenset(int(i) for i in self.split))

    def start(self, state: NDArray[np.float64]) -> ArrayLike:
        return state

    def send(
        self,
        t: int,
        state: NDArray[np.float64],
        receivers: NDArray[np.intp],
        rng: np.random.Generator,
    ) -> ArrayLike:
        d = state.shape[0]
        low = np.broadcast_to(np.asarray(self.low, dtype=float), (d,))
        high = np.broadcast_to(np.asarray(self.high, dtype=float), (d,))
        if self.split is not None:
            up = np.array([int(r) in self.split for r in receivers], dtype=bool)
        else:
            up = rng.random(len(receivers)) < 0.5
        return np.where(up[:, None], high, low)

    def update(
        self, t: int, state: NDArray[np.float64], proposed: NDArray[np.float64]
    ) -> ArrayLike:
        return state
