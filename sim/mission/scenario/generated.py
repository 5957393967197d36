"""``[world] generator``: the obstacles of a generated world, drawn while the scenario loads.

The layout comes from :func:`rmipp.sim.physics.worldgen.generate_world` and replaces
``[[world.obstacles]]`` before the checks of the world run (:class:`.schema.Scenario`'s model
validator), so that the starts and goals are resolved, and the grid, the radio (ray-cast against
the obstacles), the communication map and the meeting plan are built, exactly as for hand-placed
obstacles. The cells that must stay free are those of the explicit starts and goals, or, for
``"left"`` and ``"right"``, the whole edge column, so that the spread rule of :mod:`.consistency`
finds its n free cells there and the layout does not depend on the team's size: world ``k`` of
the five paper configurations is one and the same world.

A generated world is written back (:func:`~.loading.scenario_to_dict`) by its generator keys,
not its obstacles, which follow from them and from explicit starts and goals; the in-process
caches of the world's offline results key it by its drawn obstacles
(:func:`rmipp.sim.mission.cache.world_key`).
"""

import dataclasses
from typing import Any

from rmipp.sim.mission.scenario.world import Obstacle

__all__ = ["GENERATOR_KEYS", "expand_generator"]

#: The ``[world]`` keys that only a generated world may set.
GENERATOR_KEYS = ("generator_seed", "density", "feature_size")


def _whole(length: float, cell: float) -> bool:
    ratio = length / cell
    return round(ratio) >= 1 and abs(ratio - round(ratio)) <= 1e-9 * max(1.0, ratio)


def _kept_cells(world: Any, team: Any) -> Any:
    import numpy as np

    cell = world.cell_size
    nx, ny = world.grid_size
    keep = np.zeros((ny, nx), bool)
    for spec, column in ((team.starts, 0), (team.goals, nx - 1)):
        if isinstance(spec, str):
            keep[:, column] = True
            continue
        for x, y in spec:
            i, j = int(x // cell), int(y // cell)
            if 0 <= i < nx and 0 <= j < ny:
                keep[j, i] = True
    return keep


def expand_generator(sc: Any, out: Any) -> None:
    """Put the generated obstacles into ``sc.world`` (a no-op without a generator).

    ``out`` is the validator's :class:`~.consistency.Findings`: reported are a generator key
    set without ``generator``, both ``generator`` and ``obstacles``, and a layout the generator
    refuses (its ValueError, one line).
    """
    world = sc.world
    if world.generator is None:
        for key in GENERATOR_KEYS:
            if getattr(world, key) is not None:
                out.add(f"world.{key}", "set only with world.generator (expected world."
                        f"generator = 'blocks', 'maze' or 'office', or no world.{key})",
                        "world.generator")
        return
    if world.obstacles:
        out.add("world.obstacles", f"world.generator = {world.generator!r} draws the "
                "obstacles; expected either world.obstacles or world.generator, not both",
                "world.generator")
        return
    if not out.can("world", "team.starts", "team.goals"):
        return
    if not all(_whole(length, world.cell_size) for length in world.size):
        return  # the checks of the world report it
    from rmipp.sim.physics.worldgen import generate_world

    try:
        layout = generate_world(
            world.generator,
            size=world.size,
            cell_size=world.cell_size,
            clearance=world.clearance,
            seed=world.generator_seed or 0,
            density=world.density,
            feature_size=world.feature_size,
            keep_free=_kept_cells(world, sc.team),
        )
    except ValueError as exc:
        out.add("world.generator", str(exc), "world")
        return
    obstacles = tuple(
        Obstacle(centre=b.centre, half_extents=b.half_extents, height=b.height, yaw=b.yaw)
        for b in layout.boxes
    )
    object.__setattr__(sc, "world", dataclasses.replace(world, obstacles=obstacles))
