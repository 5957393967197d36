"""The cache of communication maps: the last few in memory, every one on disk when asked.

A map is a deterministic function of the centres, free mask, radio, survey settings,
hyperparameter settings, seed and the obstacle counts seen by the survey
(:meth:`rmipp.sim.physics.comms.CommunicationMap.build`); a SHA-256 of those (and of the source
of the GP fit, :data:`FIT_MODULES`) keys an in-memory cache (last 8 maps) and, with a
``cache_dir``, an ``.npz`` file there (the N x N matrix of a dense map, only the N x m weights of
an on-demand one: 5 MB at 10,000 cells and m = 64). Obstacles therefore enter the key through the
counts themselves, so any change of the world that the survey can see invalidates the entry.
"""

from __future__ import annotations

import dataclasses
import hashlib
import logging
import os
from collections import OrderedDict
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from rmipp.planning.gp import Hyperparameters
from rmipp.sim.files import atomic_file
from rmipp.sim.fingerprint import source_fingerprint
from rmipp.sim.physics.radio import RadioModel

if TYPE_CHECKING:
    from rmipp.sim.physics.comms import CommunicationMap

__all__ = ["FIT_MODULES", "clear_memory_cache"]

log = logging.getLogger(__name__)

_CACHE_VERSION = 1
#: Modules whose source enters the cache key (the GP fit of the communication maps).
FIT_MODULES = ("rmipp.planning.gp", "rmipp.planning.likelihood")
_MEMORY_CACHE_SIZE = 8
_memory_cache: OrderedDict[str, CommunicationMap] = OrderedDict()


def clear_memory_cache() -> None:
    """Forget every communication map kept in memory by :meth:`CommunicationMap.build`."""
    _memory_cache.clear()


def _cache_key(
    pts: NDArray[np.float64],
    mask: NDArray[np.bool_],
    radio: RadioModel,
    m: int,
    pings: int,
    hyper: Hyperparameters | None,
    fit: bool,
    fit_locations: int,
    mean: str,
    seed: int,
    walls: NDArray[np.int64],
    dense: bool = True,
) -> str:
    h = hashlib.sha256()
    settings = (
        _CACHE_VERSION, dataclasses.astuple(radio), m, pings,
        None if hyper is None else tuple(hyper.as_array().tolist()), fit, fit_locations, mean,
        seed, pts.shape,
    )
    if not dense:  # dense maps keep the key (and the cache files) of before
        settings = (*settings, "on_demand")
    h.update(repr(settings).encode())
    # the communication GPs are fitted by this code: a change of it is a miss
    h.update(source_fingerprint(FIT_MODULES).encode())
    h.update(np.ascontiguousarray(pts, dtype="<f8").tobytes())
    h.update(np.ascontiguousarray(mask, dtype=np.uint8).tobytes())
    h.update(np.ascontiguousarray(walls, dtype="<i8").tobytes())
    return h.hexdigest()


def _load_cached(
    key: str,
    cache_dir: str | os.PathLike[str] | None,
    n: int,
    dense: bool,
    cls: type[CommunicationMap],
) -> CommunicationMap | None:
    """The map of ``key`` from memory or ``cache_dir`` (an instance of ``cls``), None if absent
    or unreadable."""
    hit = _memory_cache.get(key)
    if hit is not None:
        _memory_cache.move_to_end(key)
        log.debug("communication map %s from memory", key[:12])
        return hit
    if cache_dir is None:
        return None
    path = Path(cache_dir) / f"commmap-{key[:32]}.npz"
    if not path.exists():
        return None
    try:
        with np.load(path, allow_pickle=False) as data:
            if str(data["key"]) != key or data["centres"].shape != (n, 2):
                return None
            if dense:
                if data["p"].shape != (n, n):
                    return None
                extra = {"p": data["p"]}
            else:
                extra = {"p": None, "weights": data["weights"], "offsets": data["offsets"]}
            p = extra.pop("p")
            result = cls(
                data["centres"], data["free"], p, Hyperparameters.from_array(data["hyper"]),
                data["targets"], data["observations"], str(data["mean"]), **extra,
            )
    except (OSError, KeyError, ValueError) as exc:
        log.warning("ignoring unreadable communication-map cache %s: %s", path, exc)
        return None
    log.info("communication map loaded from %s", path)
    _remember(key, result)
    return result


def _remember(key: str, result: CommunicationMap) -> None:
    _memory_cache[key] = result
    _memory_cache.move_to_end(key)
    while len(_memory_cache) > _MEMORY_CACHE_SIZE:
        _memory_cache.popitem(last=False)


def _store_cached(
    key: str, cache_dir: str | os.PathLike[str] | None, result: CommunicationMap
) -> None:
    _remember(key, result)
    if cache_dir is None:
        return
    directory = Path(cache_dir)
    directory.mkdir(parents=True, exist_ok=True)
    path = directory / f"commmap-{key[:32]}.npz"
    # Written whole or not at all, so concurrent builds never see a partial file.
    with atomic_file(path, "wb") as fh:
        # A dense map stores its N x N matrix (as before); an on-demand one its weights.
        arrays = {"p": result.p} if result.dense else {
            "weights": result.weights, "offsets": result.offsets}
        np.savez(
            fh, key=np.array(key), centres=result.centres, free=result.free,
            hyper=result.hyper.as_array(), targets=result.targets,
            observations=result.observations, mean=np.array(result.mean), **arrays,
        )
    log.info("communication map cached in %s", path)
