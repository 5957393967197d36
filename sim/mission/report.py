"""What a mission tells the outside while it runs: events, progress, steps, and its observer.

The stages of the loop report through one :class:`Reporter`: an event goes to the ``logging``
log (:data:`EVENT_LOGGER`), the progress callback and the observer (:meth:`Reporter.event`); a
new stage of the mission to the step callback (:meth:`Reporter.step`); everything else to the
observer directly (:attr:`Reporter.observer`) or through the optional hooks
(:meth:`Reporter.consensus_exchanges`, :meth:`Reporter.meeting_outcome`), but only when it
listens (:attr:`Reporter.listening`, from :func:`rmipp.sim.mission.observer.is_listening`):
what only an observer would read (the true field at every cell, the maps, the full-team arrays
of a meeting, the consensus exchanges) is not computed for one that does not. None of it
changes a number of the mission.

The observer hears nothing before ``on_setup``: events that happen earlier (building the
communication map and the meeting plan) are kept and sent right after it
(:meth:`Reporter.setup`).
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rmipp.resilience.consensus import Exchanges
from rmipp.sim.mission.observer import (
    MissionObserver,
    is_listening,
    observes,
    report_exchanges,
    report_outcome,
)
from rmipp.sim.mission.results import MeetingOutcome

__all__ = ["EVENT_LOGGER", "ProgressCallback", "Reporter", "StepCallback"]

#: The mission's event log keeps the name it has always had (the command line filters it).
EVENT_LOGGER = "rmipp.sim.mission.loop"
log = logging.getLogger(EVENT_LOGGER)

#: ``progress(text)``: a short text at every stage.
ProgressCallback = Callable[[str], None]
#: ``on_step(done, total, text)``: a step of the mission starts.
StepCallback = Callable[[int, int, str], None]


class Reporter:
    """The channel from one run of the mission to its observer, progress and step callbacks.

    Parameters
    ----------
    observer : MissionObserver
        Receives the run as it happens (read-only arguments).
    progress : callable, optional
        ``progress(text)`` at every event.
    on_step : callable, optional
        ``on_step(done, total, text)`` when a step starts and ``(total, total, "done")`` at
        the end.
    steps_total : int
        The number of steps the mission reports.
    """

    def __init__(
        self,
        observer: MissionObserver,
        progress: ProgressCallback | None = None,
        on_step: StepCallback | None = None,
        steps_total: int = 0,
    ) -> None:
        self.observer = observer
        self.listening = is_listening(observer)
        self.progress = progress
        self.on_step = on_step
        self.steps_total = steps_total
        self.steps_done = 0
        self._early: list[tuple[float, str, str]] | None = [] if self.listening else None

    @property
    def silent(self) -> bool:
        """Nobody hears the run: no listening observer, no progress and no step callback."""
        return not self.listening and self.progress is None and self.on_step is None

    def event(self, text: str, level: str = "INFO", *, t: float) -> None:
        """Log ``text`` at mission time ``t`` (``level``: INFO or WARN)."""
        log.log(getattr(logging, level, logging.INFO), text)
        if self.listening:
            if self._early is None:
                self.observer.on_event(t=t, text=text, level=level)
            else:  # the observer hears nothing before on_setup: keep until then
                self._early.append((t, text, level))
        if self.progress is not None:
            self.progress(text)

    def warner(self, t: float) -> Callable[[str], None]:
        """A ``warn(text)`` for the faults' hooks: a WARN event at time ``t``."""
        return lambda text: self.event(text, "WARN", t=t)

    def step(self, text: str, *, t: float, event: bool = True) -> None:
        """A new step starts: tell ``on_step`` (done, total, text) and, with ``event``, log it."""
        if self.on_step is not None:
            self.on_step(self.steps_done, self.steps_total, text)
        self.steps_done += 1
        if event:
            self.event(text, t=t)

    def done(self) -> None:
        """The mission is over: ``on_step(total, total, "done")``."""
        self.steps_done = self.steps_total
        if self.on_step is not None:
            self.on_step(self.steps_done, self.steps_total, "done")

    def wants(self, method: str) -> bool:
        """Whether a listening observer has the optional observer ``method``."""
        return self.listening and observes(self.observer, method)

    def consensus_exchanges(self, *, t: float, meeting: int, rule: str, F: int,
                            exchanges: Exchanges | None, present: NDArray[np.intp],
                            n: int) -> None:
        """What every robot received and kept in a meeting's consensus, as full-team arrays,
        to an observer with ``on_consensus_exchanges``."""
        if self.listening:
            report_exchanges(self.observer, t=t, meeting=meeting, rule=rule, F=F,
                             exchanges=exchanges, present=present, n=n)

    def meeting_outcome(self, *, t: float, meeting: int, outcome: MeetingOutcome) -> None:
        """A meeting's record, to an observer with ``on_meeting_outcome``."""
        if self.listening:
            report_outcome(self.observer, t=t, meeting=meeting, outcome=outcome)

    def setup(self, scene: Callable[[], dict[str, Any]]) -> None:
        """Send the static scene (``scene()``, built only for a listening observer), then the
        events that happened before it."""
        if not self.listening:
            return
        self.observer.on_setup(**scene())
        early, self._early = self._early or [], None
        for t, text, level in early:
            self.observer.on_event(t=t, text=text, level=level)
