"""Progress of long work on standard error: a tqdm bar on a terminal, plain lines otherwise.

Display only: the elapsed time and the estimate of the time left are wall-clock and never enter a
result. On a terminal the bar is tqdm's, redrawn in place. Elsewhere (a log file, CI) each report
is one plain line, printed when the count passes another 5 % of the total, when ``every`` seconds
have gone by since the last line, and at the end, so that logs stay short and readable.
``enabled=False`` (``--no-progress``) prints nothing.

Two ways to feed it, one per kind of caller:

- ``update(ok)`` once per finished item: experiment runs, which can fail (failures are counted);
- ``report(done, total)``: the callback the library functions take (``progress=bar.report``),
  where the caller learns the total only from the first call.
"""

from __future__ import annotations

import math
import sys
import time
from types import TracebackType
from typing import TextIO

from tqdm import tqdm

__all__ = ["Progress"]

STEPS = 20
"""Plain lines per run of work, at most, besides the time-driven ones (one per 5 %)."""


class Progress:
    """``with Progress(n, label="runs") as bar: ... bar.update(ok)``.

    Parameters
    ----------
    total : int
        Items to do; ``report`` replaces it with the total the callback gives.
    label : str
        What is counted, shown first (``"[1/5] paper_n4_f1"``, ``"P_r samples"``).
    unit : str
        Unit of the count.
    stream : file, optional
        Defaults to ``sys.stderr``; a bar is drawn only when ``stream.isatty()``.
    enabled : bool
        False prints nothing.
    every : float
        Seconds after which a plain line is printed even without 5 % more done.
    """

    def __init__(
        self,
        total: int = 0,
        *,
        label: str = "",
        unit: str = "runs",
        stream: TextIO | None = None,
        enabled: bool = True,
        every: float = 30.0,
    ) -> None:
        self.total = total
        self.label = label
        self.unit = unit
        self.stream = sys.stderr if stream is None else stream
        self.enabled = enabled
        self.every = every
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.done = 0
        self.failed = 0
        self.start = time.monotonic()
        self._last_time = -math.inf
        self._last_step = -1
        self._bar: tqdm | None = None

    def __enter__(self) -> Progress:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    @property
    def finished(self) -> bool:
        return self.done >= self.total

    def text(self) -> str:
        """The plain line: count, share, elapsed time, estimated time left (and failures)."""
        elapsed = time.monotonic() - self.start
        rate = self.done / elapsed if elapsed > 0 else 0.0
        left = (self.total - self.done) / rate if rate > 0 else math.nan
        pct = 100.0 * self.done / self.total if self.total else 100.0
        fail = f", {self.failed} failed" if self.failed else ""
        prefix = f"{self.label}: " if self.label else ""
        return (
            f"{prefix}{self.done}/{self.total} {self.unit} ({pct:.0f}%{fail}), "
            f"{_clock(elapsed)} elapsed, ETA {'?' if math.isnan(left) else _clock(left)}"
        )

    def note(self, text: str) -> None:
        """A one-off line (a long step before the work starts), above the bar on a terminal."""
        if not self.enabled:
            return
        prefix = f"{self.label}: " if self.label else ""
        if self._bar is not None:
            self._bar.write(f"{prefix}{text}", file=self.stream)
        else:
            self.stream.write(f"{prefix}{text}\n")
            self.stream.flush()

    def update(self, ok: bool = True) -> None:
        """One more item done (``ok=False``: it failed)."""
        self.done += 1
        self.failed += int(not ok)
        self._show(failure=not ok)

    def report(self, done: int, total: int) -> None:
        """The library callback: ``done`` of ``total`` items are finished."""
        self.done, self.total = done, total
        self._show(failure=False)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None

    def _show(self, failure: bool) -> None:
        if not self.enabled:
            return
        if self.tty:
            if self._bar is None:
                self._bar = tqdm(
                    total=self.total, desc=self.label or None, unit=self.unit, file=self.stream,
                    smoothing=0.05, mininterval=0.5, ncols=100,
                )
            self._bar.total = self.total
            if failure:
                self._bar.set_postfix(failed=self.failed, refresh=False)
            self._bar.update(self.done - self._bar.n)
            return
        now = time.monotonic()
        step = self.done * STEPS // self.total if self.total else STEPS
        if step > self._last_step or now - self._last_time >= self.every or self.finished:
            self.stream.write(self.text() + "\n")
            self.stream.flush()
            self._last_time, self._last_step = now, step


def _clock(seconds: float) -> str:
    """``m:ss``, or ``h:mm:ss`` from an hour on."""
    seconds = round(seconds)
    h, rest = divmod(seconds, 3600)
    m, s = divmod(rest, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m}:{s:02d}"
