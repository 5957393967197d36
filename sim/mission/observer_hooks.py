"""The optional observer methods beyond :class:`~rmipp.sim.mission.observer.MissionObserver`.

Map fusion's fused maps (:class:`FusedMapObserver`), the exchanges inside every consensus
iteration (:class:`ConsensusExchangeObserver`) and every meeting's record
(:class:`MeetingOutcomeObserver`): the mission looks each method up on the observer and calls it
only when it is there (:func:`report_outcome`, :func:`report_exchanges`), so an observer without
them costs nothing and keeps working. :func:`is_listening` says whether an observer wants the
mission's reports at all. All re-exported by :mod:`rmipp.sim.mission.observer`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

import numpy as np

if TYPE_CHECKING:
    from rmipp.resilience.consensus import Exchanges

__all__ = [
    "ConsensusExchangeObserver",
    "FusedMapObserver",
    "MeetingOutcomeObserver",
    "is_listening",
    "report_exchanges",
    "report_outcome",
]


@runtime_checkable
class FusedMapObserver(Protocol):
    """The optional observer method of map fusion (``[fusion]``, beyond the paper).

    Not part of :class:`MissionObserver`: an observer without it is never called for fused
    maps (the mission looks it up with ``getattr``), so existing observers keep working.
    """

    def on_fused_map(
        self, *, t: float, robot: int, mean: np.ndarray, variance: np.ndarray
    ) -> None:
        """A robot's fused map (N,) at the cell centres, built from its own readings, the
        pilot readings and the peers' readings it accepted (:mod:`rmipp.sim.mission.fusion`)."""
        ...


def is_listening(observer: object) -> bool:
    """Whether ``observer`` wants the mission's reports: its ``listening`` attribute, True when
    it has none. The mission computes what only an observer reads (the true field at every
    cell, the maps) for a listening one only; the numbers are the same either way."""
    return bool(getattr(observer, "listening", True))


@runtime_checkable
class ConsensusExchangeObserver(Protocol):
    """The optional observer method that sees inside every consensus iteration.

    Not part of :class:`MissionObserver`: the mission asks for the per-iteration exchanges only
    when the observer has this method (:func:`observes`), so observers without it cost nothing
    and keep working.
    """

    def on_consensus_exchanges(
        self,
        *,
        t: float,
        meeting: int,
        rule: str,
        F: int,
        received: np.ndarray,
        kept: np.ndarray,
    ) -> None:
        """What every robot received and kept in each iteration of a meeting's consensus.

        ``received`` (iterations, n, n, 2): ``received[it, j, i, k]`` is component k of
        (s_k, l_k) that robot i used from robot j in iteration ``it``, NaN where it had none
        (robots absent from the meeting have none); ``kept`` (iterations, n, n, 2) bool: True
        where i averaged it in, so finite and not kept means trimmed by W-MSR (LeBlanc et al.
        2013), which trims up to ``F`` values on each side. Iteration ``it`` starts from row
        ``it`` of the ``values`` history that :meth:`MissionObserver.on_consensus` received
        (:class:`rmipp.resilience.consensus.Exchanges`).
        """
        ...


@runtime_checkable
class MeetingOutcomeObserver(Protocol):
    """The optional observer method that receives every meeting's record.

    Not part of :class:`MissionObserver` (the mission looks it up with ``getattr``).
    """

    def on_meeting_outcome(self, *, t: float, meeting: int, outcome: Mapping[str, Any]) -> None:
        """The record of a meeting as the result holds it: the fields of
        :class:`rmipp.sim.mission.results.MeetingOutcome` by name (planned and realised P_r and
        rounds at sb*, the same at the random subarea sb^r, consensus rule and outcome)."""
        ...


def report_outcome(observer: object, *, t: float, meeting: int, outcome: object) -> None:
    """Hand a meeting's record (a dataclass) to ``observer`` as a dict, if it has
    ``on_meeting_outcome``."""
    method = getattr(observer, "on_meeting_outcome", None)
    if callable(method):
        method(t=t, meeting=meeting, outcome=dataclasses.asdict(outcome))  # type: ignore[arg-type]


def report_exchanges(
    observer: object,
    *,
    t: float,
    meeting: int,
    rule: str,
    F: int,
    exchanges: Exchanges | None,
    present: np.ndarray,
    n: int,
) -> None:
    """Hand a consensus run's :class:`~rmipp.resilience.consensus.Exchanges` among the
    ``present`` robots to ``observer`` as full-team arrays, if it has
    ``on_consensus_exchanges`` and there are exchanges."""
    method = getattr(observer, "on_consensus_exchanges", None)
    if exchanges is None or not callable(method):
        return
    present = np.asarray(present, dtype=np.intp)
    rounds, _, _, d = exchanges.received.shape
    received = np.full((rounds, n, n, d), np.nan)
    kept = np.zeros((rounds, n, n, d), dtype=bool)
    grid = np.ix_(np.arange(rounds), present, present, np.arange(d))
    received[grid] = exchanges.received
    kept[grid] = exchanges.kept
    for arr in (received, kept):
        arr.setflags(write=False)
    method(t=t, meeting=meeting, rule=rule, F=int(F), received=received, kept=kept)
