"""The paper's planner behind the common interface: one MI cell per robot and area.

Wehbe and Williams, Sec. III-D: each robot in turn picks the cell q of highest mutual
information and drives the Dijkstra path start -> q -> meeting cell, edge costs inflated by
alpha after every robot (:func:`rmipp.planning.paths.plan_team`, called with the request's
arguments unchanged, so missions planned through the registry are bit-identical to the ones
that called it directly). It ignores the request's time limit and seed.
"""

from __future__ import annotations

import numpy as np

from rmipp.planning.paths import plan_team
from rmipp.planning.planners.request import AreaPlan, AreaRequest

__all__ = ["plan_paper"]


def plan_paper(request: AreaRequest) -> AreaPlan:
    """:func:`rmipp.planning.paths.plan_team` on ``request``; ``waypoints`` holds each q."""
    model = ({"covariances": request.covariances} if request.covariances is not None
             else {"gains": request.gains})
    team = plan_team(
        request.grid,
        starts=request.starts,
        goals=request.goals,
        area_cells=request.area_cells,
        **model,
        sensed=request.sensed,
        alpha=request.alpha,
        budget=request.budget,
        redundancy=request.redundancy,
    )
    waypoints = tuple(
        np.empty(0, np.intp) if r.q is None else np.array([r.q], np.intp) for r in team.robots
    )
    return AreaPlan(team.robots, "paper", waypoints)
