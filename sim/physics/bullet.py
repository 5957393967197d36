"""The PyBullet module, loaded on first use, and the silencing of its C-level output.

PyBullet prints its build banner at import and ``b3Warning`` lines straight to the file
descriptors, bypassing ``sys.stdout``; :func:`silenced_stdout` redirects them around a call, and
:func:`bullet` imports the module (silenced) the first time a client is needed, so that modules
which only might need it (the world's geometry, scenario validation) do not pay for it.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import sys
from collections.abc import Iterator
from types import ModuleType

__all__ = ["bullet", "silenced_stdout"]


def _flush_c_stdio() -> None:
    with contextlib.suppress(Exception):
        ctypes.CDLL(None).fflush(None)


@contextlib.contextmanager
def silenced_stdout(fds: tuple[int, ...] = (1,)) -> Iterator[None]:
    """Redirect file descriptors (default: 1, standard output) to ``/dev/null`` in the block.

    PyBullet's C code prints ``b3Warning`` lines straight to file descriptor 1, bypassing
    ``sys.stdout`` (and its build banner to descriptor 2 at import); this silences them with
    an ``os.dup2`` redirect. C stdio buffers are flushed before the descriptors are restored.
    """
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(AttributeError, ValueError):
            stream.flush()
    saved: list[tuple[int, int]] = []
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        for fd in fds:
            try:
                saved.append((fd, os.dup(fd)))
            except OSError:  # pragma: no cover - descriptor not open
                continue
            os.dup2(devnull, fd)
        yield
    finally:
        _flush_c_stdio()  # buffered C output would otherwise reach the restored descriptor
        for fd, copy in saved:
            os.dup2(copy, fd)
            os.close(copy)
        os.close(devnull)


_BULLET: list[ModuleType] = []


def bullet() -> ModuleType:
    """The ``pybullet`` module, imported on first use with its build banner silenced.

    ``from rmipp.sim.physics.world import p`` gives the same module (imported then).
    """
    if not _BULLET:
        with silenced_stdout((1, 2)):  # the import prints a build banner
            import pybullet

        _BULLET.append(pybullet)
    return _BULLET[0]
