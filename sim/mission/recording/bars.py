"""Grouped horizontal bar charts drawn in 2D: every robot's final errors, every meeting's P_r
and rounds.

A chart is a grid of panels; a panel has a title and one horizontal bar per item, the item's
name on the left and its value at the end of the bar, so that names and values are text a
reader can read (not an index axis, not a legend over the bars). Bars of a panel share its
scale (its largest value, or a fixed maximum such as 1 for a probability); an item can be
framed in red (an attacked robot). Drawn as thick line strips and labelled points:

* ``metrics/final``: one panel per metric (err(s_k), err(l_k), err(y), RMSE first: paper
  Section IV, Table I), one bar per robot in the robot's colour, the attacker framed;
* ``meetings/chart``: per meeting, P_r planned at the chosen subarea sb*, realised at the
  robots' positions and planned at the random subarea sb^r (paper Table II), and the
  communication rounds expected and used there.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import rerun as rr

from rmipp.sim.mission.recording.style import LABEL, RED
from rmipp.sim.mission.recording.summary import MAIN, display_name

__all__ = ["Bar", "Panel", "chart_keys", "log_bars", "log_final_errors", "log_meeting_bars"]

#: Bar length at full scale, bar thickness, gap between bars, title height, column width.
_WIDTH, _BAR, _GAP, _TITLE, _COLUMN = 220.0, 14.0, 6.0, 34.0, 420.0
#: The viewer draws a label just below its point: the anchors sit this much higher.
_LIFT = 0.5 * _BAR
PLANNED = np.array([120, 120, 120], dtype=np.uint8)
REALISED = np.array([30, 110, 220], dtype=np.uint8)
RANDOM = np.array([200, 90, 20], dtype=np.uint8)


@dataclass(frozen=True)
class Bar:
    """One bar: the item's name, its value (None or NaN: ``n/a``), colour, red frame."""

    name: str
    value: float | None
    colour: Sequence[int]
    framed: bool = False


@dataclass(frozen=True)
class Panel:
    """A titled group of bars on one scale (``top``: the full-length value; default the
    largest value of the panel)."""

    title: str
    bars: list[Bar]
    top: float | None = None


def _finite(v: float | None) -> bool:
    return v is not None and bool(np.isfinite(float(v)))


def log_bars(rec: rr.RecordingStream, entity: str, panels: list[Panel], *,
             columns: int = 2) -> None:
    """Log the chart of ``panels`` at the current time (``<entity>/bars``, ``/frames``,
    ``/labels``)."""
    height = max((len(p.bars) for p in panels), default=0) * (_BAR + _GAP) + _TITLE + 24.0
    strips, colours, names, frames = [], [], [], []
    at, texts, text_colours = [], [], []
    for k, panel in enumerate(panels):
        x0, y0 = (k % columns) * _COLUMN, (k // columns) * height
        values = [abs(float(b.value)) for b in panel.bars if _finite(b.value)]
        top = panel.top or (max(values) if values and max(values) > 0 else 1.0)
        at.append([x0 + 0.5 * _WIDTH, y0])
        texts.append(panel.title)
        text_colours.append(LABEL)
        for j, bar in enumerate(panel.bars):
            y = y0 + _TITLE + j * (_BAR + _GAP) + 0.5 * _BAR
            ok = _finite(bar.value)
            length = max(_WIDTH * min(abs(float(bar.value)) / top, 1.0), 1.0) if ok else 1.0
            strips.append([[x0, y], [x0 + length, y]])
            colours.append(bar.colour)
            names.append(bar.name)
            if bar.framed:
                frames.append([[x0 - 3.0, y - 0.5 * _BAR - 3.0], [length + 6.0, _BAR + 6.0]])
            at += [[x0 - 70.0, y - _LIFT], [x0 + length + 28.0, y - _LIFT]]
            texts += [bar.name, f"{float(bar.value):.3g}" if ok else "n/a"]
            text_colours += [RED if bar.framed else LABEL, LABEL]
    if not strips:
        return
    rec.log(f"{entity}/bars", rr.LineStrips2D(strips, colors=colours, radii=0.5 * _BAR,
                                              labels=names, show_labels=False, draw_order=1.0))
    if frames:
        arr = np.array(frames, dtype=float)
        rec.log(f"{entity}/frames", rr.Boxes2D(mins=arr[:, 0], sizes=arr[:, 1], colors=[RED],
                                               radii=1.5, draw_order=2.0))
    else:
        rec.log(f"{entity}/frames", rr.Clear(recursive=False))
    rec.log(f"{entity}/labels", rr.Points2D(at, radii=0.1, colors=text_colours, labels=texts,
                                            show_labels=True, draw_order=3.0))


def chart_keys(keys: list[str]) -> list[str]:
    """The metrics the final-error chart shows: the main errors present, else six keys."""
    main = [k for k in MAIN if k in keys]
    return main or keys[:6]


def log_final_errors(rec: rr.RecordingStream, entity: str, *,
                     per_robot: Mapping[str, Mapping[int, float | None]], display: list[str],
                     colours: np.ndarray, attacked: list[bool]) -> None:
    """Every robot's final errors, one panel per metric (see the module docstring)."""
    names = [f"{d} (attacked)" if a else d for d, a in zip(display, attacked, strict=True)]
    panels = [Panel(f"{display_name(key)} (final, per robot)",
                    [Bar(names[j], per_robot[key].get(j), colours[j], attacked[j])
                     for j in range(len(display))])
              for key in chart_keys(list(per_robot))]
    log_bars(rec, entity, panels, columns=1)


def log_meeting_bars(rec: rr.RecordingStream, entity: str,
                     outcomes: Mapping[int, Mapping[str, object]]) -> None:
    """Every meeting's P_r and rounds at sb* and sb^r, two panels a meeting, from the
    meetings' records (:class:`~rmipp.sim.mission.results.MeetingOutcome` fields)."""
    panels = []
    for m in sorted(outcomes):
        o = outcomes[m]
        where = "at the goals" if o.get("subarea") is None else f"sb* = {o.get('subarea')}"
        rand = o.get("random_subarea")

        def num(key: str, o: Mapping[str, object] = o) -> float | None:
            v = o.get(key)
            return None if v is None else float(v)  # type: ignore[arg-type]

        panels += [
            Panel(f"meeting {m} ({where}): P_r", [
                Bar("planned at sb*", num("planned_probability"), PLANNED),
                Bar("realised", num("probability"), REALISED),
                Bar(f"planned at sb^r = {rand}" if rand is not None else "sb^r: none",
                    num("random_probability"), RANDOM)], top=1.0),
            Panel(f"meeting {m}: communication rounds", [
                Bar("expected at sb*", num("planned_rounds"), PLANNED),
                Bar("used", num("rounds"), REALISED),
                Bar("expected at sb^r", num("random_rounds"), RANDOM),
                Bar("taken at sb^r", num("random_rounds_realised"), RANDOM)]),
        ]
    log_bars(rec, entity, panels)
