"""Files written whole or not at all.

A reader of rmipp's files (a resumed experiment, another worker sharing a cache, a viewer)
must never see half of one. :func:`atomic_path` and :func:`atomic_file` write to a hidden
temporary file in the target's directory (``.<name>.<random>.part``, the name
``rmipp.sim.commands.outputs`` sweeps after a killed run), flush it to the disk, and rename it
over the target: a rename within one file system replaces the target atomically (POSIX
``rename(2)``). On any exception, KeyboardInterrupt included, the temporary file is removed
and the target keeps what it held before.

The renamed file gets the permissions a plain ``open`` would give it (``0o666`` less the
process umask), not the private ``0o600`` of ``tempfile.mkstemp``.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Any

__all__ = ["FILE_MODE", "atomic_file", "atomic_path", "atomic_write_text"]


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


#: Read once: ``os.umask`` can only be read by setting it, which is not thread-safe.
FILE_MODE = 0o666 & ~_umask()


@contextmanager
def atomic_path(path: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a temporary path to write ``path``'s content to; rename it over ``path`` when the
    block ends without an exception, remove it otherwise.

    For writers that take a path, not a file object (a rerun recording). The parent directory
    is created if needed. The caller flushes what it wrote; see :func:`atomic_file` for a file
    object that is fsync'ed.
    """
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".part", dir=target.parent)
    os.close(fd)
    tmp = Path(name)
    try:
        yield tmp
        os.chmod(tmp, FILE_MODE)
        os.replace(tmp, target)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


@contextmanager
def atomic_file(path: str | os.PathLike[str], mode: str = "w") -> Iterator[IO[Any]]:
    """Open a temporary file to write ``path``'s content; when the block ends without an
    exception it is flushed, fsync'ed and renamed over ``path`` (see the module).

    ``mode`` is ``"w"`` (text, UTF-8) or ``"wb"`` (bytes).
    """
    if mode not in ("w", "wb"):
        raise ValueError(f"mode must be 'w' or 'wb', got {mode!r}")
    with atomic_path(path) as tmp:
        encoding = "utf-8" if mode == "w" else None
        with open(tmp, mode, encoding=encoding) as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())


def atomic_write_text(path: str | os.PathLike[str], text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` whole or not at all (:func:`atomic_file`)."""
    with atomic_file(path) as fh:
        fh.write(text)
    return Path(path)
