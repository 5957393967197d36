"""Fingerprints of the project's own source code, for cache keys.

A cached product (a communication map, a meeting plan, an oracle fit) must never outlive a
change of the code that computed it. :func:`source_fingerprint` hashes the source files of the
named modules (packages: every ``.py`` below them) with SHA-256, so that a key that includes
it misses after any edit of that code. It imports nothing of the project's, so every layer may
use it.
"""

from __future__ import annotations

import functools
import hashlib
import importlib.util
from pathlib import Path

__all__ = ["source_fingerprint"]


@functools.cache
def source_fingerprint(modules: tuple[str, ...]) -> str:
    """SHA-256 (hex) of the source files of ``modules``, in the order given (memoised).

    Raises
    ------
    ValueError
        When a module's source cannot be located.
    """
    h = hashlib.sha256()
    for name in modules:
        spec = importlib.util.find_spec(name)
        if spec is None or spec.origin is None:
            raise ValueError(f"cannot locate the source of {name!r} for a cache key")
        origin = Path(spec.origin)
        files = (
            sorted(origin.parent.rglob("*.py"))
            if spec.submodule_search_locations is not None
            else [origin]
        )
        for path in files:
            h.update(str(path.relative_to(origin.parent)).encode())
            h.update(path.read_bytes())
    return h.hexdigest()
