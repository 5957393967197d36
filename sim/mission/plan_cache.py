"""Meeting plans kept on disk between runs, like the communication maps.

The offline meeting selection (Algorithm 1, lines 1-8; paper eq. 9) takes tens of seconds to
minutes and is a deterministic function of

* the grid (cell centres and free cells: the world's size, cell size and obstacles),
* the link probabilities it reads (the communication GPs' predicted ``p``, eq. 7: the world,
  the radio, the survey settings and the scenario seed),
* the arguments of :func:`rmipp.planning.meetings.select_meetings` (team size, F, areas,
  subareas, placements, probability method and samples, search, seed), and
* the code that computes it (:data:`CODE_MODULES`).

:func:`plan_key` hashes all of them with SHA-256 (plus :data:`KEY_VERSION` and the file
format :data:`rmipp.planning.meeting_io.FORMAT`); :func:`cached_plan` stores the plan as
``meetings-<key>.npz`` (no pickle) under the cache directory, written to a temporary file and
renamed (``os.replace``), so that concurrent builds never see a partial file. A file that
cannot be read (truncated, corrupted, another format) is logged and rebuilt.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import time
import zipfile
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from rmipp.planning.grid import Grid
from rmipp.planning.meeting_io import FORMAT, plan_from_arrays, plan_to_arrays
from rmipp.planning.meetings import MeetingPlan
from rmipp.sim.files import atomic_file
from rmipp.sim.fingerprint import source_fingerprint
from rmipp.sim.physics.comms import CommunicationMap

__all__ = ["CODE_MODULES", "KEY_VERSION", "cached_plan", "code_fingerprint", "link_arrays",
           "plan_key", "plan_path"]

logger = logging.getLogger(__name__)

#: Bump to invalidate every stored plan (a change of what the key covers).
KEY_VERSION = 1

#: Modules whose source enters the key: editing any of them invalidates the stored plans, so
#: that a plan is never reused across a change of the algorithm that computed it.
CODE_MODULES = (
    "rmipp.planning.grid",
    "rmipp.planning.meetings",
    "rmipp.planning.meeting_search",
    "rmipp.planning.meeting_io",
    "rmipp.resilience",
)

_fingerprint: str | None = None


def code_fingerprint(modules: Sequence[str] | None = None) -> str:
    """SHA-256 of the source files of ``modules`` (packages: all their ``.py``), by default
    :data:`CODE_MODULES` (memoised)."""
    global _fingerprint
    if modules is None:
        if _fingerprint is None:
            _fingerprint = _source_hash(CODE_MODULES)
        return _fingerprint
    return _source_hash(tuple(modules))


def _source_hash(modules: tuple[str, ...]) -> str:
    return source_fingerprint(modules)


def plan_key(
    grid: Grid, link: np.ndarray | Sequence[np.ndarray], arguments: Mapping[str, Any]
) -> str:
    """Cache key of the meeting plan built from ``grid``, link matrix ``link`` and ``arguments``.

    Parameters
    ----------
    grid : Grid
        Its centres and free mask enter the key.
    link : ndarray, shape (N, N), or a sequence of arrays
        The link probabilities the plan reads (:attr:`CommunicationMap.p`), or, for a map
        evaluated on demand (no N x N matrix), the arrays that define it
        (:func:`link_arrays`).
    arguments : mapping
        The keyword arguments of :func:`~rmipp.planning.meetings.select_meetings` other than
        the grid and the link model (JSON-serialisable values).
    """
    h = hashlib.sha256()
    h.update(json.dumps([KEY_VERSION, FORMAT, dict(arguments)], sort_keys=True).encode())
    h.update(code_fingerprint().encode())
    links = [link] if isinstance(link, np.ndarray) else list(link)
    arrays = [(grid.centres, "<f8"), (grid.free, "u1"), *((a, "<f8") for a in links)]
    for arr, dtype in arrays:
        a = np.ascontiguousarray(arr, dtype=dtype)
        h.update(repr(a.shape).encode())
        h.update(a.tobytes())
    return h.hexdigest()


def link_arrays(comm: CommunicationMap) -> np.ndarray | tuple[np.ndarray, ...]:
    """What a meeting plan's key hashes of a communication map: its N x N matrix ``p`` when it
    keeps one, else the arrays its on-demand probabilities come from (the pilot weights and
    offsets, targets, observations, hyperparameters and mean)."""
    if comm.dense:
        return comm.p
    hyper = np.array([comm.hyper.signal, comm.hyper.length, comm.hyper.noise], dtype=float)
    mean = np.frombuffer(str(comm.mean).encode(), dtype=np.uint8).astype(float)
    return (comm.weights, comm.offsets, comm.targets, comm.observations, hyper, mean)


def plan_path(directory: str | os.PathLike[str], key: str) -> Path:
    """File of the plan with ``key`` in ``directory``."""
    return Path(directory) / f"meetings-{key[:32]}.npz"


def _load(path: Path, key: str) -> MeetingPlan | None:
    if not path.exists():
        return None
    try:
        with np.load(path, allow_pickle=False) as data:
            if str(data["key"][()]) != key:
                logger.warning("meeting-plan cache %s holds another key: rebuilding", path)
                return None
            return plan_from_arrays({name: data[name] for name in data.files})
    except (OSError, EOFError, KeyError, ValueError, zipfile.BadZipFile) as exc:
        logger.warning("unreadable meeting-plan cache %s (%s): rebuilding", path, exc)
        return None


def _store(path: Path, key: str, plan: MeetingPlan) -> None:
    with atomic_file(path, "wb") as fh:
        np.savez(fh, key=np.array(key), **plan_to_arrays(plan))
    logger.info("meeting plan cached in %s", path)


def cached_plan(
    key: str, directory: str | os.PathLike[str] | None, build: Callable[[], MeetingPlan]
) -> MeetingPlan:
    """The plan stored under ``key`` in ``directory``, else ``build()`` (then stored).

    ``directory=None`` (the scenario's ``[survey] cache = false``) always builds and stores
    nothing. A stored file that cannot be read is logged and rebuilt; a plan that cannot be
    stored (read-only directory, full disk) is logged and returned all the same.
    """
    if directory is None:
        return build()
    path = plan_path(directory, key)
    start = time.perf_counter()
    plan = _load(path, key)
    if plan is not None:
        logger.info("meeting plan loaded from %s in %.2f s", path, time.perf_counter() - start)
        return plan
    plan = build()
    try:
        _store(path, key, plan)
    except OSError as exc:
        logger.warning("could not cache the meeting plan in %s: %s", path, exc)
    return plan
