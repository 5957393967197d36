"""Output paths of the commands, checked before any work: a write fault is one clear line.

A mission or an experiment may run for minutes; finding out at the end that ``--json`` points
under a regular file, or that the cache directory is a file, loses that work. The commands call
:func:`check_writable` on every path they will write before they start: it creates (and
removes) a file in the folder (in the nearest existing one when the folder is still to be
made; checking creates no folder), so a folder that looks writable but is not (``/proc``, a
read-only mount) is found then too. Partial recordings of
a run killed with SIGKILL (which no handler sees) are hidden ``.part`` files next to the
target; :func:`remove_stale_parts` clears them on the next run to the same path.
"""

from __future__ import annotations

import logging
import os
import signal
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

__all__ = ["check_directory", "check_writable", "remove_stale_parts", "signals_as_interrupt"]

log = logging.getLogger(__name__)


def _nearest_existing(path: Path) -> Path:
    probe = path
    while not probe.exists() and probe != probe.parent:
        probe = probe.parent
    return probe


def _check_ancestor(path: Path, what: str) -> None:
    """The nearest existing ancestor of ``path`` must be a writable directory."""
    ancestor = _nearest_existing(path.parent)
    if not ancestor.is_dir():
        raise ValueError(f"{what} {path}: cannot write there: {ancestor} is a file, not a folder")
    if not os.access(ancestor, os.W_OK | os.X_OK):
        raise ValueError(f"{what} {path}: cannot write there: folder {ancestor} is not writable")


def _probe(folder: Path, path: Path, what: str) -> None:
    """Create and remove a file in ``folder`` (or its nearest existing ancestor): ValueError if
    that fails."""
    folder = _nearest_existing(folder)
    try:
        fd, name = tempfile.mkstemp(prefix=".rmipp-probe-", dir=folder)
    except OSError as exc:
        raise ValueError(f"{what} {path}: cannot write there: "
                         f"{exc.strerror or exc} ({folder})") from None
    os.close(fd)
    os.unlink(name)


def check_writable(path: Path, what: str) -> None:
    """Raise ValueError unless the file ``path`` can be created (or replaced): a file is
    created and removed in its folder.

    Parameters
    ----------
    path : Path
        The file the command will write (its directories may not exist yet).
    what : str
        How the message names it (``"--out"``, ``"--json"``).
    """
    path = Path(path)
    if path.is_dir():
        raise ValueError(f"{what} {path}: is a directory; expected a file path")
    if path.exists() and not os.access(path, os.W_OK):
        raise ValueError(f"{what} {path}: the file exists and is not writable")
    _check_ancestor(path, what)
    _probe(path.parent, path, what)


def check_directory(path: Path, what: str) -> None:
    """Raise ValueError unless ``path`` is (or can be created as) a writable directory: a file
    is created and removed in it (or in its nearest existing ancestor)."""
    path = Path(path)
    if path.exists():
        if not path.is_dir():
            raise ValueError(f"{what} {path}: is a file; expected a directory")
        if not os.access(path, os.W_OK | os.X_OK):
            raise ValueError(f"{what} {path}: directory is not writable")
    else:
        _check_ancestor(path, what)
    _probe(path, path, what)


def remove_stale_parts(target: Path) -> list[Path]:
    """Remove the hidden partial recordings ``.<name>.*.part`` left next to ``target``.

    Returns the removed paths (each is also logged as a warning).
    """
    target = Path(target)
    if not target.parent.is_dir():
        return []
    removed = []
    for part in sorted(target.parent.glob(f".{target.name}.*.part")):
        try:
            part.unlink()
        except OSError:  # pragma: no cover - another process removed it
            continue
        log.warning("removed %s, a partial recording of an interrupted run", part)
        removed.append(part)
    return removed


@contextmanager
def signals_as_interrupt() -> Iterator[None]:
    """Within the block, SIGTERM and SIGHUP raise KeyboardInterrupt, so that the clean-up of
    an interrupted command runs as it does for Ctrl-C: a partial recording is removed, an
    experiment's pool workers are stopped (their runs are not recorded; ``--resume`` runs them
    again). :func:`rmipp.sim.commands.cli.main` wraps every command in it."""

    def handler(signum: int, frame: object) -> None:
        raise KeyboardInterrupt(signal.Signals(signum).name)

    names = [s for s in ("SIGTERM", "SIGHUP") if hasattr(signal, s)]
    try:
        old = {name: signal.signal(getattr(signal, name), handler) for name in names}
    except ValueError:  # not the main thread: leave the handlers alone
        yield
        return
    try:
        yield
    finally:
        for name, previous in old.items():
            signal.signal(getattr(signal, name), previous)
