"""Inside a meeting's consensus: the values every robot received and the ones W-MSR trimmed.

W-MSR (LeBlanc et al. 2013; paper Sec. II-C): in every iteration each robot drops up to ``F``
received values above its own and up to ``F`` below, and averages the rest with its own. For
every meeting the recorder logs, at the meeting's ``sim_time`` (so every meeting stays visible
at the end of the mission, each in its own entity):

* ``consensus/<m>/chart``: a chart drawn in 2D, one panel per quantity (s_k above, l_k below):
  every robot's value per iteration as a line in its colour (an attacked robot's over a red
  band), a red cross on every value that some robot received and trimmed (how many robots
  trimmed it in the cross's label, on hover), and the true value as a grey line;
* ``consensus/<m>/wmsr``: a Markdown report: per sender, how many of the values it sent were
  trimmed, and the first iteration as tables (receiver x sender, trimmed values struck out).

The data are the :class:`rmipp.resilience.consensus.Exchanges` of the run, as full-team arrays
(``received[it, j, i, k]``: what robot i used from robot j, NaN where none).
"""

from __future__ import annotations

import numpy as np
import rerun as rr

from rmipp.sim.mission.recording.consensus import QUANTITIES
from rmipp.sim.mission.recording.style import LABEL, RED

__all__ = ["CHART_SIZE", "log_wmsr_chart", "wmsr_markdown"]

#: Width and height of one chart panel (view units), and the gap between the two panels.
CHART_SIZE, _GAP = (400.0, 150.0), 60.0
_FRAME = np.array([150, 150, 150], dtype=np.uint8)
_TRUTH = np.array([90, 90, 90], dtype=np.uint8)


def _fmt(v: float) -> str:
    return f"{v:.3g}" if np.isfinite(v) else "·"


def _who(display: list[str], attacked: list[bool], j: int) -> str:
    return f"{display[j]} (attacked)" if attacked[j] else display[j]


def wmsr_markdown(*, meeting: int, rule: str, F: int, display: list[str], attacked: list[bool],
                  values: np.ndarray, received: np.ndarray, kept: np.ndarray) -> str:
    """The report of one meeting's consensus (see the module docstring).

    ``values`` (iterations + 1, n, 2) is the history; ``received`` and ``kept``
    (iterations, n, n, 2) the exchanges.
    """
    n, rounds = len(display), len(received)
    heard = np.isfinite(received)
    trimmed = heard & ~kept
    bad = [display[j] for j in range(n) if attacked[j]]
    lines = [f"## Meeting {meeting}: {rule}, {rounds} iteration(s), F = {F}",
             ("Attacked: " + ", ".join(bad) + " (its readings carry false data)." if bad
              else "No robot is attacked.")]
    if rule == "linear":
        lines.append("Linear consensus (the non-resilient baseline) averages every value it "
                     "receives: nothing is trimmed.")
    else:
        lines.append(f"Each robot drops up to {F} received value(s) above its own and {F} "
                     "below, per quantity, and averages the rest with its own.")
    if rounds == 0:
        return "\n\n".join([*lines, "No iteration ran."])
    head = "| sender | " + " | ".join(f"{label}: trimmed / received" for _, label in QUANTITIES)
    rows = [head + " |", "|---" * (1 + len(QUANTITIES)) + "|"]
    for j in range(n):
        got = heard[:, j].sum(axis=(0, 1))
        cut = trimmed[:, j].sum(axis=(0, 1))
        name = f"**{_who(display, attacked, j)}**" if attacked[j] else display[j]
        rows.append(f"| {name} | " + " | ".join(f"{int(c)} / {int(g)}" for c, g in
                                                  zip(cut, got, strict=True)) + " |")
    lines += ["### Values trimmed, per sender (all iterations and receivers)", "\n".join(rows)]
    for k, (_, label) in enumerate(QUANTITIES):
        lines += [f"### Iteration 1, {label}: what each robot received (~~struck~~: trimmed)",
                  _iteration_table(0, k, display, attacked, values, received, trimmed)]
    return "\n\n".join(lines)


def _iteration_table(it: int, k: int, display: list[str], attacked: list[bool],
                     values: np.ndarray, received: np.ndarray, trimmed: np.ndarray) -> str:
    n = len(display)
    head = ["receiver", "own", *[_who(display, attacked, j) for j in range(n)], "new"]
    rows = ["| " + " | ".join(head) + " |", "|---" * len(head) + "|"]
    for i in range(n):
        cells = [_who(display, attacked, i), _fmt(values[it, i, k])]
        for j in range(n):
            v = received[it, j, i, k]
            cells.append(f"~~{_fmt(v)}~~" if trimmed[it, j, i, k] else _fmt(v))
        cells.append(_fmt(values[it + 1, i, k]))
        rows.append("| " + " | ".join(cells) + " |")
    return "\n".join(rows)


def log_wmsr_chart(rec: rr.RecordingStream, entity: str, *, values: np.ndarray,
                   received: np.ndarray, kept: np.ndarray, display: list[str],
                   colours: np.ndarray, attacked: list[bool],
                   truth: tuple[float, float] | None) -> None:
    """The chart of one meeting's consensus at the current time (see the module docstring)."""
    w, h = CHART_SIZE
    iterations = len(values) - 1
    x = w * np.arange(iterations + 1) / max(iterations, 1)
    trimmed = np.isfinite(received) & ~kept
    for k, (part, label) in enumerate(QUANTITIES):
        top = k * (h + _GAP)
        seen = [values[..., k].ravel(), received[..., k][np.isfinite(received[..., k])]]
        if truth is not None:
            seen.append(np.array([truth[k]]))
        lo, hi = float(np.min(np.concatenate(seen))), float(np.max(np.concatenate(seen)))
        pad = 0.08 * (hi - lo) if hi > lo else 0.5 * max(abs(hi), 1.0)
        lo, hi = lo - pad, hi + pad

        def y(v: np.ndarray, top: float = top, lo: float = lo, hi: float = hi) -> np.ndarray:
            return top + h * (hi - np.asarray(v, dtype=float)) / (hi - lo)

        base = f"{entity}/{part}"
        frame = np.array([[0, top], [w, top], [w, top + h], [0, top + h], [0, top]], float)
        ticks = np.linspace(lo + pad, hi - pad, 3)
        rec.log(f"{base}/axes", rr.LineStrips2D([frame], colors=[_FRAME], radii=0.6),
                rr.Points2D(
                    [*[[w + 24.0, float(y(v))] for v in ticks], [0.0, top + h + 12.0],
                     [w, top + h + 12.0], [0.5 * w, top - 14.0]],
                    radii=0.5, colors=[LABEL], show_labels=True,
                    labels=[*[f"{v:.3g}" for v in ticks], "iteration 0", f"{iterations}",
                            f"{label} per W-MSR iteration; red crosses: values trimmed"]))
        if truth is not None:
            ty = float(y(truth[k]))
            rec.log(f"{base}/truth", rr.LineStrips2D([[[0, ty], [w, ty]]], colors=[_TRUTH],
                                                    radii=0.5),
                    rr.Points2D([[0.75 * w, ty - 7.0]], radii=0.1, colors=[_TRUTH],
                                labels=[f"true {label}"], show_labels=True))
        strips = [np.column_stack([x, y(values[:, j, k])]) for j in range(len(display))]
        bands = [s for s, bad in zip(strips, attacked, strict=True) if bad]
        if bands:
            rec.log(f"{base}/attacked", rr.LineStrips2D(bands, colors=[RED], radii=3.0,
                                                       draw_order=1.0))
        rec.log(f"{base}/robots", rr.LineStrips2D(
            strips, colors=colours, radii=[2.0 if bad else 1.2 for bad in attacked],
            labels=[_who(display, attacked, j) for j in range(len(display))],
            show_labels=False, draw_order=2.0))
        rec.log(f"{base}/names", rr.Points2D(
            [[-8.0, float(y(values[0, j, k]))] for j in range(len(display))], radii=2.5,
            colors=colours, labels=[_who(display, attacked, j) for j in range(len(display))],
            show_labels=True, draw_order=3.0))
        _log_crosses(rec, f"{base}/trimmed", x, y, received[..., k], trimmed[..., k], display)


def _log_crosses(rec: rr.RecordingStream, entity: str, x: np.ndarray, y, received: np.ndarray,
                 trimmed: np.ndarray, display: list[str]) -> None:
    """A red cross at every distinct (iteration, sender, value) that some receiver trimmed."""
    marks: dict[tuple[int, int, float], int] = {}
    for it, j, i in zip(*np.nonzero(trimmed), strict=True):
        key = (int(it), int(j), float(received[it, j, i]))
        marks[key] = marks.get(key, 0) + 1
    if not marks:
        rec.log(entity, rr.Clear(recursive=False))
        return
    s = 4.0
    strips, labels = [], []
    for (it, j, v), count in sorted(marks.items()):
        cx, cy = float(x[it]), float(y(v))
        strips += [[[cx - s, cy - s], [cx + s, cy + s]], [[cx - s, cy + s], [cx + s, cy - s]]]
        text = f"iteration {it + 1}: {display[j]}'s {v:.3g} trimmed by {count} robot(s)"
        labels += [text, text]
    rec.log(entity, rr.LineStrips2D(strips, colors=[RED], radii=1.0, labels=labels,
                                    show_labels=False, draw_order=4.0))
