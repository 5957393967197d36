"""Consensus and meetings on the ``sim_time`` timeline: what every meeting did to (s_k, l_k).

At each meeting the robots fit their hyperparameters to their own readings, then run W-MSR (or
linear) consensus on them (paper Sec. IV, Algorithm 1 lines 11-12). The per-iteration history
goes on the ``consensus_round`` timeline (``consensus/<m>/...``) and into the W-MSR charts
(:mod:`.wmsr`); here every meeting also leaves, on ``sim_time``:

* ``consensus/s_k/<name>`` and ``consensus/l_k/<name>``: the robot's own fit at the meeting's
  time ``t`` and the value consensus gave it at ``t + width`` (``width``: a sliver of the time
  since the previous meeting, :func:`step_width`; a meeting takes no simulated time, the gap
  only keeps the two values apart). The series are drawn as steps (``StepAfter``): a robot
  holds a value until the next one, as it does in the mission, so each meeting reads as a jump
  from the agreed value of the last meeting to the new fit, a short plateau, and a jump to the
  new agreed value. The recorder adds the last value at the end of the mission
  (:func:`log_hold`), so a series ends at what the robot learned;
* ``consensus/s_k/truth`` and ``consensus/l_k/truth``: the true s_k and l_k of the field, at
  the start, at every meeting and at the end of the mission (a reference line);
* ``meetings/P_r/planned``, ``meetings/P_r/realised`` and ``meetings/P_r/random``: the planned
  probability that the graph is (F+1, F+1)-robust at the chosen subarea sb* (eq. 9), its value
  at the robots' actual positions (eq. 6), and the planned value at the random subarea sb^r;
  ``meetings/rounds/...``: the communication rounds the retry protocol used (#_t of paper
  Table II) and its counterfactual at sb^r, with the expected rounds at both. Each series has
  its own marker shape and size, so equal values stay visible.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import rerun as rr

__all__ = [
    "MEETING_SERIES",
    "QUANTITIES",
    "log_hold",
    "log_meeting",
    "log_outcome",
    "log_truth",
    "step_width",
    "style_series",
]

#: Entity-path part and display name of the two consensus quantities.
QUANTITIES = (("s_k", "s_k"), ("l_k", "l_k"))
TRUTH_COLOUR = np.array([20, 20, 20], dtype=np.uint8)
#: Share of the time since the previous meeting between a meeting's fit and agreed value.
STEP_SHARE = 0.03

#: Meeting series: entity, legend name, colour, marker, size; and the outcome key they show.
MEETING_SERIES = (
    ("meetings/P_r/planned", "P_r planned at sb*", (120, 120, 120), "circle", 9.0,
     "planned_probability"),
    ("meetings/P_r/realised", "P_r realised at the robots", (30, 110, 220), "diamond", 5.0,
     "probability"),
    ("meetings/P_r/random", "P_r planned at random sb^r", (200, 90, 20), "square", 5.0,
     "random_probability"),
    ("meetings/rounds/realised", "rounds used (#_t)", (30, 110, 220), "diamond", 7.0,
     "rounds"),
    ("meetings/rounds/planned", "rounds expected at sb*", (120, 120, 120), "circle", 10.0,
     "planned_rounds"),
    ("meetings/rounds/random", "rounds at sb^r (counterfactual)", (200, 90, 20), "square", 5.0,
     "random_rounds_realised"),
    ("meetings/rounds/random_planned", "rounds expected at sb^r", (235, 160, 90), "cross",
     6.0, "random_rounds"),
)


def style_series(rec: rr.RecordingStream, names: list[str], display: list[str],
                 colours: np.ndarray, attacked: list[bool], truth: bool) -> None:
    """Name and colour the consensus and meeting series once (static); an attacked robot's
    legend entry says so and its line is wider."""
    step = rr.components.InterpolationMode.StepAfter
    for part, label in QUANTITIES:
        for name, shown, colour, bad in zip(names, display, colours, attacked, strict=True):
            rec.log(f"consensus/{part}/{name}", rr.SeriesLines(
                names=[f"{shown} (attacked)" if bad else shown], colors=[colour],
                widths=[3.5 if bad else 2.0], interpolation_mode=step), static=True)
        if truth:
            rec.log(f"consensus/{part}/truth", rr.SeriesLines(
                names=[f"true {label}"], colors=[TRUTH_COLOUR], widths=[1.5]), static=True)
    for entity, label, colour, marker, size, _ in MEETING_SERIES:
        rec.log(entity, rr.SeriesPoints(names=[label], colors=[colour], marker_sizes=[size],
                                        markers=[marker]), static=True)


def step_width(t: float, previous: float) -> float:
    """Gap between a meeting's fit (at ``t``) and its agreed value: :data:`STEP_SHARE` of the
    time since the ``previous`` meeting (or the start), at least a millisecond."""
    return max(STEP_SHARE * (float(t) - float(previous)), 1e-3)


def log_truth(rec: rr.RecordingStream, t: float, truth: tuple[float, float]) -> None:
    """The true (s_k, l_k) at ``t`` on ``consensus/<q>/truth``."""
    for (part, _), value in zip(QUANTITIES, truth, strict=True):
        rec.send_columns(f"consensus/{part}/truth",
                         indexes=[rr.TimeColumn("sim_time", duration=[float(t)])],
                         columns=rr.Scalars.columns(scalars=[float(value)]))


def log_meeting(
    rec: rr.RecordingStream,
    *,
    t: float,
    width: float,
    names: list[str],
    values: np.ndarray,
    planned: float | None,
    realised: float | None,
    rounds: int | None,
) -> None:
    """Every robot's fit at ``t`` and agreed value at ``t + width``; P_r planned and realised
    and the rounds used, at ``t``.

    ``values`` is the (iterations + 1, n, 2) consensus history of the meeting.
    """
    index = [rr.TimeColumn("sim_time", duration=[float(t), float(t) + float(width)])]
    for j, name in enumerate(names):
        for k, (part, _) in enumerate(QUANTITIES):
            before, after = float(values[0, j, k]), float(values[-1, j, k])
            rec.send_columns(f"consensus/{part}/{name}", indexes=index,
                             columns=rr.Scalars.columns(scalars=[before, after]))
    _points(rec, t, {"meetings/P_r/planned": planned, "meetings/P_r/realised": realised,
                     "meetings/rounds/realised": rounds})


def log_hold(rec: rr.RecordingStream, t: float, names: list[str], learned: np.ndarray) -> None:
    """Every robot's (s_k, l_k) ``learned`` (n, 2) once more at ``t`` (the end of the mission):
    the step series then run to the end and finish at what each robot learned."""
    at = [rr.TimeColumn("sim_time", duration=[float(t)])]
    for j, name in enumerate(names):
        for k, (part, _) in enumerate(QUANTITIES):
            rec.send_columns(f"consensus/{part}/{name}", indexes=at,
                             columns=rr.Scalars.columns(scalars=[float(learned[j, k])]))


def log_outcome(rec: rr.RecordingStream, t: float, outcome: Mapping[str, object]) -> None:
    """The sb* and sb^r figures of a meeting's record that :func:`log_meeting` did not show
    (expected rounds at sb*, P_r and rounds at the random subarea sb^r), at ``t``."""
    _points(rec, t, {
        "meetings/P_r/random": outcome.get("random_probability"),
        "meetings/rounds/planned": outcome.get("planned_rounds"),
        "meetings/rounds/random": outcome.get("random_rounds_realised"),
        "meetings/rounds/random_planned": outcome.get("random_rounds"),
    })


def _points(rec: rr.RecordingStream, t: float, values: Mapping[str, object]) -> None:
    at = [rr.TimeColumn("sim_time", duration=[float(t)])]
    for entity, value in values.items():
        if value is None:
            continue
        number = float(value)  # type: ignore[arg-type]
        if np.isfinite(number):
            rec.send_columns(entity, indexes=at, columns=rr.Scalars.columns(scalars=[number]))
