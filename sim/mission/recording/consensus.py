"""Consensus and meetings on the ``sim_time`` timeline: what every meeting did to (s_k, l_k).

At each meeting the robots run W-MSR (or linear) consensus on their hyperparameters (paper Sec. IV,
Algorithm 1 line 12). The per-iteration history goes on the ``consensus_round`` timeline
(``consensus/<m>/...``); here every meeting also leaves, at its own ``sim_time``:

* ``consensus/s_k/<name>`` and ``consensus/l_k/<name>``: two rows per meeting, the robot's
  estimate before consensus (its own fit) and after it, so that the plot shows each meeting as
  a vertical step from the spread of fits to the agreed value;
* ``consensus/s_k/truth`` and ``consensus/l_k/truth``: the true s_k and l_k of the field, at
  the start, at every meeting and at the end of the mission (a reference line);
* ``meetings/P_r/planned`` and ``meetings/P_r/realised``: the planned probability that the
  graph is (F+1, F+1)-robust at the chosen subarea (eq. 9) and its value at the robots' actual
  positions; ``meetings/rounds``: the communication rounds the retry protocol used (#_t of
  paper Table II).
"""

from __future__ import annotations

import numpy as np
import rerun as rr

__all__ = ["QUANTITIES", "log_meeting", "log_truth", "style_series"]

#: Entity-path part and display name of the two consensus quantities.
QUANTITIES = (("s_k", "s_k"), ("l_k", "l_k"))
TRUTH_COLOUR = np.array([20, 20, 20], dtype=np.uint8)
PLANNED_COLOUR = np.array([120, 120, 120], dtype=np.uint8)
REALISED_COLOUR = np.array([30, 110, 220], dtype=np.uint8)
ROUNDS_COLOUR = np.array([200, 90, 20], dtype=np.uint8)


def style_series(rec: rr.RecordingStream, names: list[str], display: list[str],
                 colours: np.ndarray, truth: bool) -> None:
    """Name and colour the consensus and meeting series once (static)."""
    for part, label in QUANTITIES:
        for name, shown, colour in zip(names, display, colours, strict=True):
            rec.log(f"consensus/{part}/{name}", rr.SeriesLines(names=[shown], colors=[colour],
                                                                widths=[2.0]), static=True)
        if truth:
            rec.log(f"consensus/{part}/truth", rr.SeriesLines(
                names=[f"true {label}"], colors=[TRUTH_COLOUR], widths=[3.0]), static=True)
    for entity, label, colour in (("meetings/P_r/planned", "planned P_r", PLANNED_COLOUR),
                                  ("meetings/P_r/realised", "realised P_r", REALISED_COLOUR),
                                  ("meetings/rounds", "comm rounds", ROUNDS_COLOUR)):
        rec.log(entity, rr.SeriesPoints(names=[label], colors=[colour], marker_sizes=[6.0],
                                        markers=["circle"]), static=True)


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
    names: list[str],
    values: np.ndarray,
    planned: float | None,
    realised: float | None,
    rounds: int | None,
) -> None:
    """Before/after values of every robot, P_r planned and realised, and rounds, at ``t``.

    ``values`` is the (iterations + 1, n, 2) consensus history of the meeting.
    """
    index = [rr.TimeColumn("sim_time", duration=[float(t), float(t)])]
    for j, name in enumerate(names):
        for k, (part, _) in enumerate(QUANTITIES):
            before, after = float(values[0, j, k]), float(values[-1, j, k])
            rec.send_columns(f"consensus/{part}/{name}", indexes=index,
                             columns=rr.Scalars.columns(scalars=[before, after]))
    at = [rr.TimeColumn("sim_time", duration=[float(t)])]
    for entity, value in (("meetings/P_r/planned", planned), ("meetings/P_r/realised", realised),
                          ("meetings/rounds", rounds)):
        if value is not None:
            rec.send_columns(entity, indexes=at, columns=rr.Scalars.columns(scalars=[value]))
