"""``[world] generator``: the obstacles of a generated world, drawn while the scenario loads.

The layout comes from :func:`rmipp.sim.physics.worldgen.generate_world` and replaces
``[[world.obstacles]]`` before the checks across keys run, so that the starts and goals are
resolved, and the grid, the radio (ray-cast against the obstacles), the communication map and
the meeting plan are built, exactly as for hand-placed obstacles. The cells that must stay free
are those of the explicit starts and goals, or, for ``"left"`` and ``"right"``, the whole edge
column, so that the spread rule of :mod:`.consistency` finds its n free cells there and the
layout does not depend on the team's size: world ``k`` of the five paper configurations is one
and the same world.

A generated world is written back (:func:`~.loading.scenario_to_dict`) by its generator keys,
not its obstacles, which follow from them and from explicit starts and goals; the in-process
caches of the world's offline results key it by its drawn obstacles
(:func:`rmipp.sim.mission.cache.world_key`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from rmipp.sim.mission.scenario.checks import Report
from rmipp.sim.mission.scenario.consistency import _whole_cells
from rmipp.sim.mission.scenario.world import Obstacle

__all__ = ["GENERATOR_KEYS", "expand_generator"]

#: The ``[world]`` keys that only a generated world may set.
GENERATOR_KEYS = ("generator_seed", "density", "feature_size")


def _kept_cells(world: dict[str, Any], team: dict[str, Any]) -> np.ndarray:
    cell = world["cell_size"]
    nx, ny = round(world["size"][0] / cell), round(world["size"][1] / cell)
    keep = np.zeros((ny, nx), bool)
    for key, column in (("starts", 0), ("goals", nx - 1)):
        spec = team.get(key)
        if isinstance(spec, str):
            keep[:, column] = True
        elif isinstance(spec, tuple):
            for x, y in spec:
                i, j = int(x // cell), int(y // cell)
                if 0 <= i < nx and 0 <= j < ny:
                    keep[j, i] = True
    return keep


def expand_generator(tables: dict[str, dict[str, Any]], report: Report) -> None:
    """Put the generated obstacles into ``tables["world"]`` (a no-op without a generator).

    Reports a generator key set without ``generator``, both ``generator`` and ``obstacles``,
    and a layout the generator refuses (its ValueError, one line).
    """
    from rmipp.sim.physics.worldgen import generate_world

    world = tables["world"]
    kind = world.get("generator")
    if kind is None:
        for key in GENERATOR_KEYS:
            if world.get(key) is not None:
                report(f"world.{key}", "set only with world.generator (expected world.generator "
                                       "= 'blocks', 'maze' or 'office', or no world." + key + ")")
        return
    if world.get("obstacles"):
        report("world.obstacles", f"world.generator = {kind!r} draws the obstacles; expected "
                                  "either world.obstacles or world.generator, not both")
        return
    if not all(k in world for k in ("size", "cell_size", "clearance")):
        return  # reported already
    if not all(_whole_cells(length, world["cell_size"]) for length in world["size"]):
        return  # the checks across keys report it
    try:
        layout = generate_world(
            kind,
            size=world["size"],
            cell_size=world["cell_size"],
            clearance=world["clearance"],
            seed=world.get("generator_seed") or 0,
            density=world.get("density"),
            feature_size=world.get("feature_size"),
            keep_free=_kept_cells(world, tables["team"]),
        )
    except ValueError as exc:
        report("world.generator", f"{exc}")
        return
    world["obstacles"] = tuple(
        Obstacle(centre=b.centre, half_extents=b.half_extents, height=b.height, yaw=b.yaw)
        for b in layout.boxes
    )
