"""The communication entities of a recording: each round's realised graph, the union, links.

At every communication round of a meeting (paper Sec. IV: retried rounds until the union of the
realised graphs is (F+1, F+1)-robust) the recorder logs

* ``comm/graph``: the graph realised in this round, and ``comm/union``: the union of the rounds
  so far, as rerun graphs with a fixed circular layout (robot i at the same place in every
  meeting and every recording, clockwise from the top) so that no two nodes overlap however
  the robots stand; one edge per link (u, v) that was realised in at least one direction, with
  a small node at its middle labelled with the link probability P[u, v] (``a/b`` when the two
  directions differ, ``>`` or ``<`` when only one direction got through);
* ``comm/rounds``: the rounds of the current meeting side by side (the last
  :data:`MAX_PANELS` of them) followed by their union, so that the whole retry protocol of a
  meeting is visible at its ``sim_time``;
* ``comm/links``: the link probabilities as half-links in the world (u -> v drawn from u to the
  midpoint, thick when realised), and ``comm/robust``, ``comm/edges/*``: the robustness flag
  and edge counts per round (timeline ``comm_round``).
"""

from __future__ import annotations

import numpy as np
import rerun as rr

from rmipp.sim.mission.recording.style import colour_map

__all__ = ["MAX_PANELS", "circle_layout", "graph_parts", "log_round"]

#: Rounds shown side by side in ``comm/rounds`` (the latest ones) before the union.
MAX_PANELS = 5
_RADIUS, _SPACING = 60.0, 180.0  # graph-view units: circle radius and panel spacing
_NODE, _MID = 13.0, 3.5  # node radii: robots and link labels


def circle_layout(n: int, radius: float = _RADIUS) -> np.ndarray:
    """(n, 2) positions on a circle, robot 0 at the top, then clockwise (y grows downwards)."""
    angle = -0.5 * np.pi + 2.0 * np.pi * np.arange(n) / max(n, 1)
    return radius * np.column_stack([np.cos(angle), np.sin(angle)])


def _link_label(prob: np.ndarray, mat: np.ndarray, u: int, v: int) -> str:
    puv, pvu = float(prob[u, v]), float(prob[v, u])
    text = f"{puv:.2f}" if abs(puv - pvu) < 0.005 else f"{puv:.2f}/{pvu:.2f}"
    if mat[u, v] and not mat[v, u]:
        text += " >"
    elif mat[v, u] and not mat[u, v]:
        text += " <"
    return text


def graph_parts(
    mat: np.ndarray, prob: np.ndarray, labels: list[str], colours: np.ndarray, *,
    prefix: str = "", offset: tuple[float, float] = (0.0, 0.0), caption: str | None = None,
) -> tuple[list[str], np.ndarray, np.ndarray, list[str], np.ndarray, list[tuple[str, str]]]:
    """Nodes (ids, positions, colours, labels, radii) and edges of one drawn graph.

    One edge per unordered pair {u, v} with ``mat[u, v] or mat[v, u]``, split at a label node.
    """
    n = len(labels)
    pos = circle_layout(n) + np.asarray(offset, dtype=float)
    ids = [f"{prefix}{j}" for j in range(n)]
    node_pos, node_col, node_lab = [*pos], [*colours], list(labels)
    radii = [_NODE] * n
    edges: list[tuple[str, str]] = []
    for u in range(n):
        for v in range(u + 1, n):
            if not (mat[u, v] or mat[v, u]):
                continue
            mid = f"{prefix}{u}-{v}"
            ids.append(mid)
            node_pos.append(0.5 * (pos[u] + pos[v]))
            node_col.append(colour_map([max(prob[u, v], prob[v, u])], 0.0, 1.0, "RdYlGn")[0])
            node_lab.append(_link_label(prob, mat, u, v))
            radii.append(_MID)
            edges += [(ids[u], mid), (mid, ids[v])]
    if caption is not None:
        ids.append(f"{prefix}caption")
        node_pos.append(np.asarray(offset, dtype=float) + np.array([0.0, -_RADIUS - 32.0]))
        node_col.append(np.array([60, 60, 60], dtype=np.uint8))
        node_lab.append(caption)
        radii.append(1.0)
    return (ids, np.array(node_pos, dtype=float), np.array(node_col, dtype=np.uint8),
            node_lab, np.array(radii, dtype=float), edges)


def _log_graph(rec: rr.RecordingStream, entity: str,
               parts: list[tuple[list[str], np.ndarray, np.ndarray, list[str], np.ndarray,
                                 list[tuple[str, str]]]]) -> None:
    ids = [i for p in parts for i in p[0]]
    pos = np.concatenate([p[1] for p in parts])
    col = np.concatenate([p[2] for p in parts])
    lab = [x for p in parts for x in p[3]]
    rad = np.concatenate([p[4] for p in parts])
    edges = [e for p in parts for e in p[5]]
    rec.log(entity, rr.GraphNodes(ids, positions=pos, colors=col, labels=lab, radii=rad,
                                  show_labels=True),
            rr.GraphEdges(edges, graph_type="undirected"))


def log_round(
    rec: rr.RecordingStream,
    *,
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
    _log_graph(rec, "comm/graph", [graph_parts(real & off, prob, labels, colours)])
    _log_graph(rec, "comm/union", [graph_parts(uni & off, prob, labels, colours)])
    shown = history[-MAX_PANELS:]
    panels = [graph_parts(mat & off, prob, labels, colours, prefix=f"r{k}:",
                          offset=(_SPACING * i, 0.0), caption=f"round {k}")
              for i, (k, mat) in enumerate(shown)]
    verdict = "robust" if robust else "not robust"
    panels.append(graph_parts(uni & off, prob, labels, colours, prefix="union:",
                              offset=(_SPACING * len(shown), 0.0),
                              caption=f"union of {len(history)}: {verdict}"))
    _log_graph(rec, "comm/rounds", panels)
    # Edge u -> v is drawn from u to the midpoint: both directions stay visible.
    us, vs = np.nonzero(off & ((prob > 0.01) | real))
    pairs = list(zip(us.tolist(), vs.tolist(), strict=True))
    strips = [np.array([[*pos[u], z], [*(0.5 * (pos[u] + pos[v])), z]]) for u, v in pairs]
    rec.log("comm/links", rr.LineStrips3D(
        strips, colors=colour_map(prob[us, vs], 0.0, 1.0, "RdYlGn"),
        radii=np.where(real[us, vs], 0.05, 0.015),
        labels=[f"{prob[u, v]:.2f}" for u, v in pairs], show_labels=False))
    rec.log("comm/robust", rr.Scalars(1.0 if robust else 0.0))
    rec.log("comm/edges/realised", rr.Scalars(float((real & off).sum())))
    rec.log("comm/edges/union", rr.Scalars(float((uni & off).sum())))
