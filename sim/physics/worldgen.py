"""Generated obstacle layouts: blocks, mazes and offices drawn from a seed.

A scenario's ``[world] generator = "blocks" | "maze" | "office"`` replaces its hand-placed
``obstacles`` with a layout drawn by :func:`generate_world`. Every kind proposes candidate
obstacles in an order fixed by ``seed`` and keeps a candidate only when

* no cell that must stay free (the robots' starts and goals) becomes blocked, and
* the free cells stay one connected piece of the grid's motion graph
  (:attr:`rmipp.planning.grid.Grid.graph`),

until the share of blocked cells reaches ``density`` (or the candidates run out). A candidate
that would cut the free space is dropped (the layout is *redrawn* around it), and a wall that
would cover a cell that must stay free has that cell cut out (*carved*), so every start, goal
and meeting subarea of a generated world is reachable from every other, by construction.

The blocked cells are the cells whose centre lies within ``clearance`` of a box
(:func:`rmipp.sim.physics.world.obstacle_mask`, the same rasterisation as the scenario's
occupancy grid). The motion graph is 8-connected but keeps a diagonal move only when both
orthogonal cells it passes between are free, so two free cells are joined in it exactly when
they are joined by orthogonal moves: its connected components are the 4-connected components of
the free cells, which :func:`scipy.ndimage.label` finds in linear time. Every layout is checked
once more against the motion graph itself before it is returned.

Because the candidates and their order depend on the seed only, a larger ``density`` keeps
going down the same list: the obstacles of a smaller density are a prefix of those of a larger
one, and the blocked share never decreases with ``density``.

Kinds
-----
``"blocks"``
    Axis-aligned boxes 1.5 m high (buildings, containers, as in the paper scenarios), sides
    drawn uniformly in ``[0.5, 1.5] * feature_size`` metres, centres uniform over the world.
``"maze"``
    Thin walls 2 m high on a square lattice of pitch ``feature_size`` metres (corridors one
    pitch wide, less one cell of wall), one candidate per lattice edge in random order. Taking
    every candidate that keeps the free space connected is Kruskal's construction of a random
    spanning-tree maze; a ``density`` below its share of blocked cells leaves loops (a braided
    maze).
``"office"``
    Thin walls 2 m high from recursive division: the world is split by a wall across its longer
    side with one door, then each part again, until the rooms are smaller than two
    ``feature_size`` metres; walls come breadth-first (wings first, then rooms), so a small
    ``density`` gives a few large wings and a larger one more, smaller rooms. Doors are
    ``max(1, feature_size / 3)`` cells wide.

References
----------
Kruskal's algorithm for random mazes and recursive division: J. Buck, *Mazes for Programmers*,
Pragmatic Bookshelf, 2015, chapters 8 and 9.
"""

from __future__ import annotations

import itertools
import logging
import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import ndimage

from rmipp.planning.grid import Grid
from rmipp.sim.physics.obstacles import Box, obstacle_mask

__all__ = [
    "DEFAULT_DENSITY",
    "DEFAULT_FEATURE_SIZE",
    "GENERATORS",
    "MAX_DENSITY",
    "GeneratedWorld",
    "free_space_connected",
    "generate_world",
]

log = logging.getLogger(__name__)

#: The kinds of layout :func:`generate_world` draws.
GENERATORS = ("blocks", "maze", "office")
#: Target share of blocked cells per kind when ``density`` is not given.
DEFAULT_DENSITY = {"blocks": 0.12, "maze": 0.18, "office": 0.15}
#: Characteristic size (m) per kind when ``feature_size`` is not given: a block's mean side,
#: the maze's lattice pitch, the office's smallest room side.
DEFAULT_FEATURE_SIZE = {"blocks": 3.0, "maze": 4.0, "office": 4.0}
#: Largest density accepted: above it few worlds keep a connected free space worth planning in.
MAX_DENSITY = 0.6
#: Heights (m) of generated blocks and walls.
BLOCK_HEIGHT = 1.5
WALL_HEIGHT = 2.0
#: Half the thickness of a generated wall, as a share of a cell (0.2 m walls on 1 m cells).
WALL_HALF_THICKNESS = 0.1
#: Candidate blocks drawn per unit of (world area / mean block area).
_BLOCK_CANDIDATES_PER_AREA = 12
_MAX_CANDIDATES = 20_000


@dataclass(frozen=True)
class GeneratedWorld:
    """A generated obstacle layout.

    Attributes
    ----------
    kind : str
        One of :data:`GENERATORS`.
    seed : int
        The seed it was drawn from.
    boxes : tuple of Box
        The obstacles, inside ``[0, width] x [0, height]``.
    blocked : ndarray of bool, shape (ny, nx)
        Cells within ``clearance`` of a box.
    density : float
        The share of blocked cells reached (the target, or less when the candidates ran out).
    rejected : int
        Candidates dropped because they would have cut the free space or blocked a kept cell.
    """

    kind: str
    seed: int
    boxes: tuple[Box, ...]
    blocked: NDArray[np.bool_]
    density: float
    rejected: int


# ----------------------------------------------------------------------------- checks
def free_space_connected(blocked: NDArray[np.bool_]) -> bool:
    """Whether the free cells of an occupancy mask form one piece of the motion graph.

    The grid's motion graph joins two free cells diagonally only when both orthogonal cells
    between them are free, so its components are the 4-connected components of the free cells
    (:func:`scipy.ndimage.label` with its default cross-shaped structure). No free cell at all
    counts as not connected.
    """
    _, pieces = ndimage.label(~np.asarray(blocked, dtype=bool))
    return pieces == 1


def _check_kind(kind: object) -> str:
    if kind not in GENERATORS:
        raise ValueError(f"generator must be one of {', '.join(map(repr, GENERATORS))}, "
                         f"got {kind!r}")
    return str(kind)


def _check_number(name: str, value: object, lo: float, hi: float, *, lo_open: bool) -> float:
    try:
        v = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {value!r}") from None
    below = v <= lo if lo_open else v < lo
    if not math.isfinite(v) or below or v > hi:
        left = "(" if lo_open else "["
        raise ValueError(f"{name} must be in {left}{lo:g}, {hi:g}], got {value!r}")
    return v


def _check_seed(seed: object) -> int:
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise ValueError(f"generator seed must be an integer >= 0, got {seed!r}")
    return int(seed)


# ----------------------------------------------------------------------------- candidates
@dataclass(frozen=True)
class _Wall:
    """A run of cells on a grid line: row ``line`` (horizontal) or column ``line`` (vertical),
    from cell ``start`` to cell ``stop`` inclusive along it; ``doors`` are cells left open.

    ``reach`` is how far (in cells) the wall goes past the centre of an end cell that is not
    on the world's edge: 0 where its end cell is a lattice post the crossing wall also covers
    (maze), 1 where the end cell adjoins a crossing wall's line (office). At the world's edge
    it always reaches the edge.
    """

    horizontal: bool
    line: int
    start: int
    stop: int
    doors: tuple[int, ...] = ()
    reach: float = 0.0


def _wall_boxes(wall: _Wall, gaps: set[int], cell: float, length_cells: int) -> list[Box]:
    """The boxes of a wall with its doors and ``gaps`` cut out.

    A segment that ends at the wall's own end reaches the wall it meets (``wall.reach``) or the
    world's edge; one that ends at a gap stops at the centre of its last cell, so the gap's cell
    stays free at any clearance below one cell.
    """
    open_cells = set(wall.doors) | gaps
    boxes = []
    k = wall.start
    while k <= wall.stop:
        if k in open_cells:
            k += 1
            continue
        first = k
        while k + 1 <= wall.stop and k + 1 not in open_cells:
            k += 1
        last = k
        lo = (first + 0.5) * cell
        hi = (last + 0.5) * cell
        if first == wall.start:
            lo -= (0.5 if first == 0 else wall.reach) * cell
        if last == wall.stop:
            hi += (0.5 if last == length_cells - 1 else wall.reach) * cell
        lo, hi = max(lo, 0.0), min(hi, length_cells * cell)
        half_len = max((hi - lo) / 2.0, WALL_HALF_THICKNESS * cell)
        across = (wall.line + 0.5) * cell
        along = (lo + hi) / 2.0
        thick = WALL_HALF_THICKNESS * cell
        if wall.horizontal:
            boxes.append(Box((along, across), (half_len, thick), WALL_HEIGHT))
        else:
            boxes.append(Box((across, along), (thick, half_len), WALL_HEIGHT))
        k += 1
    return boxes


def _block_candidates(rng: np.random.Generator, width: float, height: float,
                      feature: float) -> list[list[Box]]:
    mean_area = feature * feature
    count = min(_MAX_CANDIDATES,
                max(50, math.ceil(_BLOCK_CANDIDATES_PER_AREA * width * height / mean_area)))
    out = []
    for _ in range(count):
        hx, hy = (rng.uniform(0.5, 1.5, 2) * feature / 2.0).tolist()
        hx, hy = min(hx, width / 2.0), min(hy, height / 2.0)
        cx = float(rng.uniform(hx, width - hx))
        cy = float(rng.uniform(hy, height - hy))
        out.append([Box((cx, cy), (hx, hy), BLOCK_HEIGHT)])
    return out


def _lattice_lines(cells: int, pitch: int) -> list[int]:
    """Grid lines of a maze lattice: every ``pitch``-th cell, never the first or last one."""
    return [k * pitch - 1 for k in range(1, cells) if k * pitch - 1 <= cells - 2]


def _maze_candidates(rng: np.random.Generator, nx: int, ny: int, pitch: int) -> list[_Wall]:
    cols, rows = _lattice_lines(nx, pitch), _lattice_lines(ny, pitch)
    walls = []
    row_bounds = [0, *rows, ny - 1]
    col_bounds = [0, *cols, nx - 1]
    for c in cols:
        walls += [_Wall(False, c, a, b) for a, b in itertools.pairwise(row_bounds)]
    for r in rows:
        walls += [_Wall(True, r, a, b) for a, b in itertools.pairwise(col_bounds)]
    order = rng.permutation(len(walls))
    return [walls[i] for i in order]


def _office_candidates(rng: np.random.Generator, nx: int, ny: int, room: int,
                       door: int) -> list[_Wall]:
    """Recursive division, breadth-first: regions are inclusive cell ranges of free cells."""
    walls = []
    queue = deque([(0, nx - 1, 0, ny - 1)])
    while queue:
        c0, c1, r0, r1 = queue.popleft()
        w, h = c1 - c0 + 1, r1 - r0 + 1
        vertical = w > h or (w == h and bool(rng.integers(2)))
        side = w if vertical else h
        if side < 2 * room + 1:
            continue
        lo = (c0 if vertical else r0) + room
        hi = (c1 if vertical else r1) - room
        at = int(rng.integers(lo, hi + 1))
        span0, span1 = (r0, r1) if vertical else (c0, c1)
        d0 = int(rng.integers(span0, span1 - door + 2))
        doors = tuple(range(d0, min(d0 + door, span1 + 1)))
        walls.append(_Wall(not vertical, at, span0, span1, doors, reach=1.0))
        if vertical:
            queue += [(c0, at - 1, r0, r1), (at + 1, c1, r0, r1)]
        else:
            queue += [(c0, c1, r0, at - 1), (c0, c1, at + 1, r1)]
    return walls


# ----------------------------------------------------------------------------- generation
def generate_world(
    kind: str,
    *,
    size: Sequence[float],
    cell_size: float,
    clearance: float,
    seed: int,
    density: float | None = None,
    feature_size: float | None = None,
    keep_free: ArrayLike | None = None,
) -> GeneratedWorld:
    """Draw an obstacle layout of ``kind`` whose free space is one connected piece.

    Parameters
    ----------
    kind : {"blocks", "maze", "office"}
        What to draw (see the module notes).
    size : (float, float)
        Width and height of the world, metres; whole numbers of cells.
    cell_size : float
        Side of a grid cell, metres (> 0).
    clearance : float
        Margin around obstacles of the occupancy mask, metres (>= 0), as in ``[world]``.
    seed : int
        Seed of the layout (>= 0); the same arguments give the same layout, bit for bit.
    density : float, optional
        Target share of blocked cells, in ``(0, MAX_DENSITY]``; default
        :data:`DEFAULT_DENSITY` of the kind.
    feature_size : float, optional
        Metres (> 0, at most the world's shorter side): a block's mean side, the maze's
        pitch, the office's smallest room side; default :data:`DEFAULT_FEATURE_SIZE`.
    keep_free : array_like of bool, shape (ny, nx), optional
        Cells that must stay free (the starts and goals).

    Returns
    -------
    GeneratedWorld

    Raises
    ------
    ValueError
        On an unknown kind, a density or feature size out of range, a world that is not a whole
        number of cells, a ``keep_free`` of another shape, or kept cells not connected to each
        other in the empty world (impossible: an empty world is connected).
    """
    kind = _check_kind(kind)
    seed = _check_seed(seed)
    cell = _check_number("cell_size", cell_size, 0.0, math.inf, lo_open=True)
    clearance = _check_number("clearance", clearance, 0.0, math.inf, lo_open=False)
    if len(size) != 2:
        raise ValueError(f"size must be (width, height), got {size!r}")
    width = _check_number("world width", size[0], 0.0, math.inf, lo_open=True)
    height = _check_number("world height", size[1], 0.0, math.inf, lo_open=True)
    nx, ny = round(width / cell), round(height / cell)
    if nx < 1 or ny < 1 or abs(nx * cell - width) > 1e-9 * width or abs(
            ny * cell - height) > 1e-9 * height:
        raise ValueError(f"size {tuple(size)!r} must be whole numbers of cells of {cell:g} m")
    target = _check_number("density", DEFAULT_DENSITY[kind] if density is None else density,
                           0.0, MAX_DENSITY, lo_open=True)
    feature = _check_number(
        "feature_size", DEFAULT_FEATURE_SIZE[kind] if feature_size is None else feature_size,
        0.0, min(width, height), lo_open=True)
    keep = np.zeros((ny, nx), bool) if keep_free is None else np.asarray(keep_free, dtype=bool)
    if keep.shape != (ny, nx):
        raise ValueError(f"keep_free must have shape (ny, nx) = ({ny}, {nx}), got {keep.shape}")

    rng = np.random.default_rng(np.random.SeedSequence(seed))
    xs, ys = (np.arange(nx) + 0.5) * cell, (np.arange(ny) + 0.5) * cell
    centres = np.stack(np.meshgrid(xs, ys), axis=-1).reshape(-1, 2)
    blocked = np.zeros((ny, nx), bool)
    chosen: list[Box] = []
    rejected = 0
    total = nx * ny
    for boxes in _candidates(kind, rng, width, height, feature, cell, nx, ny, keep):
        if blocked.sum() >= target * total:
            break
        mask = obstacle_mask(centres, boxes, clearance).reshape(ny, nx)
        trial = blocked | mask
        if (trial & keep).any() or not free_space_connected(trial):
            rejected += 1
            continue
        blocked = trial
        chosen += boxes
    reached = float(blocked.sum() / total)
    if reached < target:
        log.info("%s world %d: blocked share %.3f below the target %.3f (candidates ran out)",
                 kind, seed, reached, target)
    _verify(blocked, nx, ny, cell)
    blocked.setflags(write=False)
    return GeneratedWorld(kind, seed, tuple(chosen), blocked, reached, rejected)


def _candidates(
    kind: str,
    rng: np.random.Generator,
    width: float,
    height: float,
    feature: float,
    cell: float,
    nx: int,
    ny: int,
    keep: NDArray[np.bool_],
) -> list[list[Box]]:
    """The candidate obstacles of ``kind`` in the order they are tried, each a list of boxes
    (a wall of a maze or an office as its boxes, with the kept cells carved out)."""
    kept_rc = np.argwhere(keep)
    if kind == "blocks":
        return _block_candidates(rng, width, height, feature)
    pitch = max(2, round(feature / cell))
    if kind == "maze":
        walls = _maze_candidates(rng, nx, ny, pitch)
    else:
        walls = _office_candidates(rng, nx, ny, pitch, max(1, round(pitch / 3)))
    out = []
    for wall in walls:  # carve the kept cells out of the walls that cross them
        on_line = kept_rc[kept_rc[:, 0 if wall.horizontal else 1] == wall.line]
        gaps = set(on_line[:, 1 if wall.horizontal else 0].tolist())
        boxes = _wall_boxes(wall, gaps, cell, nx if wall.horizontal else ny)
        if boxes:
            out.append(boxes)
    return out


def _verify(blocked: NDArray[np.bool_], nx: int, ny: int, cell: float) -> None:
    """The layout's free cells are one piece of the grid's own motion graph (an invariant of
    the construction; a failure here is a bug, not bad input)."""
    grid = Grid(nx, ny, cell, (0.0, 0.0), blocked)
    free = grid.free_indices
    if not len(free) or not grid.reachable(free[:1])[free].all():
        raise RuntimeError("generated world has unreachable free cells (bug in worldgen)")
