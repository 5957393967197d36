"""Mission observers: the one-way channel from the mission loop to recorders and monitors.

The mission loop (Algorithm 1 of the paper) reports what happens through the methods of
:class:`MissionObserver`. An observer only *looks*: it receives copies or read-only arrays, never
mutates them, never draws random numbers and never feeds anything back, so a run with any
observer gives the same numbers, bit for bit, as a run with :class:`NullObserver` (the default
when recording is off).

Every method takes keyword arguments only. ``t`` is the simulated mission time in seconds.
Robots are addressed by their index ``0 .. n-1`` in ``robot_names``; grid cells by their index
``0 .. N-1`` into ``centres``. Graph matrices follow the project convention: ``M[u, v]`` concerns
the edge u -> v (v hears u), the diagonal is ignored. The optional methods beyond
:class:`MissionObserver` and the helpers that call them are :mod:`~rmipp.sim.mission.observer_hooks`
(re-exported here).
"""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from typing import Any, ClassVar, Protocol, runtime_checkable

import numpy as np

from rmipp.sim.mission.observer_hooks import (
    ConsensusExchangeObserver,
    FusedMapObserver,
    MeetingOutcomeObserver,
    is_listening,
    report_exchanges,
    report_outcome,
)

__all__ = [
    "OBSERVER_METHODS",
    "ComposedObserver",
    "ConsensusExchangeObserver",
    "FusedMapObserver",
    "MeetingOutcomeObserver",
    "MissionObserver",
    "NullObserver",
    "Obstacle",
    "is_listening",
    "observes",
    "report_exchanges",
    "report_outcome",
]

log = logging.getLogger(__name__)

#: An obstacle as the mission reports it: (centre (2,), half extents (2,), height, yaw).
Obstacle = tuple[np.ndarray, np.ndarray, float, float]

#: The observer methods the mission calls (``close`` excluded), in mission order.
OBSERVER_METHODS: tuple[str, ...] = (
    "on_setup",
    "on_poses",
    "on_plan",
    "on_measurements",
    "on_maps",
    "on_comm_round",
    "on_consensus",
    "on_metrics",
    "on_robot_metrics",
    "on_event",
)


@runtime_checkable
class MissionObserver(Protocol):
    """What the mission loop reports, in the order it happens.

    Implementations must treat every argument as read-only and must not consume randomness.
    """

    def on_setup(
        self,
        *,
        world_size: tuple[float, float],
        obstacles: Sequence[Obstacle],
        cell_size: float,
        grid_shape: tuple[int, int],
        centres: np.ndarray,
        blocked: np.ndarray,
        areas: list[np.ndarray],
        subareas: list[list[np.ndarray]],
        meeting_subareas: list[int | None],
        subarea_scores: list[np.ndarray],
        true_field: np.ndarray,
        robot_names: list[str],
        attacked: list[bool],
        starts: np.ndarray,
        goals: np.ndarray,
        true_signal: float | None = None,
        true_length: float | None = None,
    ) -> None:
        """Static data, once before the mission starts.

        Parameters
        ----------
        world_size : (width, depth) of the world in metres; the world spans [0, w] x [0, d].
        obstacles : (centre (2,), half extents (2,), height, yaw) per box.
        cell_size : grid cell edge in metres.
        grid_shape : (ny, nx).
        centres : (N, 2) cell centres.
        blocked : (N,) bool, cells inside obstacles.
        areas : cell indices of each of the m areas.
        subareas : per area, cell indices of each candidate meeting subarea.
        meeting_subareas : per area, the chosen subarea index (None where no meeting follows).
        subarea_scores : per area, (f,) mean P[(F+1, F+1)-robust] of each subarea.
        true_field : (N,) ground-truth field at the cell centres.
        robot_names, attacked : per robot; attacked robots inject false data.
        starts, goals : (n, 2) start and final goal positions.
        true_signal, true_length : the field's true s_k and l_k (paper eq. 3), when known.
        """
        ...

    def on_poses(self, *, t: float, true_poses: np.ndarray, est_poses: np.ndarray) -> None:
        """(n, 3) true and estimated poses (x, y, yaw) of every robot, at the pose rate."""
        ...

    def on_plan(
        self, *, t: float, area: int, robot: int, path: np.ndarray, q: np.ndarray, gain: float
    ) -> None:
        """A robot's new plan: (k, 2) waypoints through the MI location ``q`` with ``gain``."""
        ...

    def on_measurements(
        self,
        *,
        t: float,
        robot: int,
        positions: np.ndarray,
        values: np.ndarray,
        attacked: bool,
        times: np.ndarray | None = None,
    ) -> None:
        """(k,) readings tagged with the (k, 2) estimated positions they were taken at.

        ``times`` (k,), when given, is the mission time of each reading (all at most ``t``, the
        time they are reported); without it every reading is taken to be from ``t``.
        """
        ...

    def on_maps(self, *, t: float, robot: int, mean: np.ndarray, variance: np.ndarray) -> None:
        """A robot's learned GP mean and variance (N,) at the cell centres (paper eqs. 1-2)."""
        ...

    def on_comm_round(
        self,
        *,
        t: float,
        meeting: int,
        round: int,
        positions: np.ndarray,
        probabilities: np.ndarray,
        realised: np.ndarray,
        union: np.ndarray,
        robust: bool,
    ) -> None:
        """One communication round: (n, n) link probabilities, realised graph, union so far."""
        ...

    def on_consensus(
        self,
        *,
        t: float,
        meeting: int,
        values: np.ndarray,
        rule: str,
        converged: bool,
        probability: float | None = None,
    ) -> None:
        """(iterations + 1, n, 2) history of every robot's (s_k, l_k) in one consensus run.

        ``probability`` is the realised P[(F+1, F+1)-robust] at the robots' positions (eq. 6).
        """
        ...

    def on_metrics(self, *, t: float, metrics: Mapping[str, float | None]) -> None:
        """Team-level scalar metrics; None where a metric does not apply to the run."""
        ...

    def on_robot_metrics(self, *, t: float, robot: int, metrics: Mapping[str, float]) -> None:
        """Per-robot scalar metrics (err_signal, err_length, err_field, rmse, ...)."""
        ...

    def on_event(self, *, t: float, text: str, level: str = "INFO") -> None:
        """A line for the mission log."""
        ...

    def close(self) -> None:
        """End of the mission: flush and release resources. Safe to call twice."""
        ...


def observes(observer: object, method: str) -> bool:
    """True when ``observer`` (for a :class:`ComposedObserver`, one of its observers) has the
    optional observer ``method``: the mission computes what only that method would see only
    then."""
    inner = getattr(observer, "observers", None)
    if isinstance(observer, ComposedObserver) and inner is not None:
        return any(observes(obs, method) for obs in inner)
    return callable(getattr(observer, method, None))


class NullObserver:
    """An observer that does nothing: the default when recording is off.

    It does not listen (:attr:`listening` is False); a subclass, which overrides the methods
    it wants, listens unless it sets ``listening = False`` itself.
    """

    listening: ClassVar[bool] = False

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        if "listening" not in cls.__dict__:
            cls.listening = True

    def on_setup(
        self,
        *,
        world_size: tuple[float, float],
        obstacles: Sequence[Obstacle],
        cell_size: float,
        grid_shape: tuple[int, int],
        centres: np.ndarray,
        blocked: np.ndarray,
        areas: list[np.ndarray],
        subareas: list[list[np.ndarray]],
        meeting_subareas: list[int | None],
        subarea_scores: list[np.ndarray],
        true_field: np.ndarray,
        robot_names: list[str],
        attacked: list[bool],
        starts: np.ndarray,
        goals: np.ndarray,
        true_signal: float | None = None,
        true_length: float | None = None,
    ) -> None:
        """Ignore the static mission data."""

    def on_poses(self, *, t: float, true_poses: np.ndarray, est_poses: np.ndarray) -> None:
        """Ignore poses."""

    def on_plan(
        self, *, t: float, area: int, robot: int, path: np.ndarray, q: np.ndarray, gain: float
    ) -> None:
        """Ignore a plan."""

    def on_measurements(
        self,
        *,
        t: float,
        robot: int,
        positions: np.ndarray,
        values: np.ndarray,
        attacked: bool,
        times: np.ndarray | None = None,
    ) -> None:
        """Ignore measurements."""

    def on_maps(self, *, t: float, robot: int, mean: np.ndarray, variance: np.ndarray) -> None:
        """Ignore maps."""

    def on_fused_map(
        self, *, t: float, robot: int, mean: np.ndarray, variance: np.ndarray
    ) -> None:
        """Ignore a fused map (optional method, :class:`FusedMapObserver`)."""

    def on_comm_round(
        self,
        *,
        t: float,
        meeting: int,
        round: int,
        positions: np.ndarray,
        probabilities: np.ndarray,
        realised: np.ndarray,
        union: np.ndarray,
        robust: bool,
    ) -> None:
        """Ignore a communication round."""

    def on_consensus(
        self,
        *,
        t: float,
        meeting: int,
        values: np.ndarray,
        rule: str,
        converged: bool,
        probability: float | None = None,
    ) -> None:
        """Ignore a consensus run."""

    def on_metrics(self, *, t: float, metrics: Mapping[str, float | None]) -> None:
        """Ignore team metrics."""

    def on_robot_metrics(self, *, t: float, robot: int, metrics: Mapping[str, float]) -> None:
        """Ignore robot metrics."""

    def on_event(self, *, t: float, text: str, level: str = "INFO") -> None:
        """Ignore an event."""

    def close(self) -> None:
        """Nothing to release."""

    def __enter__(self) -> NullObserver:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class ComposedObserver:
    """Fan every call out to several observers, in the order given.

    ``close`` closes all of them even when one fails, then re-raises the first error. Used as a
    context manager, an exception inside the block aborts observers that have an ``abort``
    method (a recorder then leaves no half-written file) and closes the others.
    """

    def __init__(self, *observers: MissionObserver) -> None:
        for i, obs in enumerate(observers):
            missing = [m for m in (*OBSERVER_METHODS, "close") if not callable(getattr(obs, m, 0))]
            if missing:
                raise ValueError(
                    f"observer {i} ({type(obs).__name__}) lacks observer methods {missing}; "
                    "expected an object implementing MissionObserver"
                )
        self.observers: tuple[MissionObserver, ...] = tuple(observers)

    @property
    def listening(self) -> bool:
        """Whether any of the observers listens (:func:`is_listening`)."""
        return any(is_listening(obs) for obs in self.observers)

    def _fan(self, method: str, kwargs: dict[str, Any]) -> None:
        for obs in self.observers:
            getattr(obs, method)(**kwargs)

    def on_setup(self, **kwargs: Any) -> None:
        """Forward the static mission data."""
        self._fan("on_setup", kwargs)

    def on_poses(self, **kwargs: Any) -> None:
        """Forward poses."""
        self._fan("on_poses", kwargs)

    def on_plan(self, **kwargs: Any) -> None:
        """Forward a plan."""
        self._fan("on_plan", kwargs)

    def on_measurements(self, **kwargs: Any) -> None:
        """Forward measurements."""
        self._fan("on_measurements", kwargs)

    def on_maps(self, **kwargs: Any) -> None:
        """Forward maps."""
        self._fan("on_maps", kwargs)

    def on_fused_map(self, **kwargs: Any) -> None:
        """Forward a fused map to the observers that have the optional method."""
        for obs in self.observers:
            method = getattr(obs, "on_fused_map", None)
            if callable(method):
                method(**kwargs)

    def on_consensus_exchanges(self, **kwargs: Any) -> None:
        """Forward consensus exchanges to the observers that have the optional method."""
        self._fan_optional("on_consensus_exchanges", kwargs)

    def on_meeting_outcome(self, **kwargs: Any) -> None:
        """Forward a meeting's record to the observers that have the optional method."""
        self._fan_optional("on_meeting_outcome", kwargs)

    def _fan_optional(self, name: str, kwargs: dict[str, Any]) -> None:
        for obs in self.observers:
            method = getattr(obs, name, None)
            if callable(method):
                method(**kwargs)

    def on_comm_round(self, **kwargs: Any) -> None:
        """Forward a communication round."""
        self._fan("on_comm_round", kwargs)

    def on_consensus(self, **kwargs: Any) -> None:
        """Forward a consensus run."""
        self._fan("on_consensus", kwargs)

    def on_metrics(self, **kwargs: Any) -> None:
        """Forward team metrics."""
        self._fan("on_metrics", kwargs)

    def on_robot_metrics(self, **kwargs: Any) -> None:
        """Forward robot metrics."""
        self._fan("on_robot_metrics", kwargs)

    def on_event(self, **kwargs: Any) -> None:
        """Forward an event."""
        self._fan("on_event", kwargs)

    def close(self) -> None:
        """Close every observer; re-raise the first failure after trying all."""
        self._finish(abort=False)

    def _finish(self, *, abort: bool) -> None:
        first: BaseException | None = None
        for obs in self.observers:
            try:
                stop = getattr(obs, "abort", None) if abort else None
                (stop if callable(stop) else obs.close)()
            except Exception as exc:  # keep closing the others
                log.error("closing observer %s failed: %s", type(obs).__name__, exc)
                first = first or exc
        if first is not None:
            raise first

    def __enter__(self) -> ComposedObserver:
        return self

    def __exit__(self, exc_type: object, exc: object, tb: object) -> None:
        self._finish(abort=exc_type is not None)
