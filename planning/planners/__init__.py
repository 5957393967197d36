"""Area planners behind one interface, and their registry.

Every planner takes an :class:`~rmipp.planning.planners.request.AreaRequest` (one area's
starts, meeting cells, priors, sensed cells and budgets) and returns an
:class:`~rmipp.planning.planners.request.AreaPlan` (one path per robot, start to meeting
cell). The scenario key ``[planning] planner`` names one of :data:`PLANNERS`:

``"paper"``
    one highest-MI cell per robot and area, the paper's planner
    (:mod:`~rmipp.planning.planners.paper`);
``"budgeted"``
    paths filled with the legs that add the most information per metre until the area's
    travel budget is used (:mod:`~rmipp.planning.planners.budgeted`: a cost-benefit greedy for
    submodular orienteering over the team, Singh et al. 2009 sequential allocation optional);
``"lawnmower"``
    boustrophedon strips per robot within the budget (:mod:`~rmipp.planning.planners.lawnmower`);
``"random"``
    seeded random waypoints within the budget (:mod:`~rmipp.planning.planners.random_waypoints`).
"""

from __future__ import annotations

from collections.abc import Callable

from rmipp.planning.planners.budgeted import plan_budgeted
from rmipp.planning.planners.lawnmower import plan_lawnmower
from rmipp.planning.planners.motion import MotionGraph, TravelTime, motion_graph
from rmipp.planning.planners.paper import plan_paper
from rmipp.planning.planners.random_waypoints import plan_random
from rmipp.planning.planners.request import AreaPlan, AreaRequest

__all__ = [
    "PLANNERS",
    "AreaPlan",
    "AreaRequest",
    "MotionGraph",
    "TravelTime",
    "motion_graph",
    "plan_area",
]

#: The registered planners by scenario name.
PLANNERS: dict[str, Callable[[AreaRequest], AreaPlan]] = {
    "paper": plan_paper,
    "budgeted": plan_budgeted,
    "lawnmower": plan_lawnmower,
    "random": plan_random,
}


def plan_area(planner: str, request: AreaRequest) -> AreaPlan:
    """Plan one area with the registered planner ``planner``.

    Raises
    ------
    ValueError
        If ``planner`` is not registered (the message lists the names), or from the planner.
    """
    try:
        function = PLANNERS[planner]
    except (KeyError, TypeError):
        names = ", ".join(repr(name) for name in PLANNERS)
        raise ValueError(f"unknown planner {planner!r}: expected one of {names}") from None
    if request.redundancy != 1 and planner != "paper":
        raise ValueError(
            f"redundancy = {request.redundancy} is built on the paper planner's paths; "
            f"planner {planner!r} takes redundancy = 1"
        )
    return function(request)
