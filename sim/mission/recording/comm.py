"""The communication entities of a recording: each round's realised graph, the union, links.

At every communication round of a meeting (paper V: retried rounds until the union of the
realised graphs is (F+1, F+1)-robust) the recorder logs the realised graph and the union so far
as rerun graphs, the link probabilities P[u, v] as half-links in the world, and the robustness
flag and edge counts as scalars.
"""

from __future__ import annotations

import numpy as np
import rerun as rr

from rmipp.sim.mission.recording.style import colour_map

__all__ = ["log_round"]


def log_round(
    rec: rr.RecordingStream,
    *,
    names: list[str],
    colours: np.ndarray,
    positions: np.ndarray,
    probabilities: np.ndarray,
    realised: np.ndarray,
    union: np.ndarray,
    robust: bool,
    z: float,
) -> None:
    """Log one round at the current time (inputs checked by the recorder).

    ``realised[u, v]`` and ``union[u, v]`` are True when v hears u (edge u -> v), likewise
    ``probabilities[u, v]``; ``positions`` are the robots' (n, 2) positions and ``z`` the
    height of the half-links.
    """
    n = len(names)
    pos, prob, real, uni = positions, probabilities, realised, union
    off = ~np.eye(n, dtype=bool)
    nodes = rr.GraphNodes(names, positions=pos * [40.0, -40.0], colors=colours, labels=names)
    for entity, mat in (("comm/graph", real), ("comm/union", uni)):
        edges = [(names[u], names[v]) for u, v in np.argwhere(mat & off)]
        rec.log(entity, nodes, rr.GraphEdges(edges, graph_type="directed"))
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
