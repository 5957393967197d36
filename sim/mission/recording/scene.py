"""The static scene of a mission recording: bounds, obstacles, grid, areas, meetings, starts.

Everything here is logged ``static=True`` under ``world/`` once, at set-up.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import rerun as rr

from rmipp.sim.mission.observer import Obstacle
from rmipp.sim.mission.recording.style import (
    AREA,
    BLOCKED,
    FLAT,
    FREE,
    LABEL,
    MEETING,
    OBSTACLE,
    PALETTE,
    RED,
    SUBAREA,
    Z_GRID,
    check_array,
    rect,
    yaw_quaternions,
)

__all__ = ["LEGEND_OFFSET", "check_meetings", "check_setup", "log_scene", "log_world_legend"]

#: The world legend's marks stand this share of the world's size right of the world.
LEGEND_OFFSET = 0.3


def log_scene(
    rec: rr.RecordingStream,
    *,
    world_size: tuple[float, float],
    obstacles: Sequence[Obstacle],
    cell_size: float,
    centres: np.ndarray,
    blocked: np.ndarray,
    areas: list[np.ndarray],
    subareas: list[list[np.ndarray]],
    meeting_subareas: list[int | None],
    subarea_scores: list[np.ndarray],
    planned: list[float | None],
    starts: np.ndarray,
    goals: np.ndarray,
    colours: np.ndarray,
    labels: list[str],
) -> None:
    """Log the static world (inputs already checked by the recorder's ``on_setup``)."""
    w, d = world_size
    h = float(cell_size)
    n, ncell = len(starts), len(centres)
    rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    rec.log("world/bounds", rr.LineStrips3D([rect(np.array([[0, 0], [w, d]]), 0.0, 0.0)],
                                            colors=[[120, 120, 120]]), static=True)
    if len(obstacles):
        ctr = np.array([np.asarray(o[0], dtype=float) for o in obstacles])
        half = np.array([np.asarray(o[1], dtype=float) for o in obstacles])
        height = np.array([float(o[2]) for o in obstacles])
        yaw = np.array([float(o[3]) for o in obstacles])
        flat = np.full(len(ctr), FLAT / 2)
        rec.log("world/obstacles", rr.Boxes3D(
            centers=np.column_stack([ctr, flat]), half_sizes=np.column_stack([half, flat]),
            quaternions=yaw_quaternions(yaw), colors=[OBSTACLE], fill_mode="solid",
            labels=[f"obstacle, {z:.2g} m high" for z in height], show_labels=False,
        ), static=True)
    rec.log("world/grid", rr.Points3D(np.column_stack([centres, np.full(ncell, Z_GRID)]),
                                      colors=np.where(blocked[:, None], BLOCKED, FREE),
                                      radii=np.where(blocked, 0.2 * h, 0.04 * h)),
            static=True)
    if blocked.any():
        nb = int(blocked.sum())
        rec.log("world/grid/blocked", rr.Boxes3D(  # flat squares over the grid points
            centers=np.column_stack([centres[blocked], np.full(nb, Z_GRID)]),
            half_sizes=[[0.45 * h, 0.45 * h, 0.005]], colors=[BLOCKED],
            fill_mode="solid"), static=True)
    for a, cells in enumerate(areas):
        cells = np.asarray(cells, dtype=np.intp)
        if not len(cells):
            continue
        rec.log(f"world/areas/{a}", rr.LineStrips3D([rect(centres[cells], h / 2, 0.0)],
                                                    colors=[AREA], radii=0.03,
                                                    labels=[f"area {a}"], show_labels=False),
                static=True)
        subs = [np.asarray(s, dtype=np.intp) for s in subareas[a]]
        scores = np.asarray(subarea_scores[a], dtype=float)
        if not len(scores):  # not scored (for example no meeting planning)
            scores = np.full(len(subs), np.nan)
        strips = [rect(centres[s], h / 2, 0.005) for s in subs if len(s)]
        labels = [f"{a}.{i}: P_r {scores[i]:.2f}" if np.isfinite(scores[i]) else f"{a}.{i}"
                  for i, s in enumerate(subs) if len(s)]
        if strips:
            rec.log(f"world/areas/{a}/subareas", rr.LineStrips3D(
                strips, colors=[SUBAREA], radii=0.012, labels=labels, show_labels=False),
                static=True)
    _log_meetings(rec, centres, h, subareas, meeting_subareas, planned, goals)
    for ent, xy in (("world/starts", starts), ("world/goals", goals)):
        rec.log(ent, rr.Points3D(np.column_stack([xy, np.zeros(n)]), colors=colours,
                                 radii=0.12, labels=labels, show_labels=False),
                static=True)


def check_setup(*, n: int, attacked: Sequence[bool], centres: np.ndarray, blocked: np.ndarray,
                true_field: np.ndarray, starts: np.ndarray, goals: np.ndarray,
                areas: list[np.ndarray], subareas: list[list[np.ndarray]],
                meeting_subareas: list[int | None], subarea_scores: list[np.ndarray],
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The static mission data checked (ValueError naming what is wrong): centres, blocked,
    true field, starts and goals as arrays."""
    if n == 0 or len(attacked) != n:
        raise ValueError(f"{n} robot names and {len(attacked)} attacked flags; "
                         "expected one flag per robot and at least one robot")
    centres = check_array("centres", centres, (None, 2))
    ncell = len(centres)
    blocked = np.asarray(blocked, dtype=bool)
    true_field = check_array("true_field", true_field, (ncell,))
    if blocked.shape != (ncell,):
        raise ValueError(f"blocked has shape {blocked.shape}; expected ({ncell},)")
    starts, goals = check_array("starts", starts, (n, 2)), check_array("goals", goals, (n, 2))
    check_meetings(areas, subareas, meeting_subareas, subarea_scores)
    return centres, blocked, true_field, starts, goals


def check_meetings(
    areas: list[np.ndarray],
    subareas: list[list[np.ndarray]],
    meeting_subareas: list[int | None],
    subarea_scores: list[np.ndarray],
) -> None:
    """Raise ValueError unless there is one entry per area and the choices index subareas."""
    for label, per_area in (("subareas", subareas), ("meeting_subareas", meeting_subareas),
                            ("subarea_scores", subarea_scores)):
        if len(per_area) != len(areas):
            raise ValueError(f"{label} has {len(per_area)} entries; expected one per area "
                             f"({len(areas)})")
    for a, choice in enumerate(meeting_subareas):
        if len(subarea_scores[a]) not in (0, len(subareas[a])):
            raise ValueError(f"subarea_scores[{a}] has {len(subarea_scores[a])} scores; "
                             f"expected one per subarea ({len(subareas[a])}) or none")
        if choice is not None and not 0 <= choice < len(subareas[a]):
            raise ValueError(f"meeting_subareas[{a}]={choice!r}; expected None or an index "
                             f"in [0, {len(subareas[a])})")


def _log_meetings(rec: rr.RecordingStream, centres: np.ndarray, h: float,
                  subareas: list[list[np.ndarray]], meeting_subareas: list[int | None],
                  planned: list[float | None], goals: np.ndarray) -> None:
    """Outline the chosen meeting subareas and, for a last area without one, the goals."""
    met, labels = [], []
    for a, choice in enumerate(meeting_subareas):
        if choice is not None:
            cells = np.asarray(subareas[a][choice], dtype=np.intp)
            met.append(rect(centres[cells], h / 2, 0.01))
            score = "" if planned[a] is None else f": P_r {planned[a]:.3f}"
            labels.append(f"meeting {a}{score}")
    if met:
        rec.log("world/meetings", rr.LineStrips3D(met, colors=[MEETING], radii=0.07,
                                                  labels=labels, show_labels=False),
                static=True)
        # One label per meeting, alternately above and below its outline: adjacent meetings
        # do not write over each other.
        anchors = [[0.5 * (r[0, 0] + r[1, 0]), (r[2, 1] + 0.35 * h) if i % 2 == 0
                    else (r[0, 1] - 0.35 * h), 0.02] for i, r in enumerate(met)]
        rec.log("world/meetings/labels", rr.Points3D(anchors, colors=[LABEL], radii=0.01,
                                                     labels=labels), static=True)
    if meeting_subareas and meeting_subareas[-1] is None:
        final = rect(goals, h / 2, 0.01)
        rec.log("world/meetings/final", rr.LineStrips3D(
            [final], colors=[MEETING], radii=0.07, labels=["final meeting"],
            show_labels=False), static=True)
        anchor = [0.5 * (final[0, 0] + final[1, 0]), final[0, 1] - 0.35 * h, 0.02]
        rec.log("world/meetings/final/label", rr.Points3D(
            [anchor], colors=[LABEL], radii=0.01, labels=["final meeting"]), static=True)


def log_world_legend(rec: rr.RecordingStream, world_size: tuple[float, float]) -> None:
    """``world/legend``: what the marks of the world view mean, drawn right of the world.

    One sample of each mark with its meaning as label: robots, an attacked robot's red ring,
    readings coloured by value, plans and driven paths, meeting subareas, links at a meeting
    coloured by probability, obstacles and blocked cells.
    """
    w, d = (float(v) for v in world_size)
    s = max(w, d)
    x0, step = w + LEGEND_OFFSET * s, 0.075 * d  # labels are centred on their marks
    y = [d - 0.04 * d - k * step for k in range(8)]
    blue = PALETTE[0]
    rec.log("world/legend/robot", rr.Points3D([[x0, y[0], 0.05]], radii=0.012 * s,
                                              colors=[blue], labels=["robot (its colour)"]),
            static=True)
    rec.log("world/legend/attacked", rr.Points3D(
        [[x0, y[1], 0.04], [x0, y[1], 0.05]], radii=[0.02 * s, 0.01 * s], colors=[RED, blue],
        labels=["attacked robot: red ring", ""]), static=True)
    rec.log("world/legend/reading", rr.Points3D(
        [[x0 - 0.02 * s, y[2], 0.05], [x0, y[2], 0.05], [x0 + 0.02 * s, y[2], 0.05]],
        radii=0.007 * s, colors=[[68, 1, 84], [33, 145, 140], [253, 231, 37]],
        labels=["", "reading, colour = value", ""]), static=True)
    seg = np.array([[x0 - 0.03 * s, 0.0, 0.02], [x0 + 0.03 * s, 0.0, 0.02]])
    lines = (("driven path", blue, 0.004 * s), ("plan of the area", (0.7 * blue + 76).astype(
        np.uint8), 0.002 * s), ("meeting subarea (P_r planned)", MEETING, 0.004 * s),
        ("link at a meeting, red P=0 .. green P=1", [40, 160, 60], 0.003 * s))
    for k, (text, colour, radius) in enumerate(lines):
        rec.log(f"world/legend/line{k}", rr.LineStrips3D(
            [seg + np.array([0.0, y[3 + k], 0.0])], colors=[colour], radii=radius, labels=[text]),
            static=True)
    rec.log("world/legend/obstacle", rr.Boxes3D(
        centers=[[x0, y[7], FLAT / 2]], half_sizes=[[0.02 * s, 0.012 * s, FLAT / 2]],
        colors=[OBSTACLE], fill_mode="solid", labels=["obstacle (flat; height on hover)"]),
        static=True)
