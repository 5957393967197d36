"""A robot's marks in the world: its plan of an area and its readings.

* ``world/plans/<name>``: the plan start -> q -> goal (thin, translucent) and ``/q`` the MI
  location with its gain on hover (Krause et al. 2008; paper III-D), cleared when the area's
  meeting ends;
* ``world/measurements/<name>``: the readings as points coloured by value, each at the time it
  was taken; an attacked robot's sit on larger red discs (``/attacked``), a red ring seen from
  above that leaves the value colour visible.
"""

from __future__ import annotations

import numpy as np
import rerun as rr

from rmipp.sim.mission.recording.style import RED, Z_MEAS, Z_PLAN, check_array, colour_map

__all__ = ["log_plan", "log_readings"]


def log_plan(rec: rr.RecordingStream, *, name: str, display: str, colour: np.ndarray,
             area: int, path: np.ndarray, q: np.ndarray, gain: float) -> None:
    """The plan of one robot for ``area`` at the current time."""
    path = check_array("path", path, (None, 2))
    q = check_array("q", q, (2,))
    faint = (0.7 * colour + 0.3 * 255).astype(np.uint8)  # thinner and lighter than the trail
    rec.log(f"world/plans/{name}", rr.LineStrips3D(
        [np.column_stack([path, np.full(len(path), Z_PLAN)])], colors=[faint], radii=0.02,
        labels=[f"{display} area {int(area)}"], show_labels=False))
    rec.log(f"world/plans/{name}/q", rr.Points3D(
        [[q[0], q[1], Z_PLAN]], colors=[faint], radii=0.12,
        labels=[f"{display} q, gain {gain:.3g}"], show_labels=False))


def log_readings(rec: rr.RecordingStream, *, name: str, positions: np.ndarray,
                 values: np.ndarray, attacked: bool, times: np.ndarray | None,
                 value_range: tuple[float, float]) -> float | None:
    """Readings at the current time, or each at its ``times`` (one column batch, so that they
    appear as they were collected); returns the latest reading time (None without times)."""
    pos = check_array("positions", positions, (None, 2))
    k = len(pos)
    vals = check_array("values", values, (k,))
    if times is not None:
        times = check_array("times", times, (k,))
        if not np.isfinite(times).all():
            raise ValueError(f"times {times!r} are not all finite; expected (k,) seconds")
    if not k:
        return None
    layers = [(f"world/measurements/{name}", Z_MEAS, colour_map(vals, *value_range), 0.07)]
    if attacked:
        layers.append((f"world/measurements/{name}/attacked", Z_MEAS - 0.02,
                       np.tile(RED, (k, 1)), 0.12))
    for entity, z, colours, radius in layers:
        xyz = np.column_stack([pos, np.full(k, z)])
        if times is None:
            rec.log(entity, rr.Points3D(xyz, colors=colours, radii=radius))
        else:
            rec.send_columns(entity, indexes=[rr.TimeColumn("sim_time", duration=times)],
                             columns=rr.Points3D.columns(positions=xyz, colors=colours,
                                                         radii=np.full(k, radius)))
    return None if times is None else float(times.max())
