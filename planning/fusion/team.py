"""One robot's view of what it received, and its screening: the fusion pipeline up to the map.

At the end of a mission robot i holds a set of block versions (:mod:`.exchange`). From them it
convicts every peer of which it holds two versions of one block (equivocation) or a block with a
reading off the peer's announced plan (:mod:`.admissibility`), builds one source per remaining
peer (its blocks stacked by meeting) and screens them (:func:`~.screening.screen`). What the
fused map then takes from the pooled peers is the trimmed hull's business (:mod:`.hull`).
"""

from __future__ import annotations

import hashlib
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from rmipp.planning.fusion.admissibility import inadmissible
from rmipp.planning.fusion.exchange import Version, equivocators
from rmipp.planning.fusion.gain import GainCache, Source
from rmipp.planning.fusion.screening import Screening, screen

__all__ = ["Received", "View", "screen_robot", "version_order", "view_of"]


def version_order(v: Version) -> tuple[int, int, str]:
    """Versions sorted by originator, then meeting (numerically), then digest."""
    return int(v[0]), int(v[1]), str(v[2])


@dataclass(frozen=True)
class Received:
    """Everything a robot's screening reads besides what it holds.

    Attributes
    ----------
    pilot : the pilot readings every robot starts with.
    versions : positions and values of every block version, by version.
    plans : the announced plan (p, 2) of every (robot, area); None: plans are not checked.
    tolerance : the admissibility distance (metres).
    """

    pilot: Source
    versions: Mapping[Version, tuple[NDArray[np.float64], NDArray[np.float64]]]
    plans: Mapping[tuple[int, int], NDArray[np.float64]] | None
    tolerance: float


@dataclass(frozen=True)
class View:
    """Robot ``robot``'s anchor, its peers' sources and the peers it proved faulty."""

    robot: int
    anchor: list[Source]
    peers: dict[int, Source]
    proven: set[int]
    chosen: dict[int, list[Version]]


def _source(key: int, versions: list[Version], data: Received) -> Source:
    x = np.concatenate([data.versions[v][0] for v in versions]).reshape(-1, 2)
    y = np.concatenate([data.versions[v][1] for v in versions])
    ident = hashlib.sha256(np.ascontiguousarray(x).tobytes()).hexdigest()[:16]
    return Source(key, x, y, version=int(ident, 16))


def view_of(robot: int, held: Iterable[Version], data: Received) -> View:
    """Robot ``robot``'s :class:`View` of the versions it holds (module docstring)."""
    held = sorted(set(held), key=version_order)
    proven = equivocators(held) - {robot}
    by_origin: dict[int, list[Version]] = {}
    for v in held:
        by_origin.setdefault(int(v[0]), []).append(v)
    if data.plans is not None:
        positions = {v[:2]: data.versions[v][0] for v in held if v[0] != robot}
        proven |= inadmissible(positions, data.plans, data.tolerance) - {robot}
    mine = by_origin.pop(robot, [])
    own = _source(robot, mine, data) if mine else Source(robot, np.zeros((0, 2)), np.zeros(0))
    peers = {j: _source(j, vs, data) for j, vs in sorted(by_origin.items()) if j not in proven}
    chosen = {j: vs for j, vs in by_origin.items() if j not in proven}
    chosen[robot] = mine
    return View(robot, [data.pilot, own], peers, proven, chosen)


def screen_robot(cache: GainCache, view: View, F: int, tau: float, conviction: float,
                 values: Mapping[int, NDArray[np.float64]] | None = None) -> Screening:
    """The screening of ``view``'s peers (proven ones count against F; module docstring)."""
    return screen(cache, view.anchor, view.peers, F, tau, conviction=conviction,
                  convicted=view.proven, values=values)
