"""The true field at the free cells: what err(y) of every robot is scored against (paper IV).

It depends only on the world (the cells), the ``[field]`` table and the seed (the ``field``
stream draws s_k, l_k and the field's random features), so the resilient and non-resilient runs
of a seed, and the configurations that share world and field (the paper's five share both), need
it once. :func:`free_truth` keeps it in this process (:func:`rmipp.sim.mission.cache.offline`)
and, unless ``[survey] cache = false``, on disk, keyed by a SHA-256 of the cell centres, the
``[field]`` table, the seed and the code that draws and evaluates the field: a Monte Carlo
worker that runs another configuration of the seed loads it instead of evaluating the field's
thousands of features at every free cell again. A damaged or foreign file is a miss, rebuilt and
replaced. The values are the same bit for bit either way (float64 stored as is).
"""

from __future__ import annotations

import hashlib
import json
import logging
import zipfile
from collections.abc import Callable
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from rmipp.planning.grid import Grid
from rmipp.sim.files import atomic_file
from rmipp.sim.fingerprint import source_fingerprint
from rmipp.sim.mission.cache import cache_directory, offline, world_key
from rmipp.sim.mission.scenario import Scenario, scenario_to_dict
from rmipp.sim.physics.field import GaussianField

__all__ = ["TRUTH_KEY_VERSION", "free_truth", "truth_key"]

logger = logging.getLogger(__name__)

#: Bump to invalidate every stored truth (a change of what the key covers).
TRUTH_KEY_VERSION = 1
#: The modules whose code decides the values: the field, its draw and the streams' seeds.
_CODE = ("rmipp.sim.physics.field", "rmipp.sim.mission.setup", "rmipp.sim.mission.state",
         "rmipp.sim.mission.scenario")


def truth_key(scenario: Scenario, seed: int, cells: NDArray[np.float64]) -> str:
    """SHA-256 of everything the truth at ``cells`` is computed from, the code included."""
    h = hashlib.sha256()
    field_table = scenario_to_dict(scenario)["field"]
    h.update(json.dumps([TRUTH_KEY_VERSION, field_table, int(seed)], sort_keys=True,
                        default=str).encode())
    h.update(source_fingerprint(_CODE).encode())
    a = np.ascontiguousarray(cells, dtype="<f8")
    h.update(repr(a.shape).encode())
    h.update(a.tobytes())
    return h.hexdigest()


def free_truth(scenario: Scenario, seed: int, field: GaussianField,
               grid: Grid) -> NDArray[np.float64]:
    """The true ``field`` of ``seed`` at the free cells of ``grid`` (read-only), computed once
    per process and, with the survey cache on, once per machine (module doc)."""
    cells = grid.centres[grid.free_indices]

    def build() -> NDArray[np.float64]:
        values: NDArray[np.float64] = field.value(cells)
        return values

    def build_or_load() -> NDArray[np.float64]:
        if scenario.survey.cache:
            key = truth_key(scenario, seed, cells)
            values = _cached(cache_directory() / f"truth-{key[:32]}.npz", key, build)
        else:
            values = build()
        values.setflags(write=False)
        return values

    truth: NDArray[np.float64] = offline(
        "truth", world_key(scenario, "world", "field", extra=(seed,)), build_or_load
    )
    return truth


def _cached(path: Path, key: str, build: Callable[[], NDArray[np.float64]]
            ) -> NDArray[np.float64]:
    """The values stored in ``path`` under ``key``, else ``build()`` (then stored atomically)."""
    try:
        with np.load(path, allow_pickle=False) as data:
            if str(data["key"][()]) == key:
                values = np.array(data["values"], dtype=np.float64)
                if values.ndim == 1:
                    return values
            logger.warning("truth cache %s holds another key or shape: recomputing", path)
    except FileNotFoundError:
        pass
    except (OSError, EOFError, KeyError, ValueError, zipfile.BadZipFile) as exc:
        logger.warning("unreadable truth cache %s (%s): recomputing", path, exc)
    values = build()
    try:
        with atomic_file(path, "wb") as fh:
            np.savez(fh, key=np.array(key), values=values)
    except OSError as exc:
        logger.warning("could not cache the truth in %s: %s", path, exc)
    return values
