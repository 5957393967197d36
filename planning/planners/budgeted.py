"""The budgeted informative planner: paths that spend the area's travel budget on information.

Each robot's path grows from its start by waypoints, each joined to the previous one by a
shortest leg of the motion graph, and ends with the shortest way to its meeting cell. The
next waypoint is an insertion before the goal, chosen by the cost-benefit rule of submodular
orienteering (the generalised cost-benefit greedy of Zhang and Vorobeychik, "Submodular
optimization with routing constraints", AAAI 2016; Leskovec et al., "Cost-effective outbreak
detection in networks", KDD 2007): the cell c of the area that maximises

    (F(A + cells of e -> c -> t) - F(A + cells of e -> t)) / (d(e, c) + d(c, t) - d(e, t)),

the information the path gains per metre of detour, e the path's current end, t the goal, F
the information of a set of cells given the robot's sensed set A
(:mod:`~rmipp.planning.planners.path_information`: the reduction of the predictive variance
over the free cells by default, or Krause's mutual information), among the cells from which
the goal stays within the budgets. Every cell a leg passes counts (the mission reads at every
planned cell), jointly, so the planner values the whole path, not only its waypoints; the way
on to the goal is valued too, so a detour that the robot has to drive anyway is cheap.

Allocation. ``"team"`` (default): the robots share the team's budget and extend in the order
of their best rates, one leg at a time: the team's greedy over every robot's next leg, with
the lazy evaluations of Leskovec et al. (a robot's last rate bounds its next one when F is
submodular), each robot valuing its legs with its own prior and readings and knowing every
cell the others' legs will sense. ``"sequential"``: Singh, Krause, Guestrin and Kaiser's
sequential allocation ("Efficient informative sensing using multiple robots", JAIR
34:707-755, 2009, section 4): robot k plans its whole path given the paths of robots 0..k-1,
within its allowance (:meth:`~rmipp.planning.planners.request.AreaRequest.allowance`); their
bound turns a single-path approximation factor eta into 1 + eta for the team (the cost-benefit
single-path step here has no such factor: it is a heuristic).

Screening: the single-cell gains summed along both legs bound a candidate's joint gain from
above when F is submodular (the variance reduction approximately, Das and Kempe 2008; mutual
information approximately, Krause 2008 section 4); the candidates are evaluated exactly in
order of that bound, in batches, until the best exact rate beats the next bound.

Budgets (:class:`~rmipp.planning.planners.request.AreaRequest`): the team's gamma of paper
eq. 10 per area and each robot's time to the meeting under the
:class:`~rmipp.planning.planners.motion.TravelTime` model. Every accepted leg is checked on the
whole path (start, legs, way to the goal), so the returned paths keep both by construction;
candidates are screened first with lower bounds of their length and time. A robot stops when
no leg fits or adds more than ``min_rate`` per metre (0 by default: the budget is used while
anything is left to sense).
"""

from __future__ import annotations

import heapq
import logging
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from rmipp.planning.paths import PlanFlag, RobotPlan
from rmipp.planning.planners.path_information import CRITERIA, PathInformation
from rmipp.planning.planners.request import AreaPlan, AreaRequest, path_length

__all__ = ["DEFAULT_MIN_RATE", "LocalPathInformation", "plan_budgeted"]

logger = logging.getLogger(__name__)

#: Stop growing a path when the best leg adds less than this per metre (0: use the budget).
DEFAULT_MIN_RATE = 0.0
#: Detours are charged at least this many cells (a free re-route still has to gain).
_MIN_DETOUR = 0.1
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


@dataclass(frozen=True, eq=False)
class _Leg:
    rate: float
    cell: int
    cells: NDArray[np.intp]
    length: float


class _Robot:
    """One robot's growing path and its own view of the information (its prior)."""

    def __init__(self, request: AreaRequest, k: int, info) -> None:
        self.req, self.k, self.info = request, k, info
        self.graph = request.graph
        self.start, self.goal = int(request.starts[k]), int(request.goals[k])
        self.to_goal = self.graph.distances(self.goal)  # the motion graph is symmetric
        self.route: list[int] = [self.start]
        self.length = 0.0
        self.waypoints: list[int] = []
        self.gains: list[float] = []
        self.gain = 0.0
        self.pending: list[NDArray[np.intp]] = []
        self.area = np.zeros(request.grid.n_cells, dtype=bool)
        self.area[request.area_cells] = True
        # variance reduction is in units of the prior variance: the threshold scales with it
        self.rate_unit = info.scale if getattr(info, "criterion", "mi") == "variance" else 1.0

    @property
    def end(self) -> int:
        return self.route[-1]

    def committed(self) -> float:
        """Metres this robot is bound to: its path so far and the way on to its goal."""
        return self.length + float(self.to_goal[self.end])

    def sync(self) -> None:
        """Commit the cells other robots' legs sense since this robot last planned (one block
        update for all of them: a robot that has stopped planning never pays for them)."""
        if self.pending:
            self.info.commit(np.concatenate(self.pending))
            self.pending.clear()

    def goal_leg(self, cell: int) -> NDArray[np.intp]:
        """The shortest way from ``cell`` to the goal (read off the goal's search tree, the
        graph being symmetric, so that screening and the chosen legs agree)."""
        return self.graph.leg(self.goal, cell)[::-1].copy()

    def _screen(self, remaining: float, base: float):
        """Feasible candidates in order of their rate bound, with their detours and bounds.

        A candidate c's detour is ``d(e, c) + d(c, t) - d(e, t)``; its gain bound the single
        gains summed along both legs (each leg's tree path) less the exact gain ``base`` of
        the way ``e -> t`` it replaces.
        """
        dist = self.graph.distances(self.end)
        single = self.info.gains()
        single = np.where(np.isfinite(single), np.maximum(single, 0.0), 0.0)
        bound = (tree_sums(self.graph.predecessors(self.end), single, self.end)
                 + tree_sums(self.graph.predecessors(self.goal), single, self.goal) - base)
        tol = 1e-9 * max(1.0, remaining if math.isfinite(remaining) else 1.0)
        with np.errstate(invalid="ignore"):
            ok = self.area & ~self.info.sensed & np.isfinite(dist)
            ok &= dist + self.to_goal <= remaining + tol
            if self.req.time_limit is not None:
                so_far = self.req.seconds(np.asarray(self.route))
                spm = self.req.travel.seconds_per_metre()
                ok &= so_far + spm * (dist + self.to_goal) <= self.req.time_limit + 1e-9
        cand = np.flatnonzero(ok)
        detour = np.maximum(dist[cand] + self.to_goal[cand] - self.to_goal[self.end],
                            _MIN_DETOUR * self.req.grid.cell_size)
        rate_bound = bound[cand] / detour
        order = np.argsort(-rate_bound, kind="stable")
        return cand[order], detour[order], rate_bound[order]

    def _time_ok(self, leg: NDArray[np.intp], onward: NDArray[np.intp]) -> bool:
        if self.req.time_limit is None:
            return True
        full = np.concatenate([self.route, leg[1:], onward[1:]])
        return self.req.seconds(full) <= self.req.time_limit + 1e-9

    def best_leg(self, remaining: float, min_rate: float) -> _Leg | None:
        """The waypoint whose insertion before the goal adds the most information per metre
        of detour, its path still reaching the goal within ``remaining`` metres (from the
        current end) and the time limit; None if none adds ``min_rate`` (times the rate
        unit). The gain is exact: the cells of ``e -> c -> t`` against those of ``e -> t``."""
        base = self.info.gain(self.goal_leg(self.end))
        cand, detour, bound = self._screen(remaining, base)
        dist = self.graph.distances(self.end)
        best: _Leg | None = None
        for b in range(_MAX_BATCHES):
            lo, hi = b * _BATCH, min((b + 1) * _BATCH, len(cand))
            if lo >= hi or (best is not None and best.rate >= bound[lo]):
                break
            legs = [self.graph.leg(self.end, int(c)) for c in cand[lo:hi]]
            onward = [self.goal_leg(int(c)) for c in cand[lo:hi]]
            both = [np.concatenate([leg, rest]) for leg, rest in zip(legs, onward, strict=True)]
            rates = (self.info.gain_many(both) - base) / detour[lo:hi]
            for i in np.argsort(-rates, kind="stable").tolist():
                if best is not None and rates[i] <= best.rate:
                    break
                c = int(cand[lo + i])
                if self._time_ok(legs[i], onward[i]):
                    best = _Leg(float(rates[i]), c, legs[i], float(dist[c]))
                    break
        if best is None or best.rate < min_rate * self.rate_unit:
            return None
        return best

    def extend(self, leg: _Leg, gain: float) -> None:
        self.gains.append(gain)
        self.route.extend(leg.cells[1:].tolist())
        self.length += leg.length
        self.waypoints.append(leg.cell)

    def cells(self) -> NDArray[np.intp]:
        """The whole path: the route so far and the shortest way on to the goal."""
        return np.concatenate([self.route, self.goal_leg(self.end)[1:]]).astype(np.intp)

    def finish(self) -> RobotPlan:
        cells = self.cells()
        self.gain += sum(self.gains) + self.info.gain(cells)
        cost = path_length(self.req.grid, cells)
        flags = () if self.waypoints else (PlanFlag.DIRECT,)
        q = self.waypoints[int(np.argmax(self.gains))] if self.waypoints else None
        return RobotPlan(self.k, self.start, self.goal, q, float(self.gain), cells, cost, cost,
                         flags)


def _sequential(request: AreaRequest, criterion: str, min_rate: float) -> list[_Robot]:
    """Singh et al.'s sequential allocation: robot k plans alone given the paths before it,
    within its allowance of the team budget (:meth:`AreaRequest.allowance`)."""
    robots: list[_Robot] = []
    spent = 0.0
    for k in range(request.n):
        sensed = np.concatenate([request.own_sensed(k), *(r.cells() for r in robots)])
        robot = _Robot(request, k, _information(request, k, sensed.astype(np.intp), criterion))
        robot.gain = robot.info.commit([robot.start])
        limit = request.allowance(k, spent)
        while (leg := robot.best_leg(limit - robot.length, min_rate)) is not None:
            robot.extend(leg, robot.info.commit(leg.cells))
        spent += robot.committed()
        robots.append(robot)
    return robots


def _team(request: AreaRequest, criterion: str, min_rate: float) -> list[_Robot]:
    """The team's cost-benefit greedy: the best leg of any robot, lazily (module doc)."""
    starts = np.asarray(request.starts)
    robots = [_Robot(request, k, _information(request, k, request.own_sensed(k), criterion))
              for k in range(request.n)]
    for robot in robots:  # every robot senses where it starts
        robot.gain = robot.info.commit([robot.start])
        robot.pending.append(starts)
    gamma = math.inf if request.budget is None else float(request.budget)
    committed = [r.committed() for r in robots]

    def remaining(k: int) -> float:
        return gamma - (sum(committed) - committed[k]) - robots[k].length

    version = 0
    heap = [(-math.inf, k, -1) for k in range(request.n)]  # unevaluated: popped first
    heapq.heapify(heap)
    while heap:
        _, k, seen = heapq.heappop(heap)
        robot = robots[k]
        robot.sync()
        leg = robot.best_leg(remaining(k), min_rate)
        if leg is None:
            continue  # sensed cells and spent metres only grow: this robot is done
        if seen != version and heap and -heap[0][0] > leg.rate:
            heapq.heappush(heap, (-leg.rate, k, version))  # fresh now; another may beat it
            continue
        for other in robots:  # every robot will know the cells this leg senses
            if other is not robot:
                other.pending.append(leg.cells)  # applied when it plans next
        robot.extend(leg, robot.info.commit(leg.cells))
        committed[k] = robot.committed()
        version += 1
        heapq.heappush(heap, (-leg.rate, k, version - 1))  # its old rate bounds its next
    return robots


def plan_budgeted(request: AreaRequest, *, allocation: str = "team",
                  criterion: str = "variance", min_rate: float = DEFAULT_MIN_RATE) -> AreaPlan:
    """Budgeted informative paths for the team over one area (module doc).

    Parameters
    ----------
    request : AreaRequest
        The area, the robots' priors and sensed cells, the team budget and time limit.
    allocation : {"team", "sequential"}
        The team's greedy over every robot's next leg, or Singh et al.'s sequential
        allocation (module doc).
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
        If the budgets cannot be met (:meth:`AreaRequest.check_budgets`), ``allocation`` or
        ``criterion`` is unknown, ``min_rate`` is negative, or the variance criterion is asked
        of gain functions.

    Notes
    -----
    Per robot: one factorisation of its sensed cells, O(N^2 |A|) for the conditional
    covariance (plus O(N^3) for ``"mi"``), one block update per batch of newly sensed
    cells; per evaluation one Dijkstra search, O(N log N) screening and batched exact gains.
    Memory one N x N matrix per robot (two for ``"mi"``). Deterministic: ties go to the
    lowest cell index, then the lowest robot index.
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
    grow = {"team": _team, "sequential": _sequential}.get(allocation)
    if grow is None:
        raise ValueError(f"allocation {allocation!r}: expected 'team' or 'sequential'")
    robots = grow(request, criterion, min_rate)
    plans = tuple(robot.finish() for robot in robots)
    for robot, plan in zip(robots, plans, strict=True):
        logger.debug("robot %d: %d waypoints, %.2f m, gain %.3f", robot.k,
                     len(robot.waypoints), plan.cost, plan.gain)
    return AreaPlan(plans, "budgeted",
                    tuple(np.array(r.waypoints, dtype=np.intp) for r in robots))
