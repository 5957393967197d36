"""Record a mission to a rerun ``.rrd`` file: :class:`RerunRecorder`, a :class:`MissionObserver`.

The recorder owns its own :class:`rerun.RecordingStream` (never the global one) and writes to a
hidden temporary file next to ``path`` (``.<name>.<random>.part``); :meth:`RerunRecorder.close`
flushes the stream, closes the file sink and renames the file to ``path``. A run that crashes
before ``close`` therefore never leaves a file at ``path``: :meth:`RerunRecorder.abort` (and the
context manager, on an exception) deletes the temporary file; a process killed outright leaves
only the ``.part`` file, whose name says it is incomplete.

Entity paths (``<name>`` is a robot name, ``<m>`` a meeting index, ``<key>`` a metric name):

============================== ========================================================= =====
path                           content                                                    when
============================== ========================================================= =====
world                          ViewCoordinates (right-handed, z up)                       static
world/bounds                   LineStrips3D: outline of [0, w] x [0, d]                   static
world/obstacles                Boxes3D (solid, rotated by yaw)                            static
world/grid                     Points3D at cell centres (free dim, blocked dark red)      static
world/grid/blocked             Boxes3D: flat dark-red squares on blocked cells            static
world/areas/<a>                LineStrips3D: area outline (grey)                          static
world/areas/<a>/subareas       LineStrips3D: subarea outlines, P_r scores on hover        static
world/meetings                 LineStrips3D: chosen meeting subareas (yellow)             static
world/meetings/labels          Points3D: "meeting <a>: P_r" labels, staggered             static
world/meetings/final           LineStrips3D: final meeting around the goals               static
world/starts, world/goals      Points3D, robot names on hover                             static
world/robots/<name>            Boxes3D (labelled) + Arrows3D: true pose and heading       poses
world/robots/<name>/estimate   Points3D + Arrows3D: estimated pose                        poses
world/trails/<name>            LineStrips3D: driven path so far (decimated)               poses
world/plans/<name>             LineStrips3D: current plan (thin, translucent); ``/q``     plans
                               Points3D: MI location
world/measurements/<name>      Points3D coloured by value, at the time of each reading    readings
world/measurements/<name>/     Points3D: larger red discs under an attacked robot's       readings
attacked                       readings (a red ring seen from above)
maps/true_field                Image: true field (viridis, blocked cells grey)            static
maps/<name>/mean, /variance    Image: learned GP mean and variance (viridis)              maps
maps/legend                    TextDocument: colour ranges of the maps                    static
comm/graph, comm/union         GraphNodes + GraphEdges: realised graph, union of rounds   rounds
comm/links                     LineStrips3D: u -> v half-links coloured by P[u, v];       rounds
                               cleared when driving resumes
comm/robust, comm/edges/*      Scalars: robustness flag, realised and union edge counts   rounds
consensus/<m>/signal/<name>    Scalars: s_k per iteration (timeline consensus_round)      meetings
consensus/<m>/length/<name>    Scalars: l_k per iteration (timeline consensus_round)      meetings
consensus/<m>/log              TextLog: rule, iterations, convergence                     meetings
metrics/<key>, /<key>/<name>   Scalars drawn as points: team and per-robot metrics        metrics
metrics/summary                TextDocument (Markdown): per-robot, team, meeting tables   metrics
metrics/pose_error/<name>      Scalars: distance between true and estimated position      poses
metrics/plan_gain/<name>       Scalars drawn as points: MI gain of each plan              plans
log                            TextLog: mission events with level                         events
============================== ========================================================= =====

Timelines: ``sim_time`` (duration, seconds) for everything in the mission; ``consensus_round``
(sequence, from 0 in every meeting) for the consensus series, which the viewer plots once that
timeline is selected; ``comm_round`` (sequence) on the ``comm/*`` entities, to step through the
rounds of a meeting, which all share one ``sim_time``: round ``k`` of meeting ``m`` is at
``comm_round = 1000 * m + k`` (later only if an earlier meeting used 1000 rounds or more). Views
that need one of these timelines say so in their name. No wall-clock ``log_time`` is recorded.

Poses arrive at several Hz; they are buffered and sent with ``send_columns`` every
``flush_every`` samples and on close. The pose and trail series are the only long ones. Nothing
static is logged on an entity that only gets its position over time, so a timeline without
poses (``comm_round``, ``consensus_round``) shows no robots at the origin.
"""

from __future__ import annotations

import functools
import logging
import os
import tempfile
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from rmipp.sim.mission.observer import Obstacle

__all__ = ["COMM_ROUND_STRIDE", "RerunRecorder"]

log = logging.getLogger(__name__)

_LEVELS = {"TRACE", "DEBUG", "INFO", "WARN", "ERROR", "CRITICAL"}
_LEVEL_ALIASES = {"WARNING": "WARN", "FATAL": "CRITICAL"}
_RED = np.array([230, 45, 45], dtype=np.uint8)
# Colours of honest robots, bright on the dark background: no red (attacked robots), no yellow
# (meetings), no grey (areas) and no brown.
_PALETTE = np.array(
    [
        [80, 170, 255],
        [255, 150, 40],
        [70, 210, 100],
        [190, 130, 255],
        [255, 110, 200],
        [40, 220, 220],
        [170, 230, 60],
        [130, 140, 255],
        [255, 190, 150],
    ],
    dtype=np.uint8,
)
_TEAM = np.array([225, 225, 225], dtype=np.uint8)  # team series: light grey, not black
_MEETING = np.array([255, 225, 40], dtype=np.uint8)
_AREA, _SUBAREA = np.array([150, 150, 150], np.uint8), np.array([85, 85, 85], np.uint8)
_FREE, _BLOCKED = np.array([95, 95, 95], np.uint8), np.array([120, 30, 30], np.uint8)
_MAP_BLOCKED = np.array([90, 90, 90], dtype=np.uint8)
_Z_GRID, _Z_TRAIL, _Z_PLAN, _Z_MEAS = 0.01, 0.02, 0.03, 0.05
#: Stride of the ``comm_round`` timeline between meetings: round k of meeting m is 1000 m + k.
COMM_ROUND_STRIDE = 1000


@functools.cache
def _lut(name: str) -> np.ndarray:
    from matplotlib import colormaps  # imported on first use: keeps `import sim` light

    return (colormaps[name](np.linspace(0.0, 1.0, 256))[:, :3] * 255).round().astype(np.uint8)


def _colour(values: np.ndarray, lo: float, hi: float, cmap: str = "viridis") -> np.ndarray:
    """Map values to (k, 3) uint8 colours; values outside [lo, hi] are clipped."""
    span = hi - lo if hi > lo else 1.0
    x = np.clip((np.asarray(values, dtype=float) - lo) / span, 0.0, 1.0)
    return _lut(cmap)[np.nan_to_num(x * 255.0).astype(np.intp)]


def _rect(points: np.ndarray, half: float, z: float) -> np.ndarray:
    """Closed (5, 3) outline of the bounding box of cell centres grown by half a cell."""
    lo, hi = points.min(axis=0) - half, points.max(axis=0) + half
    xs = [lo[0], hi[0], hi[0], lo[0], lo[0]]
    ys = [lo[1], lo[1], hi[1], hi[1], lo[1]]
    return np.column_stack([xs, ys, np.full(5, z)])


def _yaw_quaternions(yaw: np.ndarray) -> np.ndarray:
    """(k, 4) xyzw quaternions of rotations by ``yaw`` about +z."""
    half = 0.5 * np.asarray(yaw, dtype=float)
    zero = np.zeros_like(half)
    return np.column_stack([zero, zero, np.sin(half), np.cos(half)])


def _array(name: str, value: object, shape: tuple[int | None, ...]) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.ndim != len(shape) or any(
        s is not None and s != a for s, a in zip(shape, arr.shape, strict=True)
    ):
        want = "(" + ", ".join("k" if s is None else str(s) for s in shape) + ")"
        raise ValueError(f"{name} has shape {arr.shape}; expected {want}")
    return arr


class RerunRecorder:
    """A :class:`~sim.observer.MissionObserver` that writes everything to a rerun recording.

    Parameters
    ----------
    path : the ``.rrd`` file to write; it appears only when :meth:`close` succeeds.
    application_id, recording_id : rerun identifiers (a random recording id when None).
    blueprint : True for the default layout (3D world, maps, communication graph, plots, log),
        a ``rerun.blueprint.Blueprint`` to use instead, or False for none.
    flush_every : pose samples buffered before they are sent with ``send_columns``.
    trail_stride : one driven-path row every this many pose samples.
    trail_points : at most about this many points per driven-path row (older ones decimated).
    robot_size : (length, width, height) of the box drawn for a robot, metres.
    mean_range, variance_range : colour ranges of the maps; by default the true field's range
        and [0, largest variance of the first map received].
    name : recording name shown by the viewer (for example the scenario and seed).

    Notes
    -----
    Use the recorder as a context manager (or call :meth:`abort` on failure): an exception then
    deletes the temporary file. Disabling rerun through its environment (``RERUN=off``) leaves
    an empty recording.
    """

    def __init__(
        self,
        path: Path | str,
        *,
        application_id: str = "rmipp",
        recording_id: str | None = None,
        blueprint: bool | rrb.Blueprint = True,
        flush_every: int = 512,
        trail_stride: int = 5,
        trail_points: int = 256,
        robot_size: tuple[float, float, float] = (0.5, 0.36, 0.2),
        mean_range: tuple[float, float] | None = None,
        variance_range: tuple[float, float] | None = None,
        name: str | None = None,
    ) -> None:
        self.path = Path(path)
        if self.path.suffix != ".rrd":
            raise ValueError(f"recording path {str(path)!r} must end in '.rrd'")
        if self.path.is_dir():
            raise ValueError(f"recording path {str(path)!r} is a directory; expected a file")
        for arg, val in (("flush_every", flush_every), ("trail_stride", trail_stride),
                         ("trail_points", trail_points)):
            if int(val) < 1:
                raise ValueError(f"{arg}={val!r}; expected a positive integer")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{self.path.name}.", suffix=".part",
                                   dir=self.path.parent)
        os.close(fd)
        self.temporary_path = Path(tmp)
        self._blueprint = blueprint
        self._flush_every, self._stride = int(flush_every), int(trail_stride)
        self._trail_points = int(trail_points)
        self._size = np.asarray(robot_size, dtype=float)
        self._mean_range, self._var_range = mean_range, variance_range
        self._rec = rr.RecordingStream(application_id, recording_id=recording_id)
        self._rec.set_log_time_enabled(False)
        self._rec.save(self.temporary_path)
        if name is not None:
            self._rec.send_recording_name(str(name))
        if not self._rec.is_enabled():
            log.warning("rerun logging is disabled; %s will hold no data", self.path)
        self._closed = False
        self._setup = False
        self._buf_t: list[float] = []
        self._buf_true: list[np.ndarray] = []
        self._buf_est: list[np.ndarray] = []
        self._hist, self._times = np.empty((0, 0, 2)), np.empty(0)
        self._trail_last = -1
        self.pose_samples = 0  # samples received (sent or buffered)
        self._flushed = 0
        self._consensus_next: dict[int, int] = {}
        self._metric_keys: set[str] = set()  # keys with per-robot series
        self._styled: set[str] = set()
        self._t_end = 0.0
        self._links_shown, self._links_time = False, 0.0  # comm/links drawn, not yet cleared
        self._comm_base: dict[int, int] = {}  # first comm_round of each meeting
        self._comm_next = 0
        self._team: dict[str, float | None] = {}
        self._per_robot: dict[str, dict[int, float | None]] = {}
        self._meetings: dict[int, dict[str, object]] = {}

    # ----------------------------------------------------------------------------- helpers
    def _check(self) -> None:
        if self._closed:
            raise RuntimeError(f"recorder for {self.path} is closed")
        if not self._setup:
            raise RuntimeError("on_setup must be called before any other observer method")

    def _time(self, t: float, **sequences: int) -> None:
        self._check()
        self._t_end = max(self._t_end, float(t))
        self._rec.reset_time()
        self._rec.set_time("sim_time", duration=float(t))
        for name, value in sequences.items():
            self._rec.set_time(name, sequence=int(value))

    def _robot(self, robot: int) -> int:
        if not 0 <= int(robot) < self._n:
            raise ValueError(f"robot={robot!r}; expected an index in [0, {self._n})")
        return int(robot)

    def _style(self, entity: str, name: str, colour: np.ndarray, *, points: bool = False) -> None:
        """Name and colour a series once: a line, or points for values that are rarely sent."""
        if entity not in self._styled:
            self._styled.add(entity)
            style = (rr.SeriesPoints(names=[name], colors=[colour], marker_sizes=[5.0])
                     if points else rr.SeriesLines(names=[name], colors=[colour]))
            self._rec.log(entity, style, static=True)

    def _image(self, values: np.ndarray, lo: float, hi: float) -> rr.Image:
        img = np.zeros((*self._shape, 3), dtype=np.uint8)
        colours = _colour(values, lo, hi)
        colours[self._blocked] = _MAP_BLOCKED
        img[self._rows, self._cols] = colours
        return rr.Image(img)

    # ---------------------------------------------------------------------------- protocol
    def on_setup(
        self,
        *,
        world_size: tuple[float, float],
        obstacles: Sequence[Obstacle],
        cell_size: float,
        grid_shape: tuple[int, int],
        centres: np.ndarray,
        blocked: np.ndarray,
        areas: list[np.ndarray],
        subareas: list[list[np.ndarray]],
        meeting_subareas: list[int | None],
        subarea_scores: list[np.ndarray],
        true_field: np.ndarray,
        robot_names: list[str],
        attacked: list[bool],
        starts: np.ndarray,
        goals: np.ndarray,
    ) -> None:
        """Log the static scene, the grid, the areas and meetings, and the true field."""
        if self._closed:
            raise RuntimeError(f"recorder for {self.path} is closed")
        if self._setup:
            raise RuntimeError("on_setup was already called")
        rec, n = self._rec, len(robot_names)
        if n == 0 or len(attacked) != n:
            raise ValueError(f"{n} robot names and {len(attacked)} attacked flags; "
                             "expected one flag per robot and at least one robot")
        centres = _array("centres", centres, (None, 2))
        ncell = len(centres)
        blocked = np.asarray(blocked, dtype=bool)
        true_field = _array("true_field", true_field, (ncell,))
        if blocked.shape != (ncell,):
            raise ValueError(f"blocked has shape {blocked.shape}; expected ({ncell},)")
        starts, goals = _array("starts", starts, (n, 2)), _array("goals", goals, (n, 2))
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
        ny, nx = (int(v) for v in grid_shape)
        h = float(cell_size)
        cols = np.rint((centres[:, 0] - centres[:, 0].min()) / h).astype(np.intp)
        rows = np.rint((centres[:, 1] - centres[:, 1].min()) / h).astype(np.intp)
        if ncell and (cols.max() >= nx or rows.max() >= ny):
            raise ValueError(f"cell centres span {rows.max() + 1} x {cols.max() + 1} cells of "
                             f"{h} m; expected grid_shape {(ny, nx)} to hold them")
        self._shape, self._cols, self._rows = (ny, nx), cols, ny - 1 - rows  # image row 0 = north
        self._n = n
        self._display = [str(s) for s in robot_names]
        self._names = [rr.escape_entity_path_part(s) for s in self._display]
        self._attacked = [bool(a) for a in attacked]
        self._colours = np.array([_RED if a else _PALETTE[i % len(_PALETTE)]
                                  for i, a in enumerate(self._attacked)], dtype=np.uint8)
        self._blocked = blocked.copy()
        lo, hi = (float(true_field.min()), float(true_field.max())) if ncell else (0.0, 1.0)
        self._mean_range = self._mean_range or (lo, hi)
        self._hist, self._times = np.empty((1024, n, 2)), np.empty(1024)
        self._labels = [f"{s} (attacked)" if a else s
                        for s, a in zip(self._display, self._attacked, strict=True)]
        self._planned = [float(subarea_scores[a][c]) if c is not None and len(subarea_scores[a])
                         else None for a, c in enumerate(meeting_subareas)]
        self._setup = True

        w, d = (float(v) for v in world_size)
        self._world = (w, d)
        rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        rec.log("world/bounds", rr.LineStrips3D([_rect(np.array([[0, 0], [w, d]]), 0.0, 0.0)],
                                                colors=[[120, 120, 120]]), static=True)
        if len(obstacles):
            ctr = np.array([np.asarray(o[0], dtype=float) for o in obstacles])
            half = np.array([np.asarray(o[1], dtype=float) for o in obstacles])
            height = np.array([float(o[2]) for o in obstacles])
            yaw = np.array([float(o[3]) for o in obstacles])
            rec.log("world/obstacles", rr.Boxes3D(
                centers=np.column_stack([ctr, height / 2]),
                half_sizes=np.column_stack([half, height / 2]),
                quaternions=_yaw_quaternions(yaw), colors=[[150, 150, 160]], fill_mode="solid",
            ), static=True)
        rec.log("world/grid", rr.Points3D(np.column_stack([centres, np.full(ncell, _Z_GRID)]),
                                          colors=np.where(blocked[:, None], _BLOCKED, _FREE),
                                          radii=np.where(blocked, 0.2 * h, 0.04 * h)),
                static=True)
        if blocked.any():
            nb = int(blocked.sum())
            rec.log("world/grid/blocked", rr.Boxes3D(  # flat squares over the grid points
                centers=np.column_stack([centres[blocked], np.full(nb, _Z_GRID)]),
                half_sizes=[[0.45 * h, 0.45 * h, 0.005]], colors=[_BLOCKED],
                fill_mode="solid"), static=True)
        for a, cells in enumerate(areas):
            cells = np.asarray(cells, dtype=np.intp)
            if not len(cells):
                continue
            rec.log(f"world/areas/{a}", rr.LineStrips3D([_rect(centres[cells], h / 2, 0.0)],
                                                        colors=[_AREA], radii=0.03,
                                                        labels=[f"area {a}"], show_labels=False),
                    static=True)
            subs = [np.asarray(s, dtype=np.intp) for s in subareas[a]]
            scores = np.asarray(subarea_scores[a], dtype=float)
            if not len(scores):  # not scored (for example no meeting planning)
                scores = np.full(len(subs), np.nan)
            strips = [_rect(centres[s], h / 2, 0.005) for s in subs if len(s)]
            labels = [f"{a}.{i}: P_r {scores[i]:.2f}" if np.isfinite(scores[i]) else f"{a}.{i}"
                      for i, s in enumerate(subs) if len(s)]
            if strips:
                rec.log(f"world/areas/{a}/subareas", rr.LineStrips3D(
                    strips, colors=[_SUBAREA], radii=0.012, labels=labels, show_labels=False),
                    static=True)
        self._log_meetings(centres, h, subareas, meeting_subareas, goals)
        for ent, xy in (("world/starts", starts), ("world/goals", goals)):
            rec.log(ent, rr.Points3D(np.column_stack([xy, np.zeros(n)]), colors=self._colours,
                                     radii=0.12, labels=self._labels, show_labels=False),
                    static=True)
        for j, name in enumerate(self._names):
            col = self._colours[j]
            pale = (0.5 * col + 127.5).astype(np.uint8)
            # Colours and radii only: the half sizes and the label travel with every pose, so
            # no box is drawn at the origin on a timeline without poses.
            rec.log(f"world/robots/{name}", rr.Boxes3D.from_fields(
                colors=[col], fill_mode="solid"), rr.Arrows3D.from_fields(colors=[col], radii=0.03),
                static=True)
            rec.log(f"world/robots/{name}/estimate", rr.Points3D.from_fields(
                colors=[pale], radii=0.08), rr.Arrows3D.from_fields(colors=[pale], radii=0.02),
                static=True)
            rec.log(f"world/trails/{name}", rr.LineStrips3D.from_fields(colors=[col], radii=0.045),
                    static=True)
        if ncell:
            rec.log("maps/true_field", self._image(true_field, *self._mean_range), static=True)
        for entity, label in (("comm/robust", "robust"), ("comm/edges/realised", "realised"),
                              ("comm/edges/union", "union")):
            rec.log(entity, rr.SeriesPoints(names=[label], marker_sizes=[4.0]), static=True)
        self._log_legend()
        self._time(0.0)
        self._rec.log("metrics/summary", rr.TextDocument(
            "No metrics yet: the tables fill in after each meeting and at the end of the mission.",
            media_type="text/markdown"))

    def _log_meetings(self, centres: np.ndarray, h: float, subareas: list[list[np.ndarray]],
                      meeting_subareas: list[int | None], goals: np.ndarray) -> None:
        """Outline the chosen meeting subareas and, for a last area without one, the goals."""
        rec, met, labels = self._rec, [], []
        for a, choice in enumerate(meeting_subareas):
            if choice is not None:
                cells = np.asarray(subareas[a][choice], dtype=np.intp)
                met.append(_rect(centres[cells], h / 2, 0.01))
                score = "" if self._planned[a] is None else f": P_r {self._planned[a]:.3f}"
                labels.append(f"meeting {a}{score}")
        if met:
            rec.log("world/meetings", rr.LineStrips3D(met, colors=[_MEETING], radii=0.07,
                                                      labels=labels, show_labels=False),
                    static=True)
            # One label per meeting, alternately above and below its outline: adjacent meetings
            # do not write over each other.
            anchors = [[0.5 * (r[0, 0] + r[1, 0]), (r[2, 1] + 0.35 * h) if i % 2 == 0
                        else (r[0, 1] - 0.35 * h), 0.02] for i, r in enumerate(met)]
            rec.log("world/meetings/labels", rr.Points3D(anchors, colors=[_MEETING], radii=0.01,
                                                         labels=labels), static=True)
        if meeting_subareas and meeting_subareas[-1] is None:
            final = _rect(goals, h / 2, 0.01)
            rec.log("world/meetings/final", rr.LineStrips3D(
                [final], colors=[_MEETING], radii=0.07, labels=["final meeting"],
                show_labels=False), static=True)
            anchor = [0.5 * (final[0, 0] + final[1, 0]), final[0, 1] - 0.35 * h, 0.02]
            rec.log("world/meetings/final/label", rr.Points3D(
                [anchor], colors=[_MEETING], radii=0.01, labels=["final meeting"]), static=True)

    def _log_legend(self) -> None:
        (lo, hi), var = self._mean_range, self._var_range
        vtext = "set by the first map" if var is None else f"{var[0]:.4g} .. {var[1]:.4g}"
        text = ("Maps use the viridis colour map (dark blue low, yellow high), north up; "
                "grey cells are blocked.\n\n"
                f"* mean and true field: {lo:.4g} .. {hi:.4g}\n* variance: {vtext}\n")
        self._rec.log("maps/legend", rr.TextDocument(text, media_type="text/markdown"),
                      static=True)

    def on_poses(self, *, t: float, true_poses: np.ndarray, est_poses: np.ndarray) -> None:
        """Buffer one pose sample of every robot; sent in batches with ``send_columns``."""
        self._check()
        true = _array("true_poses", true_poses, (self._n, 3)).copy()
        est = _array("est_poses", est_poses, (self._n, 3)).copy()
        self._t_end = max(self._t_end, float(t))
        if self._links_shown and float(t) > self._links_time:  # driving resumed after a meeting
            self._time(t)
            self._rec.log("comm/links", rr.Clear(recursive=False))
            self._links_shown = False
        if self.pose_samples == len(self._hist):
            self._hist = np.concatenate([self._hist, np.empty_like(self._hist)])
            self._times = np.concatenate([self._times, np.empty_like(self._times)])
        self._hist[self.pose_samples] = true[:, :2]
        self._times[self.pose_samples] = float(t)
        self._buf_t.append(float(t))
        self._buf_true.append(true)
        self._buf_est.append(est)
        self.pose_samples += 1
        if len(self._buf_t) >= self._flush_every:
            self._flush_poses(final=False)

    def _flush_poses(self, *, final: bool) -> None:
        """Send buffered poses and the driven-path rows that fall in them (and the last one)."""
        rec, (length, _, height) = self._rec, self._size
        m, base = len(self._buf_t), self._flushed
        rows = [i for i in range(base, base + m) if i % self._stride == 0]
        last = self.pose_samples - 1
        if final and last >= 0 and last != self._trail_last and rows[-1:] != [last]:
            rows.append(last)
        if rows:
            self._trail_last = rows[-1]
            index = [rr.TimeColumn("sim_time", duration=self._times[rows])]
            for j, name in enumerate(self._names):
                rec.send_columns(f"world/trails/{name}", indexes=index, columns=
                                 rr.LineStrips3D.columns(strips=[self._trail(j, i) for i in rows]))
        if not m:
            return
        t = np.asarray(self._buf_t)
        true, est = np.stack(self._buf_true), np.stack(self._buf_est)  # (m, n, 3)
        index = [rr.TimeColumn("sim_time", duration=t)]
        zc, za = np.full(m, height / 2), np.full(m, height + 0.02)
        for j, name in enumerate(self._names):
            x, y, yaw = true[:, j, 0], true[:, j, 1], true[:, j, 2]
            head = length * np.column_stack([np.cos(yaw), np.sin(yaw), np.zeros(m)])
            rec.send_columns(f"world/robots/{name}", indexes=index, columns=[
                *rr.Boxes3D.columns(centers=np.column_stack([x, y, zc]),
                                    quaternions=_yaw_quaternions(yaw),
                                    half_sizes=np.tile(self._size / 2, (m, 1)),
                                    labels=[self._labels[j]] * m),
                *rr.Arrows3D.columns(origins=np.column_stack([x, y, za]), vectors=head)])
            ex, ey, eyaw = est[:, j, 0], est[:, j, 1], est[:, j, 2]
            ehead = 0.8 * length * np.column_stack([np.cos(eyaw), np.sin(eyaw), np.zeros(m)])
            epos = np.column_stack([ex, ey, za])
            rec.send_columns(f"world/robots/{name}/estimate", indexes=index, columns=[
                *rr.Points3D.columns(positions=epos),
                *rr.Arrows3D.columns(origins=epos, vectors=ehead)])
            entity = f"metrics/pose_error/{name}"
            self._style(entity, self._display[j], self._colours[j])
            rec.send_columns(entity, indexes=index,
                             columns=rr.Scalars.columns(scalars=np.hypot(ex - x, ey - y)))
        self._flushed += m
        self._buf_t, self._buf_true, self._buf_est = [], [], []

    def _trail(self, robot: int, upto: int) -> np.ndarray:
        """Driven path of ``robot`` up to sample ``upto`` (inclusive), at most ~trail_points."""
        step = -(-(upto + 1) // self._trail_points)
        idx = np.arange(0, upto + 1, step)
        if idx[-1] != upto:
            idx = np.append(idx, upto)
        xy = self._hist[idx, robot]
        return np.column_stack([xy, np.full(len(idx), _Z_TRAIL)])

    def on_plan(
        self, *, t: float, area: int, robot: int, path: np.ndarray, q: np.ndarray, gain: float
    ) -> None:
        """Log the plan as a line strip, the MI location ``q`` and its gain."""
        self._time(t)
        j = self._robot(robot)
        path = _array("path", path, (None, 2))
        q = _array("q", q, (2,))
        name, col = self._names[j], self._colours[j]
        faint = np.append(col, 150).astype(np.uint8)  # thinner and translucent vs the trail
        self._rec.log(f"world/plans/{name}", rr.LineStrips3D(
            [np.column_stack([path, np.full(len(path), _Z_PLAN)])], colors=[faint], radii=0.02,
            labels=[f"{self._display[j]} area {int(area)}"], show_labels=False))
        self._rec.log(f"world/plans/{name}/q", rr.Points3D(
            [[q[0], q[1], _Z_PLAN]], colors=[faint], radii=0.12,
            labels=[f"{self._display[j]} q, gain {gain:.3g}"], show_labels=False))
        entity = f"metrics/plan_gain/{name}"
        self._style(entity, self._display[j], col, points=True)
        self._rec.log(entity, rr.Scalars(float(gain)))

    def on_measurements(
        self,
        *,
        t: float,
        robot: int,
        positions: np.ndarray,
        values: np.ndarray,
        attacked: bool,
        times: np.ndarray | None = None,
    ) -> None:
        """Log readings as points coloured by value, each at its own time when ``times`` is given.

        An attacked robot's readings sit on larger red discs, a red ring seen from above that
        leaves the value colour visible. With ``times`` the points are sent as one column batch
        (one row per reading), so they appear in the viewer as they were collected.
        """
        self._time(t)
        j = self._robot(robot)
        pos = _array("positions", positions, (None, 2))
        k = len(pos)
        vals = _array("values", values, (k,))
        if times is not None:
            times = _array("times", times, (k,))
            if not np.isfinite(times).all():
                raise ValueError(f"times {times!r} are not all finite; expected (k,) seconds")
        if not k:
            return
        name = self._names[j]
        layers = [(f"world/measurements/{name}", _Z_MEAS, _colour(vals, *self._mean_range), 0.07)]
        if attacked:
            layers.append((f"world/measurements/{name}/attacked", _Z_MEAS - 0.02,
                           np.tile(_RED, (k, 1)), 0.12))
        for entity, z, colours, radius in layers:
            xyz = np.column_stack([pos, np.full(k, z)])
            if times is None:
                self._rec.log(entity, rr.Points3D(xyz, colors=colours, radii=radius))
            else:
                self._t_end = max(self._t_end, float(times.max()))
                self._rec.send_columns(
                    entity, indexes=[rr.TimeColumn("sim_time", duration=times)],
                    columns=rr.Points3D.columns(positions=xyz, colors=colours,
                                                radii=np.full(k, radius)))

    def on_maps(self, *, t: float, robot: int, mean: np.ndarray, variance: np.ndarray) -> None:
        """Log a robot's learned mean and variance maps as colour-mapped images."""
        self._time(t)
        j = self._robot(robot)
        ncell = len(self._cols)
        mean = _array("mean", mean, (ncell,))
        var = _array("variance", variance, (ncell,))
        if self._var_range is None:
            self._var_range = (0.0, float(np.nanmax(var)) if ncell else 1.0)
            self._log_legend()
        name = self._names[j]
        self._rec.log(f"maps/{name}/mean", self._image(mean, *self._mean_range))
        self._rec.log(f"maps/{name}/variance", self._image(var, *self._var_range))

    def on_comm_round(
        self,
        *,
        t: float,
        meeting: int,
        round: int,
        positions: np.ndarray,
        probabilities: np.ndarray,
        realised: np.ndarray,
        union: np.ndarray,
        robust: bool,
    ) -> None:
        """Log the realised graph, the union so far, the link probabilities and the flag.

        The ``comm_round`` timeline value is ``COMM_ROUND_STRIDE * meeting + round`` (moved on
        if an earlier meeting ran past it), so every meeting's rounds start at a round number.
        """
        m, k = int(meeting), int(round)
        if k < 0 or m < 0:
            raise ValueError(f"meeting={meeting!r}, round={round!r}; expected non-negative "
                             "integers")
        if m not in self._comm_base:
            self._comm_base[m] = max(COMM_ROUND_STRIDE * m, self._comm_next)
        seq = self._comm_base[m] + k
        self._comm_next = max(self._comm_next, seq + 1)
        self._time(t, comm_round=seq)
        info = self._meetings.setdefault(m, {})
        info["rounds"], info["robust"] = int(info.get("rounds", 0)) + 1, bool(robust)
        self._links_shown, self._links_time = True, float(t)
        n, rec = self._n, self._rec
        pos = _array("positions", positions, (n, 2))
        prob = _array("probabilities", probabilities, (n, n))
        real = np.asarray(realised, dtype=bool)
        uni = np.asarray(union, dtype=bool)
        for label, mat in (("realised", real), ("union", uni)):
            if mat.shape != (n, n):
                raise ValueError(f"{label} has shape {mat.shape}; expected ({n}, {n})")
        off = ~np.eye(n, dtype=bool)
        nodes = rr.GraphNodes(self._display, positions=pos * [40.0, -40.0],
                              colors=self._colours, labels=self._display)
        for entity, mat in (("comm/graph", real), ("comm/union", uni)):
            edges = [(self._display[u], self._display[v]) for u, v in np.argwhere(mat & off)]
            rec.log(entity, nodes, rr.GraphEdges(edges, graph_type="directed"))
        # Edge u -> v is drawn from u to the midpoint: both directions stay visible.
        us, vs = np.nonzero(off & ((prob > 0.01) | real))
        z = self._size[2] + 0.3
        pairs = list(zip(us.tolist(), vs.tolist(), strict=True))
        strips = [np.array([[*pos[u], z], [*(0.5 * (pos[u] + pos[v])), z]]) for u, v in pairs]
        rec.log("comm/links", rr.LineStrips3D(
            strips, colors=_colour(prob[us, vs], 0.0, 1.0, "RdYlGn"),
            radii=np.where(real[us, vs], 0.05, 0.015),
            labels=[f"{prob[u, v]:.2f}" for u, v in pairs], show_labels=False))
        rec.log("comm/robust", rr.Scalars(1.0 if robust else 0.0))
        rec.log("comm/edges/realised", rr.Scalars(float((real & off).sum())))
        rec.log("comm/edges/union", rr.Scalars(float((uni & off).sum())))

    def on_consensus(
        self, *, t: float, meeting: int, values: np.ndarray, rule: str, converged: bool
    ) -> None:
        """Send every robot's (s_k, l_k) history on the ``consensus_round`` timeline."""
        self._time(t)
        vals = _array("values", values, (None, self._n, 2))
        m = int(meeting)
        start = self._consensus_next.get(m, 0)
        self._consensus_next[m] = start + len(vals)
        index = [rr.TimeColumn("consensus_round", sequence=np.arange(start, start + len(vals)))]
        for j, name in enumerate(self._names):
            for k, quantity in enumerate(("signal", "length")):
                entity = f"consensus/{m}/{quantity}/{name}"
                self._style(entity, self._display[j], self._colours[j])
                self._rec.send_columns(entity, indexes=index,
                                       columns=rr.Scalars.columns(scalars=vals[:, j, k]))
        self._rec.log(f"consensus/{m}/log", rr.TextLog(
            f"meeting {m}: {rule}, {len(vals) - 1} iterations, converged={bool(converged)}",
            level="INFO" if converged else "WARN"))
        info = self._meetings.setdefault(m, {})
        honest = ~np.asarray(self._attacked)
        info.update(rule=str(rule), iterations=len(vals) - 1, converged=bool(converged),
                    consensus=vals[-1][honest].mean(axis=0) if len(vals) and honest.any()
                    else None)
        self._log_summary()

    def _scalars(self, metrics: Mapping[str, float | None], robot: int | None) -> None:
        """Log numbers as points (usually one per run); None means not applicable: not plotted."""
        for key, value in metrics.items():
            if value is None:
                number = None
            else:
                try:
                    number = float(value)
                except (TypeError, ValueError):
                    raise ValueError(f"metric {key!r}={value!r}; expected a number or None"
                                     ) from None
            part = rr.escape_entity_path_part(str(key))
            if robot is None:
                entity = f"metrics/{part}"
                self._team[str(key)] = number
                self._style(entity, "team", _TEAM, points=True)
            else:
                self._metric_keys.add(part)
                entity = f"metrics/{part}/{self._names[robot]}"
                self._per_robot.setdefault(str(key), {})[robot] = number
                self._style(entity, self._display[robot], self._colours[robot], points=True)
            if number is not None:
                self._rec.log(entity, rr.Scalars(number))
        self._log_summary()

    def _log_summary(self) -> None:
        """Markdown tables of everything reported so far, at the current time."""
        def cell(v: object) -> str:
            if v is None:
                return "n/a"
            if isinstance(v, bool):
                return "yes" if v else "no"
            if isinstance(v, int | np.integer):
                return str(int(v))
            return f"{float(v):.4g}"

        parts = [f"# Mission summary (t = {self._t_end:.1f} s)"]
        if self._per_robot:
            keys = list(self._per_robot)
            rows = [f"| robot | {' | '.join(keys)} |", "|---" * (len(keys) + 1) + "|"]
            rows += [f"| {self._labels[j]} | "
                     + " | ".join(cell(self._per_robot[k].get(j)) for k in keys) + " |"
                     for j in range(self._n)]
            if any(k in self._team for k in keys):
                rows.append("| **team** | " + " | ".join(cell(self._team.get(k)) for k in keys)
                            + " |")
            parts += ["## Per robot", "\n".join(rows)]
        if self._meetings:
            rows = ["| meeting | planned P_r | comm rounds | robust | rule | iterations | "
                    "converged | s_k | l_k |", "|---" * 9 + "|"]
            for m in sorted(self._meetings):
                info = self._meetings[m]
                sk = info.get("consensus")
                planned = self._planned[m] if 0 <= m < len(self._planned) else None
                label = "final" if m == len(self._planned) - 1 and planned is None else str(m)
                rows.append(" | ".join([
                    f"| {label}", cell(planned), cell(info.get("rounds")), cell(info.get("robust")),
                    str(info.get("rule", "n/a")), cell(info.get("iterations")),
                    cell(info.get("converged")), cell(None if sk is None else sk[0]),
                    cell(None if sk is None else sk[1])]) + " |")
            parts += ["## Meetings", "\n".join(rows),
                      "s_k, l_k: mean over the honest robots after consensus."]
        team = {k: v for k, v in self._team.items() if k not in self._per_robot}
        if team:
            rows = ["| metric | team |", "|---|---|"]
            rows += [f"| {k} | {cell(v)} |" for k, v in team.items()]
            parts += ["## Team", "\n".join(rows)]
        self._rec.log("metrics/summary", rr.TextDocument("\n\n".join(parts),
                                                        media_type="text/markdown"))

    def on_metrics(self, *, t: float, metrics: Mapping[str, float | None]) -> None:
        """Log team metrics as points at ``metrics/<key>`` and in ``metrics/summary``."""
        self._time(t)
        self._scalars(metrics, None)

    def on_robot_metrics(self, *, t: float, robot: int,
                         metrics: Mapping[str, float | None]) -> None:
        """Log a robot's metrics as points at ``metrics/<key>/<name>`` and in the summary."""
        self._time(t)
        self._scalars(metrics, self._robot(robot))

    def on_event(self, *, t: float, text: str, level: str = "INFO") -> None:
        """Log a mission event line with its level (TRACE .. CRITICAL; WARNING means WARN)."""
        lvl = _LEVEL_ALIASES.get(str(level).upper(), str(level).upper())
        if lvl not in _LEVELS:
            raise ValueError(f"level={level!r}; expected one of {sorted(_LEVELS)}")
        self._time(t)
        self._rec.log("log", rr.TextLog(str(text), level=lvl))

    # ---------------------------------------------------------------------------- lifecycle
    def default_blueprint(self) -> rrb.Blueprint:
        """The layout for what was recorded so far.

        Left, most of the window: the world seen from above (orbit to tilt it) over the mission
        log. Right: maps and communication tabs over the plot tabs (pose error first, then plan
        gains, consensus per meeting, end-of-mission errors and the summary tables). The
        blueprint and selection panels start collapsed; the time panel is on ``sim_time``.
        """
        pairs = list(zip(self._names, self._display, strict=True)) if self._setup else []
        w, d = self._world if self._setup else (10.0, 10.0)
        trails = rrb.VisibleTimeRanges(timeline="sim_time", start=rrb.TimeRangeBoundary.infinite(),
                                       end=rrb.TimeRangeBoundary.cursor_relative())
        history = {f"world/measurements/{s}{sub}": trails for s, _ in pairs
                   for sub in ("", "/attacked")}
        # Straight down on the world centre with +y up on screen (north up, as the maps), high
        # enough for the whole world to fit.
        eye = rrb.EyeControls3D(position=[w / 2, d / 2 + 0.01 * d, 1.05 * max(w, d)],
                                look_target=[w / 2, d / 2, 0.0], eye_up=[0.0, 1.0, 0.0])
        world = rrb.Spatial3DView(name="World", origin="/",
                                  contents=["+ /world/**", "+ /comm/links"], overrides=history,
                                  eye_controls=eye)
        logs = rrb.TextLogView(name="Log", origin="/")
        cols = 3 if len(pairs) > 3 else 2
        maps = rrb.Vertical(
            rrb.Tabs(
                rrb.Grid(rrb.Spatial2DView(name="true field", origin="maps/true_field"),
                         *[rrb.Spatial2DView(name=f"{d} mean", origin=f"maps/{s}/mean")
                           for s, d in pairs], grid_columns=cols, name="Mean"),
                rrb.Grid(*[rrb.Spatial2DView(name=f"{d} variance", origin=f"maps/{s}/variance")
                           for s, d in pairs], grid_columns=cols, name="Variance")),
            rrb.TextDocumentView(name="Map colours", origin="maps/legend"),
            row_shares=[5, 1], name="Maps")
        comms = rrb.Tabs(
            rrb.GraphView(name="Realised links (comm_round timeline)", origin="comm/graph"),
            rrb.GraphView(name="Union of rounds (comm_round timeline)", origin="comm/union"),
            self._robustness_views(),
            name="Communication")
        # The whole mission, with a margin so that points at its ends are not cut in half.
        pad = 0.03 * max(self._t_end, 1.0)
        mission = rrb.TimeAxis(view_range=rrb.TimeRange(
            start=rrb.TimeRangeBoundary.absolute(seconds=-pad),
            end=rrb.TimeRangeBoundary.absolute(seconds=self._t_end + pad)))
        plots = [rrb.TimeSeriesView(name="Pose error", origin="metrics/pose_error",
                                    axis_x=mission),
                 rrb.TimeSeriesView(name="Plan gain", origin="metrics/plan_gain", axis_x=mission)]
        consensus = [rrb.TimeSeriesView(name=f"meeting {m}: {q} (consensus_round timeline)",
                                        origin=f"consensus/{m}/{quantity}")
                     for m in sorted(self._consensus_next)
                     for quantity, q in (("signal", "s_k"), ("length", "l_k"))]
        if consensus:
            plots.append(rrb.Grid(*consensus, grid_columns=2,
                                  name="Consensus (consensus_round timeline)"))
        if self._metric_keys:
            plots.append(rrb.Grid(*[rrb.TimeSeriesView(name=key, origin=f"metrics/{key}",
                                                       contents=["+ $origin/**"], axis_x=mission)
                                    for key in sorted(self._metric_keys)],
                                  name="Final errors"))
        plots.append(rrb.TextDocumentView(name="Summary", origin="metrics/summary"))
        return rrb.Blueprint(
            rrb.Horizontal(
                rrb.Vertical(world, logs, row_shares=[3, 1]),
                rrb.Vertical(rrb.Tabs(maps, comms), rrb.Tabs(*plots, name="Plots"),
                             row_shares=[1, 1]),
                column_shares=[3, 2]),
            rrb.BlueprintPanel(state="collapsed"), rrb.SelectionPanel(state="collapsed"),
            rrb.TimePanel(timeline="sim_time", state="expanded"), collapse_panels=False)

    def _robustness_views(self) -> rrb.View | rrb.Container:
        """Flag and edge counts per round; one plot per meeting, zoomed on its rounds."""
        contents = ["+ /comm/robust", "+ /comm/edges/**"]
        if not self._comm_base:
            return rrb.TimeSeriesView(name="Robustness (comm_round timeline)", origin="comm",
                                      contents=contents)
        views = []
        for m, base in sorted(self._comm_base.items()):
            rounds = int(self._meetings.get(m, {}).get("rounds", 1))
            span = rrb.TimeAxis(view_range=rrb.TimeRange(
                start=rrb.TimeRangeBoundary.absolute(seq=base - 1),
                end=rrb.TimeRangeBoundary.absolute(seq=base + rounds + 1)))
            views.append(rrb.TimeSeriesView(name=f"meeting {m} (comm_round timeline)",
                                            origin="comm", contents=contents, axis_x=span))
        return rrb.Grid(*views, name="Robustness (comm_round timeline)")

    def close(self) -> None:
        """Flush buffered poses, write the blueprint, close the file and move it to ``path``."""
        if self._closed:
            return
        try:
            self._flush_poses(final=True)
            if self._blueprint is True:
                self._rec.send_blueprint(self.default_blueprint())
            elif self._blueprint is not False:
                self._rec.send_blueprint(self._blueprint)
            self._rec.flush()
            self._rec.disconnect()
            self._closed = True
            umask = os.umask(0)
            os.umask(umask)
            os.chmod(self.temporary_path, 0o666 & ~umask)  # mkstemp made it private (0600)
            os.replace(self.temporary_path, self.path)
        except BaseException:
            self.abort()
            raise
        log.info("wrote recording %s (%d pose samples)", self.path, self.pose_samples)

    def abort(self) -> None:
        """Stop recording and delete the temporary file; nothing appears at ``path``."""
        self._closed = True
        try:
            self._rec.disconnect()
        finally:
            self.temporary_path.unlink(missing_ok=True)

    def __enter__(self) -> RerunRecorder:
        return self

    def __exit__(self, exc_type: object, exc: object, tb: object) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()
