"""The communication entities of a recording: every meeting's links, rounds and union.

At every communication round of a meeting (paper Sec. IV: retried rounds until the union of the
realised graphs is (F+1, F+1)-robust) the recorder logs, at the meeting's ``sim_time``, in
entities of that meeting (so that every meeting stays visible at the end of the mission):

* ``comm/meetings/<m>/links``: every directed link u -> v with its probability P[u, v] at the
  robots' positions (the true radio, paper Assumption 1) as an arrow coloured and widened by P
  with a colour scale, and the probability written beside it. The robots stand on a fixed
  circle (robot i at the same place in every meeting and every recording, clockwise from the
  top); the two directions of a link run side by side, and each label sits a third of the way
  from the sender, so that no two labels share a place (not even where diagonals cross);
  (up to :data:`LABELLED` robots; with more, the table carries the numbers);
* ``comm/meetings/<m>/rounds``: the rounds side by side (the last :data:`MAX_PANELS`), realised
  links as arrows coloured by P, links that failed in that round as thin grey lines, then the
  union of the rounds and whether it is robust;
* ``comm/meetings/<m>/table``: the same as a Markdown matrix, P[u -> v] in row u, column v,
  with the rounds in which the link was realised;
* ``comm/links``: the link probabilities as half-links in the world (u -> v drawn from u to the
  midpoint, thick when realised), cleared when driving resumes, and ``comm/robust``,
  ``comm/edges/*``: the robustness flag and edge counts per round (timeline ``comm_round``).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import rerun as rr

from rmipp.sim.mission.recording.style import LABEL, RED, colour_map

__all__ = ["LABELLED", "MAX_PANELS", "MIN_PROBABILITY", "circle_layout", "link_table",
           "log_round", "style_comm"]

#: Teams up to this size get the probability written beside every arrow.
LABELLED = 5

#: Rounds shown side by side in ``comm/meetings/<m>/rounds`` (the latest ones) before the union.
MAX_PANELS = 5
#: Links less likely than this are not drawn (unless realised).
MIN_PROBABILITY = 0.01
_RADIUS, _SPACING, _NODE = 70.0, 220.0, 9.0  # view units: circle, panel spacing, node radius
_SIDE = 3.5  # the two directions of a link run this far apart
_FAILED = np.array([185, 185, 185], dtype=np.uint8)
_CMAP = "RdYlGn"


def style_comm(rec: rr.RecordingStream) -> None:
    """Name the per-round series (static): robustness flag and edge counts."""
    for entity, label in (("comm/robust", "robust"), ("comm/edges/realised", "realised"),
                          ("comm/edges/union", "union")):
        rec.log(entity, rr.SeriesPoints(names=[label], marker_sizes=[4.0]), static=True)


def circle_layout(n: int, radius: float = _RADIUS) -> np.ndarray:
    """(n, 2) positions on a circle, robot 0 at the top, then clockwise (y grows downwards)."""
    angle = -0.5 * np.pi + 2.0 * np.pi * np.arange(n) / max(n, 1)
    return radius * np.column_stack([np.cos(angle), np.sin(angle)])


def _segment(pos: np.ndarray, u: int, v: int) -> tuple[np.ndarray, np.ndarray]:
    """Start and end of the drawn u -> v: node rim to node rim, shifted to u's right-hand side."""
    d = pos[v] - pos[u]
    length = float(np.hypot(*d)) or 1.0
    unit = d / length
    side = np.array([-unit[1], unit[0]]) * _SIDE
    return pos[u] + unit * (_NODE + 1.0) + side, pos[v] - unit * (_NODE + 4.0) + side


def _nodes(rec: rr.RecordingStream, entity: str, pos: np.ndarray, labels: list[str],
           colours: np.ndarray) -> None:
    attacked = [j for j, label in enumerate(labels) if label.endswith("(attacked)")]
    rec.log(f"{entity}/robots", rr.Points2D(pos, radii=_NODE, colors=colours, labels=labels,
                                            show_labels=True, draw_order=10.0))
    if attacked:
        rec.log(f"{entity}/attacked", rr.Points2D(pos[attacked], radii=_NODE + 3.0,
                                                  colors=[RED], draw_order=9.0))


def _arrows(rec: rr.RecordingStream, entity: str, pos: np.ndarray, pairs: list[tuple[int, int]],
            prob: np.ndarray, *, labelled: bool) -> None:
    if not pairs:
        rec.log(entity, rr.Clear(recursive=True))
        return
    ends = [_segment(pos, u, v) for u, v in pairs]
    p = np.array([prob[u, v] for u, v in pairs])
    rec.log(entity, rr.Arrows2D(origins=[a for a, _ in ends], vectors=[b - a for a, b in ends],
                                colors=colour_map(p, 0.0, 1.0, _CMAP), radii=0.6 + 1.4 * p,
                                labels=[f"{u} -> {v}: P = {q:.2f}" for (u, v), q in
                                        zip(pairs, p, strict=True)],
                                show_labels=False, draw_order=5.0))
    if labelled:  # a third of the way from the sender, a little further out to its side
        at = [a + (b - a) / 3.0 + 2.2 * (np.array([-(b - a)[1], (b - a)[0]])
                                         / (np.hypot(*(b - a)) or 1.0)) * _SIDE
              for a, b in ends]
        rec.log(f"{entity}/p", rr.Points2D(at, radii=0.1, colors=[LABEL],
                                           labels=[f"{q:.2f}" for q in p], show_labels=True,
                                           draw_order=6.0))


def _caption(rec: rr.RecordingStream, entity: str, at: np.ndarray, text: str) -> None:
    rec.log(entity, rr.Points2D([at], radii=0.1, colors=[LABEL], labels=[text],
                                show_labels=True))


def _scale(rec: rr.RecordingStream, entity: str, at: np.ndarray) -> None:
    """A vertical colour scale of P from 0 (bottom) to 1 (top), ticks every 0.25."""
    levels = np.linspace(0.0, 1.0, 11)
    h = 2.0 * _RADIUS / len(levels)
    ys = [at[1] + (len(levels) - 0.5 - i) * h for i in range(len(levels))]
    rec.log(f"{entity}/bar", rr.LineStrips2D(  # thick stripes: a filled bar
        [[[at[0], y], [at[0] + 10.0, y]] for y in ys], radii=0.5 * h,
        colors=colour_map(levels, 0.0, 1.0, _CMAP)))
    ticks = [0.0, 0.25, 0.5, 0.75, 1.0]
    rec.log(f"{entity}/ticks", rr.Points2D(
        [at + np.array([26.0, (1.0 - q) * (len(levels) - 1) * h + 0.5 * h]) for q in ticks]
        + [at + np.array([4.0, -12.0])], radii=0.1, colors=[LABEL],
        labels=[f"{q:.2f}" for q in ticks] + ["P[u -> v]"], show_labels=True))


def link_table(labels: list[str], prob: np.ndarray, history: list[tuple[int, np.ndarray]],
               robust: bool) -> str:
    """Markdown: P[u -> v] in row u (sender), column v (receiver), then the rounds of
    ``history`` in which each link was realised (``-``: none), as two matrices with one
    narrow column per robot (numbered; the legend names them) so that a team of six fits
    beside the drawing without scrolling sideways."""
    n = len(labels)
    head = "| from \\ to | " + " | ".join(map(str, range(n))) + " |"
    rule = "|---" * (n + 1) + "|"

    def matrix(cell: Callable[[int, int], str]) -> str:
        rows = [head, rule]
        for u in range(n):
            cells = [str(u)] + ["" if u == v else cell(u, v) for v in range(n)]
            rows.append("| " + " | ".join(cells) + " |")
        return "\n".join(rows)

    def rounds(u: int, v: int) -> str:
        got = [str(k) for k, mat in history if mat[u, v]]
        return ",".join(got) if got else "-"

    verdict = "robust" if robust else "not robust"
    legend = ", ".join(f"{u}: {label}" for u, label in enumerate(labels))
    return "\n\n".join([
        f"After {len(history)} round(s) the union is {verdict}. Robots: {legend}.",
        "**P[u -> v]** at the robots' positions (row: sender u, column: receiver v)",
        matrix(lambda u, v: f"{prob[u, v]:.2f}"),
        "**Rounds that realised u -> v**",
        matrix(rounds)])


def log_round(
    rec: rr.RecordingStream,
    *,
    meeting: int,
    labels: list[str],
    colours: np.ndarray,
    positions: np.ndarray,
    probabilities: np.ndarray,
    realised: np.ndarray,
    union: np.ndarray,
    robust: bool,
    z: float,
    history: list[tuple[int, np.ndarray]],
) -> None:
    """Log one round at the current time (inputs checked by the recorder).

    ``realised[u, v]`` and ``union[u, v]`` are True when v hears u (edge u -> v), likewise
    ``probabilities[u, v]``; ``positions`` are the robots' (n, 2) positions and ``z`` the
    height of the half-links in the world. ``history`` holds (round, realised) of every round
    of this meeting so far, this one included.
    """
    n = len(labels)
    pos, prob, real, uni = positions, probabilities, realised, union
    off = ~np.eye(n, dtype=bool)
    ring = circle_layout(n)
    likely = off & (prob >= MIN_PROBABILITY)
    base = f"comm/meetings/{int(meeting)}"
    pairs = [(int(u), int(v)) for u, v in zip(*np.nonzero(likely | (real & off)), strict=True)]
    _nodes(rec, f"{base}/links", ring, labels, colours)
    _arrows(rec, f"{base}/links/arrows", ring, pairs, prob, labelled=n <= LABELLED)
    rec.log(f"{base}/table", rr.TextDocument(link_table(labels, prob, history, robust),
                                             media_type="text/markdown"))
    _scale(rec, f"{base}/links/scale", np.array([_RADIUS + 45.0, -_RADIUS]))
    _caption(rec, f"{base}/links/caption", np.array([0.0, -_RADIUS - 30.0]),
             f"meeting {meeting}: link probabilities at the robots' positions")
    shown = history[-MAX_PANELS:]
    panels = [(f"round {k}", mat & off, None) for k, mat in shown]
    verdict = "robust" if robust else "not robust"
    panels.append((f"union of {len(history)} round(s): {verdict}", uni & off, None))
    for i, (caption, mat, _) in enumerate(panels):
        at = np.array([_SPACING * (i % 3), _SPACING * (i // 3)])
        entity = f"{base}/rounds/{i}"
        got = [(int(u), int(v)) for u, v in zip(*np.nonzero(mat), strict=True)]
        _nodes(rec, entity, ring + at, labels, colours)
        _arrows(rec, f"{entity}/realised", ring + at, got, prob, labelled=False)
        failed = [(u, v) for u, v in pairs if not mat[u, v]]
        if failed and not caption.startswith("union"):
            segs = [_segment(ring + at, u, v) for u, v in failed]
            rec.log(f"{entity}/failed", rr.LineStrips2D(
                [[a, b] for a, b in segs], colors=[_FAILED], radii=0.4, draw_order=4.0,
                labels=[f"{u} -> {v} failed" for u, v in failed], show_labels=False))
        else:
            rec.log(f"{entity}/failed", rr.Clear(recursive=False))
        detail = f"{len(got)} of {len(pairs)} links" if not caption.startswith("union") else (
            f"{len(got)} links")
        _caption(rec, f"{entity}/caption", at + np.array([0.0, -_RADIUS - 26.0]),
                 f"{caption} ({detail})")
    # Edge u -> v is drawn from u to the midpoint: both directions stay visible.
    us, vs = np.nonzero(off & ((prob > 0.01) | real))
    strips = [np.array([[*pos[u], z], [*(0.5 * (pos[u] + pos[v])), z]]) for u, v in
              zip(us.tolist(), vs.tolist(), strict=True)]
    rec.log("comm/links", rr.LineStrips3D(
        strips, colors=colour_map(prob[us, vs], 0.0, 1.0, _CMAP),
        radii=np.where(real[us, vs], 0.05, 0.015),
        labels=[f"{prob[u, v]:.2f}" for u, v in zip(us, vs, strict=True)], show_labels=False))
    rec.log("comm/robust", rr.Scalars(1.0 if robust else 0.0))
    rec.log("comm/edges/realised", rr.Scalars(float((real & off).sum())))
    rec.log("comm/edges/union", rr.Scalars(float((uni & off).sum())))
