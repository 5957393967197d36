"""Progress on standard error for long command-line steps: a tqdm bar, or plain lines.

On a terminal the bar is tqdm's (with its estimate of the time left); when standard error is not a
terminal (a log file, CI) every report is one plain line, at most one per ``interval`` seconds
plus the last one, so that logs stay readable. ``enabled=False`` (``--no-progress``) prints
nothing. Use as a context manager whose value is a ``progress(done, total)`` callable, the form
the library functions accept.
"""

from __future__ import annotations

import sys
import time
from types import TracebackType
from typing import TextIO

from tqdm import tqdm

__all__ = ["Progress"]


class Progress:
    """``with Progress("P_r", enabled) as report: f(..., progress=report)``.

    Parameters
    ----------
    label : str
        What is counted (shown before the figures).
    enabled : bool
        False prints nothing.
    stream : file, optional
        Defaults to ``sys.stderr``.
    interval : float
        Seconds between plain lines.
    unit : str
        Unit of the count.
    """

    def __init__(
        self,
        label: str,
        enabled: bool = True,
        stream: TextIO | None = None,
        interval: float = 5.0,
        unit: str = "graphs",
    ) -> None:
        self.label, self.enabled, self.interval, self.unit = label, enabled, interval, unit
        self.stream = sys.stderr if stream is None else stream
        self.bar: tqdm | None = None
        self.start = self.last = 0.0
        self.done = self.total = 0

    def __enter__(self) -> Progress:
        self.start = self.last = time.monotonic()
        return self

    def __call__(self, done: int, total: int) -> None:
        if not self.enabled:
            return
        self.done, self.total = done, total
        if self.stream.isatty():
            if self.bar is None:
                self.bar = tqdm(total=total, desc=self.label, unit=self.unit, file=self.stream)
            self.bar.update(done - self.bar.n)
            return
        now = time.monotonic()
        if now - self.last >= self.interval or done >= total:
            self.last = now
            self._line(now)

    def _line(self, now: float) -> None:
        elapsed = now - self.start
        pct = 100.0 * self.done / self.total if self.total else 100.0
        left = elapsed * (self.total - self.done) / self.done if self.done else float("nan")
        print(
            f"{self.label}: {self.done}/{self.total} {self.unit} ({pct:.0f} %), "
            f"{elapsed:.1f} s, about {left:.0f} s left",
            file=self.stream,
            flush=True,
        )

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if self.bar is not None:
            self.bar.close()
