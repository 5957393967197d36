"""The ``[world]`` table and its ``[[world.obstacles]]``, with the occupancy grid they define."""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rmipp.sim.mission.scenario.checks import (
    _INVALID,
    Point,
    Report,
    _Choice,
    _got,
    _Int,
    _meta,
    _Optional,
    _Real,
    _Vector,
)
from rmipp.sim.mission.scenario.fields import (
    _dump_fields,
    _parse_fields,
)


@dataclass(frozen=True, slots=True)
class Obstacle:
    """A box obstacle standing on the ground (one ``[[world.obstacles]]`` entry).

    Attributes
    ----------
    centre : (float, float)
        Centre of the footprint, metres. Required.
    half_extents : (float, float)
        Half the footprint's length and width along its own axes, metres (> 0). Required.
    height : float
        Height, metres (> 0). Default 1.0.
    yaw : float
        Rotation of the footprint about the vertical axis, radians. Default 0.0.
    """

    centre: Point = field(
        default=(0.0, 0.0), metadata=_meta(_Vector(2, _Real(), "coordinates [x, y] in metres"))
    )
    half_extents: Point = field(
        default=(0.5, 0.5),
        metadata=_meta(_Vector(2, _Real(0.0, lo_open=True), "half extents > 0 in metres")),
    )
    height: float = field(default=1.0, metadata=_meta(_Real(0.0, lo_open=True)))
    yaw: float = field(default=0.0, metadata=_meta(_Real()))

    def to_box(self) -> Any:
        """The :class:`sim.world.Box` with this footprint."""
        from rmipp.sim.physics.world import Box

        return Box(self.centre, self.half_extents, self.height, self.yaw)


_REQUIRED_OBSTACLE_KEYS = ("centre", "half_extents")


class _Obstacles:
    """An array of obstacle tables."""

    def parse(self, value: Any, key: str, report: Report) -> Any:
        if not isinstance(value, list | tuple):
            report(key, f"expected an array of tables ([[world.obstacles]]), {_got(value)}")
            return _INVALID
        out = []
        for i, raw in enumerate(value):
            where = f"{key}[{i}]"
            if not isinstance(raw, Mapping):
                report(where, f"expected a table with centre and half_extents, {_got(raw)}")
                out.append(_INVALID)
                continue
            missing = [k for k in _REQUIRED_OBSTACLE_KEYS if k not in raw]
            for k in missing:
                report(f"{where}.{k}", "missing: every obstacle needs centre and half_extents")
            values = _parse_fields(Obstacle, raw, where, report)
            if missing or len(values) != len(dataclasses.fields(Obstacle)):
                out.append(_INVALID)
            else:
                out.append(Obstacle(**values))
        return _INVALID if any(o is _INVALID for o in out) else tuple(out)

    def dump(self, value: Any) -> Any:
        return [_dump_fields(o) for o in value]


@dataclass(frozen=True, slots=True)
class WorldConfig:
    """The ``[world]`` table: the rectangle ``[0, width] x [0, height]`` and its obstacles.

    Attributes
    ----------
    size : (float, float)
        Width (x) and height (y), metres. Default (25, 25): with 1 m cells the paper's 625
        sensing locations. Each must be a whole number of cells.
    cell_size : float
        Side of a square grid cell, metres (> 0). Default 1.0.
    clearance : float
        Margin around obstacles for the occupancy mask, metres (>= 0). Default 0.5: the
        robot's half-diagonal (0.31 m) plus its typical localisation error (about 0.2 m), so
        that physics robots following grid paths do not scrape obstacle corners. A cell is
        blocked when its centre is within this distance of a box.
    obstacles : tuple of Obstacle
        Boxes (``[[world.obstacles]]``). Default none. With ``generator`` they are drawn, not
        given (and not written back by ``scenario_to_dict``).
    generator : str or None
        ``"blocks"``, ``"maze"`` or ``"office"``: draw the obstacles from ``generator_seed``
        instead (:mod:`rmipp.sim.physics.worldgen`, which says what each kind draws), keeping
        the starts and goals free and every free cell reachable. Default None: ``obstacles``.
    generator_seed : int or None
        Seed of the generated layout (>= 0). Default None: 0. Only with ``generator``.
    density : float or None
        Target share of blocked cells, in (0, 0.6]. Default None: the kind's default
        (:data:`rmipp.sim.physics.worldgen.DEFAULT_DENSITY`). Only with ``generator``.
    feature_size : float or None
        Metres (> 0): a block's mean side, the maze's pitch, the office's smallest room side.
        Default None: the kind's default. Only with ``generator``.
    """

    size: Point = field(
        default=(25.0, 25.0),
        metadata=_meta(_Vector(2, _Real(0.0, lo_open=True), "lengths > 0 in metres")),
    )
    cell_size: float = field(default=1.0, metadata=_meta(_Real(0.0, lo_open=True)))
    clearance: float = field(default=0.5, metadata=_meta(_Real(0.0)))
    obstacles: tuple[Obstacle, ...] = field(default=(), metadata=_meta(_Obstacles()))
    generator: str | None = field(
        default=None, metadata=_meta(_Optional(_Choice("blocks", "maze", "office")))
    )
    generator_seed: int | None = field(default=None, metadata=_meta(_Optional(_Int(0))))
    density: float | None = field(
        default=None, metadata=_meta(_Optional(_Real(0.0, 0.6, lo_open=True)))
    )
    feature_size: float | None = field(
        default=None, metadata=_meta(_Optional(_Real(0.0, lo_open=True)))
    )

    @property
    def grid_size(self) -> tuple[int, int]:
        """``(nx, ny)``: the number of cells along x and along y (the Grid's shape is
        ``(ny, nx)``)."""
        return (
            round(self.size[0] / self.cell_size),
            round(self.size[1] / self.cell_size),
        )

    def boxes(self) -> list[Any]:
        """The obstacles as :class:`sim.world.Box` objects."""
        return [o.to_box() for o in self.obstacles]


def _cell_centres(world: WorldConfig) -> NDArray[np.float64]:
    nx, ny = world.grid_size
    c = world.cell_size
    xs = (np.arange(nx) + 0.5) * c
    ys = (np.arange(ny) + 0.5) * c
    gx, gy = np.meshgrid(xs, ys)  # (ny, nx)
    return np.stack([gx, gy], axis=-1)


def _points_blocked(
    points: NDArray[np.float64], obstacles: Iterable[Obstacle], clearance: float
) -> NDArray[np.bool_]:
    """Points (..., 2) inside, or within ``clearance`` of, an obstacle footprint."""
    from rmipp.sim.physics.world import obstacle_mask

    flat = np.asarray(points, dtype=float).reshape(-1, 2)
    boxes = [o.to_box() for o in obstacles]
    return obstacle_mask(flat, boxes, clearance).reshape(np.shape(points)[:-1])


def _blocked(world: WorldConfig) -> NDArray[np.bool_]:
    return _points_blocked(_cell_centres(world), world.obstacles, world.clearance)


def _grid(world: WorldConfig, blocked: NDArray[np.bool_] | None = None) -> Any:
    from rmipp.planning.grid import Grid

    nx, ny = world.grid_size
    mask = _blocked(world) if blocked is None else blocked
    return Grid(nx, ny, world.cell_size, (0.0, 0.0), mask)
