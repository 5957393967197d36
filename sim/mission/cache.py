"""Offline results kept across runs: the communication maps and meeting plans of a world.

The communication GPs and the meeting plan (Algorithm 1, lines 1-8) belong to the world, the
radio and the team, not to the field of one run: Monte Carlo runs of one scenario over many
field seeds share them. :func:`offline` memoises them in this process (a small least recently
used cache keyed by :func:`world_key`), and the per-seed products beside them (the true field at
the free cells, the oracle fit); :func:`cache_directory` is where :class:`CommunicationMap` also
stores its maps on disk.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any, TypeVar

from rmipp.sim.mission.scenario import Scenario, scenario_to_dict

__all__ = ["cache_directory", "clear", "entries", "offline", "preload", "world_key"]

T = TypeVar("T")

#: Offline results (communication maps, meeting plans) by kind and key; see :func:`offline`.
_OFFLINE_CACHE: dict[tuple[str, str], Any] = {}
_OFFLINE_CACHE_SIZE = 32


def cache_directory() -> Path:
    """Where communication maps and meeting plans are cached: ``$RMIPP_CACHE`` or
    ``~/.cache/rmipp``."""
    env = os.environ.get("RMIPP_CACHE")
    return Path(env) if env else Path.home() / ".cache" / "rmipp"


def offline(kind: str, key: str, build: Callable[[], T]) -> T:
    """Memoise a world-level offline computation in this process (a small cache that forgets
    the least recently used entry first, so that the products every run of a world reads are
    kept while per-seed entries come and go).

    Parameters
    ----------
    kind : what is cached (``"comm_map"``, ``"meetings"``); part of the key.
    key : the settings it depends on, usually :func:`world_key`.
    build : computes the value on a miss.
    """
    entry: T | None = _OFFLINE_CACHE.pop((kind, key), None)
    if entry is None:
        entry = build()
    _OFFLINE_CACHE[(kind, key)] = entry  # the most recently used last
    while len(_OFFLINE_CACHE) > _OFFLINE_CACHE_SIZE:
        _OFFLINE_CACHE.pop(next(iter(_OFFLINE_CACHE)))
    return entry


def entries(kinds: tuple[str, ...] | None = None) -> dict[tuple[str, str], Any]:
    """The cached offline results of this process (optionally only those of ``kinds``).

    With :func:`preload` they let worker processes start with the offline results their
    parent computed instead of building them again (:mod:`rmipp.sim.experiments.runner`).
    """
    return {k: v for k, v in _OFFLINE_CACHE.items() if kinds is None or k[0] in kinds}


def preload(items: dict[tuple[str, str], Any]) -> None:
    """Put offline results (from :func:`entries` of another process) into this cache."""
    for (kind, key), value in items.items():
        _OFFLINE_CACHE[(kind, key)] = value
    while len(_OFFLINE_CACHE) > _OFFLINE_CACHE_SIZE:
        _OFFLINE_CACHE.pop(next(iter(_OFFLINE_CACHE)))


def clear() -> None:
    """Forget every cached offline result of this process (the disk cache stays)."""
    _OFFLINE_CACHE.clear()


def world_key(
    scenario: Scenario | Mapping[str, Any], *tables: str, extra: tuple[Any, ...] = ()
) -> str:
    """Cache key of offline results: the named scenario tables, the scenario seed and ``extra``.

    ``scenario`` may also be its plain data (:func:`scenario_to_dict`), changed where the key
    must not depend on a setting.
    """
    data = scenario if isinstance(scenario, Mapping) else scenario_to_dict(scenario)
    parts = [data[t] for t in tables] + [data["seed"], *extra]
    return json.dumps(parts, sort_keys=True, default=str)
