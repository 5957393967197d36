"""Compiling the kernel: numba's ``njit`` with an on-disk cache keyed on the whole kernel's source.

numba keys the cache entry of a compiled function (``cache=True``) on the source file that
defines it (the file's SHA-256 in numba 0.68, its modification time and size in older
releases), and a caller's compiled code contains the code of the callees it was compiled with.
A caller cached from one file would therefore keep the old code of a callee defined in another
file after an edit of that file only. :func:`package_jit` closes the gap: the functions of a
package are cached in a directory named by the fingerprint of every module of the package
(:func:`rmipp.sim.fingerprint.source_fingerprint`), so an edit of any of them makes every
function of the package miss and compile anew. :func:`kernel_jit` is that decorator for
:mod:`rmipp.sim.physics.kernel`; ``tests/sim/physics/test_kernel_cache.py`` edits a callee of a
toy package and checks that its caller sees the edit (and that plain ``cache=True`` does not).

The directory is ``numba-<fingerprint>`` in the package's ``__pycache__`` (where numba caches by
default), below ``NUMBA_CACHE_DIR`` when that is set, or in the user's cache directory when the
first is not writable; with none writable the functions compile without a cache. Each edit of
the kernel leaves the directory of its predecessor behind (a few MB; clearing ``__pycache__``
removes it): deleting it here could pull the files from under a process still running the old
code.
"""

from __future__ import annotations

import functools
import importlib.util
import logging
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numba
from numba import njit

from rmipp.sim.fingerprint import source_fingerprint

__all__ = ["KERNEL_PACKAGE", "cache_directory", "kernel_jit", "package_jit"]

log = logging.getLogger(__name__)

#: The package whose modules hold every compiled function of the driving kernel.
KERNEL_PACKAGE = "rmipp.sim.physics.kernel"


@functools.cache
def cache_directory(package: str) -> Path | None:
    """The writable cache directory of ``package``'s compiled functions, None when there is none.

    Its name carries the first 16 hex digits of the fingerprint of every ``.py`` file of the
    package; it is created when missing.
    """
    fingerprint = source_fingerprint((package,))[:16]
    spec = importlib.util.find_spec(package)
    if spec is None or spec.origin is None:
        raise ValueError(f"cannot locate package {package!r}: expected an importable package")
    spec_dir = Path(spec.origin).parent
    candidates = []
    if numba.config.CACHE_DIR:
        candidates.append(Path(numba.config.CACHE_DIR) / f"{package}-{fingerprint}")
    candidates.append(spec_dir / "__pycache__" / f"numba-{fingerprint}")
    user_cache = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    candidates.append(user_cache / "rmipp" / f"{package}-{fingerprint}")
    for directory in candidates:
        try:
            directory.mkdir(parents=True, exist_ok=True)
            tempfile.TemporaryFile(dir=directory).close()
        except OSError:
            continue
        return directory
    log.warning("no writable cache directory for %s: compiling without a cache", package)
    return None


def package_jit(package: str) -> Callable[[Callable[..., Any]], Any]:
    """A decorator compiling with ``njit(nogil=True)``, cached in :func:`cache_directory`.

    numba fixes a function's cache location when it is decorated, from ``numba.config``'s
    ``CACHE_DIR`` (and ``CACHE_LOCATOR_CLASSES``, which would bypass it): both are set for the
    decoration only and restored after it, so no other function's caching changes.
    """

    def decorate(func: Callable[..., Any]) -> Any:
        directory = cache_directory(package)
        if directory is None:
            return njit(nogil=True)(func)
        config = numba.config
        saved = config.CACHE_DIR, getattr(config, "CACHE_LOCATOR_CLASSES", None)
        config.CACHE_DIR = str(directory)
        if saved[1] is not None:
            config.CACHE_LOCATOR_CLASSES = ""
        try:
            return njit(cache=True, nogil=True)(func)
        finally:
            config.CACHE_DIR = saved[0]
            if saved[1] is not None:
                config.CACHE_LOCATOR_CLASSES = saved[1]

    return decorate


#: The decorator of every compiled function of :mod:`rmipp.sim.physics.kernel`.
kernel_jit = package_jit(KERNEL_PACKAGE)
