"""Record a mission to a rerun ``.rrd`` file: :class:`RerunRecorder`, a :class:`MissionObserver`.

The recorder owns its own :class:`rerun.RecordingStream` (never the global one) and writes to a
hidden temporary file next to ``path`` (``.<name>.<random>.part``); :meth:`RerunRecorder.close`
flushes the stream, closes the file sink and renames the file to ``path``. A run that crashes
before ``close`` therefore never leaves a file at ``path``: :meth:`RerunRecorder.abort` (and the
context manager, on an exception) deletes the temporary file; a process killed outright leaves
only the ``.part`` file, whose name says it is incomplete.

The entity paths and timelines are listed in :mod:`rmipp.sim.mission.recording`.
"""

from __future__ import annotations

import logging
import os
import tempfile
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from rmipp.sim.files import FILE_MODE
from rmipp.sim.mission.observer import Obstacle
from rmipp.sim.mission.recording.bars import log_final_errors
from rmipp.sim.mission.recording.blueprint import TABS, Layout, default_blueprint
from rmipp.sim.mission.recording.comm import style_comm
from rmipp.sim.mission.recording.consensus import log_hold, log_truth, style_series
from rmipp.sim.mission.recording.maps import MapPainter, log_legend
from rmipp.sim.mission.recording.marks import log_plan, log_readings
from rmipp.sim.mission.recording.meetings import MeetingLog, Team
from rmipp.sim.mission.recording.poses import PoseTrack
from rmipp.sim.mission.recording.scene import check_setup, log_scene, log_world_legend
from rmipp.sim.mission.recording.style import (
    LEVEL_ALIASES,
    LEVELS,
    PALETTE,
    TEAM,
    check_array,
)
from rmipp.sim.mission.recording.summary import as_number, summary_markdown

__all__ = ["RerunRecorder"]

log = logging.getLogger(__name__)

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
    active_tab : the tab the default layout opens on the right (one of :data:`.blueprint.TABS`).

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
        active_tab: str = "Summary",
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
        if active_tab not in TABS:
            raise ValueError(f"active_tab={active_tab!r}; expected one of {', '.join(TABS)}")
        self._active_tab = str(active_tab)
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
        self._poses: PoseTrack | None = None
        self._truth: tuple[float, float] | None = None
        self._log: MeetingLog = None  # type: ignore[assignment]  # made by on_setup
        self._metric_keys: set[str] = set()  # keys with per-robot series
        self._styled: set[str] = set()
        self._t_end = 0.0
        self._links_shown, self._links_time = False, 0.0  # comm/links drawn, not yet cleared
        self._team: dict[str, float | None] = {}
        self._per_robot: dict[str, dict[int, float | None]] = {}

    @property
    def pose_samples(self) -> int:
        """Pose samples received (sent or buffered)."""
        return 0 if self._poses is None else self._poses.samples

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
        true_signal: float | None = None,
        true_length: float | None = None,
    ) -> None:
        """Log the static scene, the grid, the areas and meetings, and the true field."""
        if self._closed:
            raise RuntimeError(f"recorder for {self.path} is closed")
        if self._setup:
            raise RuntimeError("on_setup was already called")
        rec, n = self._rec, len(robot_names)
        centres, blocked, true_field, starts, goals = check_setup(
            n=n, attacked=attacked, centres=centres, blocked=blocked, true_field=true_field,
            starts=starts, goals=goals, areas=areas, subareas=subareas,
            meeting_subareas=meeting_subareas, subarea_scores=subarea_scores)
        ncell = len(centres)
        h = float(cell_size)
        self._maps = MapPainter(centres, blocked, grid_shape, h)
        self._n = n
        self._display = [str(s) for s in robot_names]
        self._names = [rr.escape_entity_path_part(s) for s in self._display]
        self._attacked = [bool(a) for a in attacked]
        self._colours = PALETTE[np.arange(n) % len(PALETTE)]  # by index, never by role
        lo, hi = (float(true_field.min()), float(true_field.max())) if ncell else (0.0, 1.0)
        self._mean_range = self._mean_range or (lo, hi)
        self._labels = [f"{s} (attacked)" if a else s
                        for s, a in zip(self._display, self._attacked, strict=True)]
        self._planned = [float(subarea_scores[a][c]) if c is not None and len(subarea_scores[a])
                         else None for a, c in enumerate(meeting_subareas)]
        known = true_signal is not None and true_length is not None
        self._truth = (float(true_signal), float(true_length)) if known else None
        self._poses = PoseTrack(
            rec, self._names, self._labels, self._size, attacked=self._attacked,
            flush_every=self._flush_every,
            trail_stride=self._stride, trail_points=self._trail_points,
            style=lambda entity, j: self._style(entity, self._display[j], self._colours[j]))
        self._log = MeetingLog(rec, Team(self._names, self._display, self._labels, self._colours,
                                         self._attacked, self._planned, self._truth),
                               link_height=float(self._size[2]) + 0.3,
                               style=lambda entity, j: self._style(entity, self._display[j],
                                                                   self._colours[j]))
        self._setup = True

        w, d = (float(v) for v in world_size)
        self._world = (w, d)
        log_scene(rec, world_size=(w, d), obstacles=obstacles, cell_size=h, centres=centres,
                  blocked=blocked, areas=areas, subareas=subareas,
                  meeting_subareas=meeting_subareas, subarea_scores=subarea_scores,
                  planned=self._planned, starts=starts, goals=goals, colours=self._colours,
                  labels=self._labels)
        log_world_legend(rec, (w, d))
        self._poses.style_robots(self._colours)
        if ncell:
            rec.log("maps/true_field", self._maps.image(true_field, *self._mean_range),
                    static=True)
            for entity in ("maps/true_field", *[f"maps/{name}/mean" for name in self._names]):
                self._maps.log_scale(rec, entity, *self._mean_range)
        style_comm(rec)
        self._log_legend()
        style_series(rec, self._names, self._display, self._colours, self._attacked,
                     self._truth is not None)
        self._time(0.0)
        if self._truth is not None:
            log_truth(rec, 0.0, self._truth)
        self._rec.log("metrics/summary", rr.TextDocument(
            "No metrics yet: the tables fill in after each meeting and at the end of the mission.",
            media_type="text/markdown"))

    def _log_legend(self) -> None:
        log_legend(self._rec, self._mean_range, self._var_range)

    def on_poses(self, *, t: float, true_poses: np.ndarray, est_poses: np.ndarray) -> None:
        """Buffer one pose sample of every robot; sent in batches with ``send_columns``."""
        self._check()
        true = check_array("true_poses", true_poses, (self._n, 3)).copy()
        est = check_array("est_poses", est_poses, (self._n, 3)).copy()
        self._t_end = max(self._t_end, float(t))
        if self._links_shown and float(t) > self._links_time:  # driving resumed after a meeting
            self._time(t)
            self._rec.log("comm/links", rr.Clear(recursive=False))
            self._links_shown = False
        self._poses.add(float(t), true, est)

    def on_plan(
        self, *, t: float, area: int, robot: int, path: np.ndarray, q: np.ndarray, gain: float
    ) -> None:
        """Log the plan as a line strip, the MI location ``q`` and its gain (:mod:`.marks`)."""
        self._time(t)
        j = self._robot(robot)
        log_plan(self._rec, name=self._names[j], display=self._display[j],
                 colour=self._colours[j], area=area, path=path, q=q, gain=gain)
        entity = f"metrics/plan_gain/{self._names[j]}"
        self._style(entity, self._display[j], self._colours[j], points=True)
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
        """Log readings as points coloured by value, each at its own time when ``times`` is
        given; an attacked robot's on red discs (:mod:`.marks`)."""
        self._time(t)
        j = self._robot(robot)
        last = log_readings(self._rec, name=self._names[j], positions=positions, values=values,
                            attacked=attacked, times=times, value_range=self._mean_range)
        if last is not None:
            self._t_end = max(self._t_end, last)

    def on_maps(self, *, t: float, robot: int, mean: np.ndarray, variance: np.ndarray) -> None:
        """Log a robot's learned mean and variance maps as colour-mapped images."""
        self._time(t)
        j = self._robot(robot)
        ncell = self._maps.cells
        mean = check_array("mean", mean, (ncell,))
        var = check_array("variance", variance, (ncell,))
        if self._var_range is None:
            self._var_range = (0.0, float(np.nanmax(var)) if ncell else 1.0)
            self._log_legend()
            for other in self._names:
                self._maps.log_scale(self._rec, f"maps/{other}/variance", *self._var_range)
        name = self._names[j]
        self._rec.log(f"maps/{name}/mean", self._maps.image(mean, *self._mean_range))
        self._rec.log(f"maps/{name}/variance", self._maps.image(var, *self._var_range))

    def on_fused_map(
        self, *, t: float, robot: int, mean: np.ndarray, variance: np.ndarray
    ) -> None:
        """Log a robot's fused map (map fusion, beyond the paper) at ``maps/fused/<name>``,
        its variance at ``maps/fused/<name>/variance``, on the colour ranges of the own maps."""
        self._time(t)
        name = self._names[self._robot(robot)]
        ncell = self._maps.cells
        mean = check_array("mean", mean, (ncell,))
        var = check_array("variance", variance, (ncell,))
        if self._var_range is None:
            self._var_range = (0.0, float(np.nanmax(var)) if ncell else 1.0)
        self._rec.log(f"maps/fused/{name}", self._maps.image(mean, *self._mean_range))
        self._rec.log(f"maps/fused/{name}/variance", self._maps.image(var, *self._var_range))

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
        """Log the round's links, rounds and union of the meeting, and the robustness flag.

        The ``comm_round`` timeline value is ``COMM_ROUND_STRIDE * meeting + round`` (moved on
        if an earlier meeting ran past it), so every meeting's rounds start at a round number.
        """
        self._check()
        m = int(meeting)
        self._time(t, comm_round=self._log.comm_round_index(m, int(round)))
        self._links_shown, self._links_time = True, float(t)
        self._log.comm_round(meeting=m, round=int(round), positions=positions,
                             probabilities=probabilities, realised=realised, union=union,
                             robust=robust)

    def on_consensus(
        self,
        *,
        t: float,
        meeting: int,
        values: np.ndarray,
        rule: str,
        converged: bool,
        probability: float | None = None,
    ) -> None:
        """Send every robot's (s_k, l_k) history on the ``consensus_round`` timeline, and the
        meeting's fits and agreed values, P_r and rounds at its ``sim_time``."""
        self._time(t)
        self._rec.log("world/plans", rr.Clear(recursive=True))  # the area's plans are done
        self._log.consensus(t=float(t), meeting=int(meeting), values=values, rule=rule,
                            converged=converged, probability=probability)
        self._log_summary()

    def on_consensus_exchanges(self, *, t: float, meeting: int, rule: str, F: int,
                               received: np.ndarray, kept: np.ndarray) -> None:
        """Draw what every robot received and trimmed in each iteration of the meeting's
        consensus (``consensus/<m>/chart``) and report it (``consensus/<m>/wmsr``); needs the
        meeting's :meth:`on_consensus` first (the values it starts each iteration from)."""
        self._time(t)
        self._log.exchange(meeting=int(meeting), rule=rule, F=F, received=received, kept=kept)

    def on_meeting_outcome(self, *, t: float, meeting: int,
                           outcome: Mapping[str, object]) -> None:
        """A meeting's record (the fields of :class:`~rmipp.sim.mission.results.MeetingOutcome`):
        the sb^r figures go to ``meetings/...``, all of it to the Summary and the bars."""
        self._time(t)
        self._log.outcome(t=float(t), meeting=int(meeting), outcome=outcome)
        self._log_summary()

    def _scalars(self, metrics: Mapping[str, float | None], robot: int | None) -> None:
        """Log numbers as points (usually one per run); None means not applicable: not plotted."""
        for key, value in metrics.items():
            number = as_number(key, value)
            part = rr.escape_entity_path_part(str(key))
            if robot is None:
                entity = f"metrics/{part}"
                self._team[str(key)] = number
                self._style(entity, "team", TEAM, points=True)
            else:
                self._metric_keys.add(part)
                entity = f"metrics/{part}/{self._names[robot]}"
                per = self._per_robot.setdefault(str(key), {})
                per[robot] = number
                self._style(entity, self._display[robot], self._colours[robot], points=True)
            if number is not None:
                self._rec.log(entity, rr.Scalars(number))
        if robot is not None:
            log_final_errors(self._rec, "metrics/final", per_robot=self._per_robot,
                             display=self._display, colours=self._colours,
                             attacked=self._attacked)
        self._log_summary()

    def _log_summary(self) -> None:
        """Markdown tables of everything reported so far, at the current time."""
        mlog = self._log
        text = summary_markdown(t_end=self._t_end, labels=self._labels, per_robot=self._per_robot,
                                team=self._team, meetings=mlog.info, planned=self._planned,
                                truth=self._truth, learned=mlog.learned, outcomes=mlog.outcomes)
        self._rec.log("metrics/summary", rr.TextDocument(text, media_type="text/markdown"))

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
        lvl = LEVEL_ALIASES.get(str(level).upper(), str(level).upper())
        if lvl not in LEVELS:
            raise ValueError(f"level={level!r}; expected one of {sorted(LEVELS)}")
        self._time(t)
        self._rec.log("log", rr.TextLog(str(text), level=lvl))

    # ---------------------------------------------------------------------------- lifecycle
    def default_blueprint(self) -> rrb.Blueprint:
        """The layout for what was recorded so far (:func:`.blueprint.default_blueprint`)."""
        return default_blueprint(self.layout())

    def layout(self) -> Layout:
        """What the default layout needs to know about what was recorded so far (for a
        blueprint with another tab open: ``dataclasses.replace(layout, active_tab=...)``)."""
        if not self._setup:
            return Layout(active_tab=self._active_tab)
        mlog = self._log
        return Layout(
            names=list(self._names), display=list(self._display), world=self._world,
            t_end=max(self._t_end, mlog.series_end),
            consensus_meetings=sorted(mlog.consensus_next),
            metric_keys=sorted(self._metric_keys),
            comm_base=dict(mlog.comm_base),
            comm_rounds={m: int(info.get("rounds", 1)) for m, info in mlog.info.items()},
            active_tab=self._active_tab,
            exchange_meetings=sorted(mlog.exchanges),
            outcome_meetings=sorted(mlog.outcomes),
        )

    def close(self) -> None:
        """Flush buffered poses, write the blueprint, close the file and move it to ``path``."""
        if self._closed:
            return
        try:
            if self._poses is not None:
                self._poses.flush(final=True)
            mlog = self._log
            end = self._t_end if mlog is None else max(self._t_end, mlog.series_end)
            if self._truth is not None and self._t_end > 0:  # the reference spans the mission
                log_truth(self._rec, end, self._truth)
            if mlog is not None and mlog.learned is not None and self._t_end > mlog.series_end:
                log_hold(self._rec, self._t_end, self._names, mlog.learned)
            if self._blueprint is True:
                self._rec.send_blueprint(self.default_blueprint())
            elif self._blueprint is not False:
                self._rec.send_blueprint(self._blueprint)
            self._rec.flush()
            self._rec.disconnect()
            self._closed = True
            os.chmod(self.temporary_path, FILE_MODE)  # mkstemp made it private (0600)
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
