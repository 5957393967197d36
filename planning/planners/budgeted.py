"""The budgeted informative planner: paths that spend the area's travel budget on information.

Sequential allocation (Singh, Krause, Guestrin and Kaiser, "Efficient informative sensing using
multiple robots", JAIR 34:707-755, 2009, section 4): the robots plan one after another, each a
single-robot path that maximises the information of its cells given everything the robots
before it will sense (their whole paths) and its own readings so far; Singh et al. show that
this greedy sequence keeps a single-path approximation factor eta at 1 + eta for the team.
The single-robot step is a path-constrained cost-benefit greedy for submodular orienteering
(the generalised cost-benefit rule of Zhang and Vorobeychik, "Submodular optimization with
routing constraints", AAAI 2016; the cost-benefit greedy of Leskovec et al., KDD 2007): the
path grows from the start, each step appending the shortest leg to the waypoint c that
maximises

    (F(A + cells of the leg) - F(A)) / length of the leg,            F: Krause 2008 MI,

among the area's cells from which the robot can still reach its meeting cell within its
allowance and its time limit; it then drives the shortest path to the meeting cell. The leg's
gain is the mutual information of every new cell it passes (the mission reads at every
planned cell), computed jointly (:class:`~rmipp.planning.planners.path_information.
PathInformation`), so the planner values the whole path, not only its waypoints.

Screening: the sum of the single-cell gains along a leg bounds its joint gain from above when
the gains are submodular (mutual information is so approximately, Krause 2008 section 4);
the legs are evaluated exactly in order of that bound, in batches, until the best exact rate
beats the next bound. The path stops growing when no reachable cell adds at least
``min_rate`` nats per metre.

Budgets (:class:`~rmipp.planning.planners.request.AreaRequest`): the team's gamma of paper
eq. 10 shared as in :meth:`~rmipp.planning.planners.request.AreaRequest.allowance`, and each
robot's time to the meeting under the :class:`~rmipp.planning.planners.motion.TravelTime`
model. Every accepted leg is checked on the full path (start, legs, way to the goal), so the
returned path always fits both; a candidate is screened first with a lower bound of its time.
"""

from __future__ import annotations

import logging
import math

import numpy as np
from numpy.typing import NDArray

from rmipp.planning.paths import PlanFlag, RobotPlan
from rmipp.planning.planners.path_information import CRITERIA, PathInformation
from rmipp.planning.planners.request import AreaPlan, AreaRequest, path_length

__all__ = ["DEFAULT_MIN_RATE", "LocalPathInformation", "plan_budgeted"]

logger = logging.getLogger(__name__)

#: Stop growing a path when the best leg adds fewer nats per metre than this.
DEFAULT_MIN_RATE = 1e-3
#: Legs evaluated exactly per batch, and batches per step at most.
_BATCH = 16
_MAX_BATCHES = 4


def tree_sums(pred: NDArray[np.integer], values: NDArray[np.float64], root: int) -> NDArray:
    """Sum of ``values`` over every tree path from ``root`` (excluded) to each cell (included).

    ``pred`` is a predecessor array (negative: no predecessor). Pointer jumping: after
    ceil(log2 N) doublings each cell's partial sum spans its whole path (O(N log N)).
    Cells the tree does not reach are treated as children of the root (callers mask them).
    """
    n = len(values)
    anc = np.asarray(pred, dtype=np.intp).copy()
    anc[anc < 0] = root
    anc[root] = root
    acc = np.array(values, dtype=float)
    acc[root] = 0.0
    for _ in range(max(1, math.ceil(math.log2(max(n, 2))))):
        acc = acc + acc[anc]  # acc[root] = 0: a path that reached the root stops growing
        anc = anc[anc]
    return acc


class LocalPathInformation:
    """The :class:`PathInformation` interface over a gain function (no N x N matrix).

    A leg's gain is the sum of the single-cell gains of its new cells (an upper bound of the
    joint gain under submodularity), recomputed after every commit: a fallback for worlds
    planned with :class:`rmipp.planning.local_information.LocalGains`.
    """

    def __init__(self, gain, n: int, candidates: NDArray[np.intp],
                 sensed: NDArray[np.intp]) -> None:
        self.gain_function = gain
        self.candidates = candidates
        self.sensed = np.zeros(n, dtype=bool)
        self.sensed[sensed] = True
        self._gains: NDArray[np.float64] | None = None

    def gains(self) -> NDArray[np.float64]:
        if self._gains is None:
            raw = np.asarray(self.gain_function(self.candidates, np.flatnonzero(self.sensed)),
                             dtype=float)
            self._gains = np.where(self.sensed, -np.inf, raw)
        return self._gains

    def new_cells(self, cells) -> NDArray[np.intp]:
        idx = np.asarray(cells, dtype=np.intp).reshape(-1)
        _, first = np.unique(idx, return_index=True)
        idx = idx[np.sort(first)]
        return idx[~self.sensed[idx]]

    def gain_many(self, legs) -> NDArray[np.float64]:
        g = np.maximum(self.gains(), 0.0)
        g = np.where(np.isfinite(g), g, 0.0)
        return np.array([float(g[self.new_cells(leg)].sum()) for leg in legs])

    def gain(self, cells) -> float:
        return float(self.gain_many([cells])[0])

    def commit(self, cells) -> float:
        total = self.gain(cells)
        self.sensed[self.new_cells(cells)] = True
        self._gains = None
        return total


def _information(request: AreaRequest, k: int, sensed: NDArray[np.intp], criterion: str):
    if request.covariances is not None:
        cov = np.asarray(request.covariances[k], dtype=float)
        big_n = request.grid.n_cells
        if cov.shape != (big_n, big_n):
            raise ValueError(f"covariances[{k}] must have shape ({big_n}, {big_n}), "
                             f"got {cov.shape}")
        return PathInformation(cov, sensed, criterion=criterion, targets=request.grid.free)
    return LocalPathInformation(request.gains[k], request.grid.n_cells,
                                np.asarray(request.area_cells), sensed)


class _PathGrower:
    """One robot's path, grown leg by leg (the single-robot step of the module doc)."""

    def __init__(self, request: AreaRequest, k: int, info, spent: float,
                 min_rate: float) -> None:
        self.req, self.k, self.info = request, k, info
        # variance reduction is in units of the prior variance: the threshold scales with it
        self.min_rate = min_rate * (info.scale if getattr(info, "criterion", "mi") == "variance"
                                    else 1.0)
        self.graph = request.graph
        self.start, self.goal = int(request.starts[k]), int(request.goals[k])
        self.to_goal = self.graph.distances(self.goal)  # the motion graph is symmetric
        self.limit = request.allowance(k, spent)
        self.spent = spent
        self.area = np.zeros(request.grid.n_cells, dtype=bool)
        self.area[request.area_cells] = True
        self.route: list[int] = [self.start]
        self.length = 0.0
        self.waypoints: list[int] = []
        self.gains: list[float] = []
        self.gain = info.commit([self.start])

    def _time_ok(self, cells: list[int]) -> bool:
        limit = self.req.time_limit
        return limit is None or self.req.seconds(np.asarray(cells)) <= limit + 1e-9

    def _screen(self, end: int) -> tuple[NDArray[np.intp], NDArray[np.float64], NDArray]:
        """Feasible candidates in order of their bound, with their leg lengths and bounds."""
        dist = self.graph.distances(end)
        single = self.info.gains()
        single = np.where(np.isfinite(single), np.maximum(single, 0.0), 0.0)
        bound = tree_sums(self.graph.predecessors(end), single, end)
        remaining = self.limit - self.length
        tol = 1e-9 * max(1.0, self.limit if math.isfinite(self.limit) else 1.0)
        with np.errstate(invalid="ignore"):
            ok = self.area & ~self.info.sensed & np.isfinite(dist)
            ok &= dist + self.to_goal <= remaining + tol
            if self.req.time_limit is not None:
                so_far = self.req.seconds(np.asarray(self.route))
                spm = self.req.travel.seconds_per_metre()
                ok &= so_far + spm * (dist + self.to_goal) <= self.req.time_limit + 1e-9
        cand = np.flatnonzero(ok)
        rate_bound = bound[cand] / dist[cand]
        order = np.argsort(-rate_bound, kind="stable")
        return cand[order], dist[cand[order]], rate_bound[order]

    def step(self) -> bool:
        """Append the best leg; False when none fits or adds at least ``min_rate``."""
        end = self.route[-1]
        cand, dist, bound = self._screen(end)
        best: tuple[float, int, NDArray[np.intp], float] | None = None
        for b in range(_MAX_BATCHES):
            lo, hi = b * _BATCH, min((b + 1) * _BATCH, len(cand))
            if lo >= hi or (best is not None and best[0] >= bound[lo]):
                break
            legs = [self.graph.leg(end, int(c)) for c in cand[lo:hi]]
            rates = self.info.gain_many(legs) / dist[lo:hi]
            for i in np.argsort(-rates, kind="stable").tolist():
                if best is not None and rates[i] <= best[0]:
                    break
                full = [*self.route, *legs[i][1:].tolist(),
                        *self.graph.leg(int(cand[lo + i]), self.goal)[1:].tolist()]
                if self._time_ok(full):
                    best = (float(rates[i]), int(cand[lo + i]), legs[i], float(dist[lo + i]))
                    break
        if best is None or best[0] < self.min_rate:
            return False
        _, c, leg, length = best
        self.gains.append(self.info.commit(leg))
        self.route.extend(leg[1:].tolist())
        self.length += length
        self.waypoints.append(c)
        return True

    def finish(self) -> RobotPlan:
        last = self.graph.leg(self.route[-1], self.goal)
        self.gain += sum(self.gains) + self.info.gain(last)
        cells = np.array([*self.route, *last[1:].tolist()], dtype=np.intp)
        cost = path_length(self.req.grid, cells)
        flags = () if self.waypoints else (PlanFlag.DIRECT,)
        q = self.waypoints[int(np.argmax(self.gains))] if self.waypoints else None
        return RobotPlan(self.k, self.start, self.goal, q, float(self.gain), cells, cost, cost,
                         flags)


def plan_budgeted(request: AreaRequest, *, criterion: str = "variance",
                  min_rate: float = DEFAULT_MIN_RATE) -> AreaPlan:
    """Budgeted informative paths for the team over one area (module doc).

    Parameters
    ----------
    request : AreaRequest
        The area, the robots' priors and sensed cells, the team budget and time limit.
    criterion : {"variance", "mi"}
        The information of a set of cells
        (:mod:`~rmipp.planning.planners.path_information`): the reduction of the total
        predictive variance over the free cells (default) or Krause's mutual information.
        With gain functions instead of covariances only ``"mi"`` (summed single-cell gains).
    min_rate : float
        Stop a path when no leg adds at least this much per metre (>= 0): nats for
        ``"mi"``, the prior's mean variance times this for ``"variance"``.

    Returns
    -------
    AreaPlan
        Each robot's path start -> waypoints -> goal; ``gain`` is the path's information
        given the robot's own readings and the paths before it.

    Raises
    ------
    ValueError
        If the budgets cannot be met (:meth:`AreaRequest.check_budgets`) or ``min_rate`` is
        negative.

    Notes
    -----
    Per robot: one O(N^3) factorisation, O(N^2) per sensed cell, and per leg one Dijkstra
    search and O(N log N) screening. Deterministic: ties go to the lowest cell index.
    """
    if criterion not in CRITERIA:
        raise ValueError(f"criterion {criterion!r}: expected one of {', '.join(CRITERIA)}")
    if request.covariances is None and criterion != "mi":
        raise ValueError(f"criterion {criterion!r} needs covariances; gain functions (local "
                         "gains) support only 'mi'")
    if not (math.isfinite(min_rate) and min_rate >= 0):
        raise ValueError(f"min_rate must be a finite number >= 0 nats per metre, "
                         f"got {min_rate!r}")
    request.check_budgets()
    plans: list[RobotPlan] = []
    shared: list[NDArray[np.intp]] = []
    waypoints: list[NDArray[np.intp]] = []
    spent = 0.0
    for k in range(request.n):
        sensed = np.concatenate([request.own_sensed(k), *shared]).astype(np.intp)
        info = _information(request, k, sensed, criterion)
        grower = _PathGrower(request, k, info, spent, min_rate)
        while grower.step():
            pass
        plan = grower.finish()
        logger.debug("robot %d: %d waypoints, %.2f m, gain %.3f", k, len(grower.waypoints),
                     plan.cost, plan.gain)
        spent += plan.cost
        shared.append(plan.cells)
        plans.append(plan)
        waypoints.append(np.array(grower.waypoints, dtype=np.intp))
    return AreaPlan(tuple(plans), "budgeted", tuple(waypoints))
