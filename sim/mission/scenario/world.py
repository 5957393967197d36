"""The ``[world]`` table and its ``[[world.obstacles]]`` (their grid: :mod:`.occupancy`)."""

from typing import Any

from rmipp.sim.mission.scenario.values import (
    choice,
    entries,
    integer,
    optional,
    real,
    table,
    vector,
)


@table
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

    centre: vector(2, real(), "coordinates [x, y] in metres")
    half_extents: vector(2, real(0.0, lo_open=True), "half extents > 0 in metres")
    height: real(0.0, lo_open=True) = 1.0
    yaw: real() = 0.0

    def to_box(self) -> Any:
        """The :class:`sim.world.Box` with this footprint."""
        from rmipp.sim.physics.world import Box

        return Box(self.centre, self.half_extents, self.height, self.yaw)


@table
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
        the starts and goals free and every free cell reachable (:mod:`.generated`). Default
        None: ``obstacles``.
    generator_seed : int or None
        Seed of the generated layout (>= 0). Default None: 0. Only with ``generator``.
    density : float or None
        Target share of blocked cells, in (0, 0.6]. Default None: the kind's default
        (:data:`rmipp.sim.physics.worldgen.DEFAULT_DENSITY`). Only with ``generator``.
    feature_size : float or None
        Metres (> 0): a block's mean side, the maze's pitch, the office's smallest room side.
        Default None: the kind's default. Only with ``generator``.
    """

    size: vector(2, real(0.0, lo_open=True), "lengths > 0 in metres") = (25.0, 25.0)
    cell_size: real(0.0, lo_open=True) = 1.0
    clearance: real(0.0) = 0.5
    obstacles: entries(Obstacle, "obstacle", "world.obstacles") = ()
    generator: optional(choice("blocks", "maze", "office")) = None
    generator_seed: optional(integer(0)) = None
    density: optional(real(0.0, 0.6, lo_open=True)) = None
    feature_size: optional(real(0.0, lo_open=True)) = None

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
