"""Process hygiene of an experiment: workers that die with their parent, one run per directory.

- :func:`die_with_parent` runs in every pool worker: on Linux it asks the kernel to send the
  worker SIGKILL when its parent dies (``prctl(PR_SET_PDEATHSIG)``), which covers a SIGKILL of
  ``rmipp montecarlo`` that no handler sees; elsewhere a daemon thread polls the parent's pid.
- :class:`DirectoryLock` holds an exclusive ``flock`` on ``DIR/.lock`` for the whole
  experiment; a second ``rmipp montecarlo --resume DIR`` is refused with the pid of the first.
  The kernel drops the lock when the holder dies, however it dies.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import errno
import logging
import os
import signal
import sys
import threading
import time
from pathlib import Path
from types import TracebackType

__all__ = ["LOCK_NAME", "DirectoryLock", "die_with_parent"]

log = logging.getLogger(__name__)

LOCK_NAME = ".lock"
#: prctl option of <linux/prctl.h>.
_PR_SET_PDEATHSIG = 1
#: How often the portable watchdog looks at the parent, seconds.
_POLL_SECONDS = 1.0


def _watch_parent(parent_pid: int) -> None:
    while True:
        time.sleep(_POLL_SECONDS)
        if os.getppid() != parent_pid:
            os._exit(1)


def die_with_parent(parent_pid: int) -> None:
    """Make this process end when ``parent_pid`` (its parent) ends.

    Parameters
    ----------
    parent_pid : int
        The pid of the process that started this one; if it is already gone the call exits.
    """
    if sys.platform.startswith("linux"):
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
        if libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0) != 0:  # pragma: no cover
            log.warning("prctl(PR_SET_PDEATHSIG) failed: errno %d", ctypes.get_errno())
    else:  # pragma: no cover - not Linux
        threading.Thread(target=_watch_parent, args=(parent_pid,), daemon=True).start()
    if os.getppid() != parent_pid:  # the parent died before the request took effect
        os._exit(1)


class DirectoryLock:
    """An exclusive, non-blocking lock on an experiment directory (``DIR/.lock``).

    Raises
    ------
    ValueError
        On entry, when another process holds the lock (its pid is named).
    """

    def __init__(self, directory: str | Path) -> None:
        self.path = Path(directory) / LOCK_NAME
        self._fd: int | None = None

    def __enter__(self) -> DirectoryLock:
        import fcntl

        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            holder = os.pread(fd, 32, 0).decode(errors="replace").strip() or "unknown"
            os.close(fd)
            if exc.errno in (errno.EAGAIN, errno.EACCES, errno.EWOULDBLOCK):
                raise ValueError(
                    f"{self.path.parent} is in use by another rmipp experiment (pid {holder}); "
                    "wait for it to finish or choose another --out"
                ) from None
            raise
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        self._fd = fd
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.release()

    def release(self, *, remove: bool = False) -> None:
        """Drop the lock; with ``remove`` also delete the lock file."""
        if self._fd is None:
            return
        if remove:
            self.path.unlink(missing_ok=True)
        os.close(self._fd)
        self._fd = None
