"""Robot poses in a recording: buffered samples sent as columns, and the driven-path trails.

Poses arrive at several Hz; :class:`PoseTrack` buffers them and sends them with
``send_columns`` every ``flush_every`` samples and on the final flush: per robot the true pose
(a box and a heading arrow), the estimated pose, the distance between them
(``metrics/pose_error/<name>``) and every ``trail_stride``-th sample a driven-path row of at
most about ``trail_points`` points (older points decimated).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import rerun as rr

from rmipp.sim.mission.recording.style import RED, Z_TRAIL, yaw_quaternions

__all__ = ["PoseTrack"]


class PoseTrack:
    """Pose buffer and trail history of a team, writing to ``rec``.

    Parameters
    ----------
    rec : the recording stream.
    names, labels : entity-path names and box labels of the robots.
    attacked : per robot; an attacked robot gets a red ring (``<robot>/attacked``) under it.
    size : (length, width, height) of a robot's box, metres.
    flush_every, trail_stride, trail_points : see :class:`RerunRecorder`.
    style : ``style(entity, robot)`` names and colours a robot's series once.
    """

    def __init__(
        self,
        rec: rr.RecordingStream,
        names: list[str],
        labels: list[str],
        size: np.ndarray,
        *,
        attacked: list[bool] | None = None,
        flush_every: int,
        trail_stride: int,
        trail_points: int,
        style: Callable[[str, int], None],
    ) -> None:
        n = len(names)
        self._rec, self._names, self._labels, self._size = rec, names, labels, size
        self._flush_every, self._stride = flush_every, trail_stride
        self._trail_points = trail_points
        self._style_series = style
        self._attacked = list(attacked) if attacked is not None else [False] * n
        self._buf_t: list[float] = []
        self._buf_true: list[np.ndarray] = []
        self._buf_est: list[np.ndarray] = []
        self._hist, self._times = np.empty((1024, n, 2)), np.empty(1024)
        self._trail_last = -1
        self.samples = 0  # samples received (sent or buffered)
        self._flushed = 0

    def style_robots(self, colours: np.ndarray) -> None:
        """Static colours and radii of every robot's box, estimate, trail and attack ring.

        Colours and radii only: the half sizes and the label travel with every pose, so no box
        is drawn at the origin on a timeline without poses.
        """
        rec = self._rec
        for j, name in enumerate(self._names):
            col = colours[j]
            pale = (0.5 * col + 127.5).astype(np.uint8)
            rec.log(f"world/robots/{name}", rr.Boxes3D.from_fields(
                colors=[col], fill_mode="solid"), rr.Arrows3D.from_fields(colors=[col], radii=0.03),
                static=True)
            rec.log(f"world/robots/{name}/estimate", rr.Points3D.from_fields(
                colors=[pale], radii=0.08), rr.Arrows3D.from_fields(colors=[pale], radii=0.02),
                static=True)
            faded = (0.55 * col + 0.45 * 255).astype(np.uint8)  # opaque: lines do not blend
            rec.log(f"world/trails/{name}", rr.LineStrips3D.from_fields(
                colors=[faded], radii=0.035), static=True)
            if self._attacked[j]:  # a red ring around the robot, travelling with its pose
                rec.log(f"world/robots/{name}/attacked", rr.Points3D.from_fields(
                    colors=[RED], radii=0.42), static=True)

    def add(self, t: float, true: np.ndarray, est: np.ndarray) -> None:
        """Buffer one (n, 3) true and estimated pose sample at ``t``; flush when full."""
        if self.samples == len(self._hist):
            self._hist = np.concatenate([self._hist, np.empty_like(self._hist)])
            self._times = np.concatenate([self._times, np.empty_like(self._times)])
        self._hist[self.samples] = true[:, :2]
        self._times[self.samples] = t
        self._buf_t.append(t)
        self._buf_true.append(true)
        self._buf_est.append(est)
        self.samples += 1
        if len(self._buf_t) >= self._flush_every:
            self.flush(final=False)

    def flush(self, *, final: bool) -> None:
        """Send buffered poses and the driven-path rows that fall in them (and the last one)."""
        rec, (length, _, height) = self._rec, self._size
        m, base = len(self._buf_t), self._flushed
        rows = [i for i in range(base, base + m) if i % self._stride == 0]
        last = self.samples - 1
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
                                    quaternions=yaw_quaternions(yaw),
                                    half_sizes=np.tile(self._size / 2, (m, 1)),
                                    labels=[self._labels[j]] * m),
                *rr.Arrows3D.columns(origins=np.column_stack([x, y, za]), vectors=head)])
            if self._attacked[j]:
                rec.send_columns(f"world/robots/{name}/attacked", indexes=index,
                                 columns=rr.Points3D.columns(
                                     positions=np.column_stack([x, y, np.full(m, 0.004)])))
            ex, ey, eyaw = est[:, j, 0], est[:, j, 1], est[:, j, 2]
            ehead = 0.8 * length * np.column_stack([np.cos(eyaw), np.sin(eyaw), np.zeros(m)])
            epos = np.column_stack([ex, ey, za])
            rec.send_columns(f"world/robots/{name}/estimate", indexes=index, columns=[
                *rr.Points3D.columns(positions=epos),
                *rr.Arrows3D.columns(origins=epos, vectors=ehead)])
            entity = f"metrics/pose_error/{name}"
            self._style_series(entity, j)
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
        return np.column_stack([xy, np.full(len(idx), Z_TRAIL)])
