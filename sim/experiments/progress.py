"""The progress of an experiment: a tqdm bar on a terminal, plain lines otherwise (display only)."""

from __future__ import annotations

import math
import sys
import time
from typing import TextIO

__all__ = ["Progress"]


class Progress:
    """Progress of an experiment on a stream: a tqdm bar with the time left on a terminal,
    plain log lines otherwise (every 5 % of the runs and at least every ``every`` seconds).

    Elapsed time and the ETA are wall-clock (display only).
    """

    def __init__(
        self,
        total: int,
        *,
        label: str = "",
        stream: TextIO | None = None,
        enabled: bool = True,
        every: float = 30.0,
    ) -> None:
        self.total = total
        self.label = label
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = enabled
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.every = every
        self.done = 0
        self.failed = 0
        self.start = time.monotonic()
        self._last = -math.inf
        self._step = max(1, total // 20)
        self._bar = None
        if enabled and self.tty:
            from tqdm import tqdm

            self._bar = tqdm(
                total=total, desc=label.rstrip(": ") or None, file=self.stream, unit="run",
                smoothing=0.05, mininterval=0.5, dynamic_ncols=False, ncols=100,
            )

    def text(self) -> str:
        elapsed = time.monotonic() - self.start
        rate = self.done / elapsed if elapsed > 0 else 0.0
        eta = (self.total - self.done) / rate if rate > 0 else math.nan
        pct = 100.0 * self.done / self.total if self.total else 100.0
        eta_s = "?" if math.isnan(eta) else _clock(eta)
        fail = f", {self.failed} failed" if self.failed else ""
        return (
            f"{self.label}{self.done}/{self.total} runs ({pct:.0f}%{fail}), "
            f"{_clock(elapsed)} elapsed, ETA {eta_s}"
        )

    def note(self, text: str) -> None:
        """A one-off line (a long step before the runs start), above the bar on a terminal."""
        if not self.enabled:
            return
        if self._bar is not None:
            self._bar.write(f"{self.label}{text}", file=self.stream)
        else:
            self.stream.write(f"{self.label}{text}\n")
            self.stream.flush()

    def update(self, ok: bool = True) -> None:
        self.done += 1
        self.failed += int(not ok)
        if not self.enabled:
            return
        if self._bar is not None:
            if not ok:
                self._bar.set_postfix(failed=self.failed, refresh=False)
            self._bar.update(1)
            return
        now = time.monotonic()
        if self.done % self._step == 0 or now - self._last >= self.every or self.finished:
            self.stream.write(self.text() + "\n")
            self.stream.flush()
            self._last = now

    @property
    def finished(self) -> bool:
        return self.done >= self.total

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None


def _clock(seconds: float) -> str:
    seconds = round(seconds)
    h, rest = divmod(seconds, 3600)
    m, s = divmod(rest, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m}:{s:02d}"
