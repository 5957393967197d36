"""What every area planner receives and returns, and how an area's travel budget is shared.

An :class:`AreaRequest` holds one area's planning problem (Algorithm 1, lines 13-16): the
robots' start and goal (meeting) cells, the area's cells, each robot's prior (an N x N
covariance or a gain function), the cells each robot has sensed, and the budgets: the
team's travel budget gamma in metres per area (paper eqs. 8 and 10) and each robot's time to
the meeting (the mission's ``motion.max_area_time``) with the :class:`TravelTime` model that
turns a path into seconds. Every planner returns a :class:`AreaPlan`: one
:class:`~rmipp.planning.paths.RobotPlan` per robot, in planning order, each path a sequence
of cells from the start to the goal, every cell a planned sensing location.

:meth:`AreaRequest.allowance` shares the team budget: robot k may drive its own shortest
start-to-goal length plus an equal share of the slack ``gamma - sum_j d(s_j, t_j)``, plus
whatever the robots before it left unused, so every later robot can still reach its goal.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rmipp.planning.grid import Grid
from rmipp.planning.paths import RobotPlan, RobotPlans
from rmipp.planning.planners.motion import MotionGraph, TravelTime, motion_graph

__all__ = ["AreaPlan", "AreaRequest", "GainFunction", "path_length"]

#: ``gain(candidates, sensed) -> (N,)`` information gains of one robot (-inf off candidates).
GainFunction = Callable[[NDArray[np.intp], NDArray[np.intp]], NDArray[np.float64]]


def _cells(grid: Grid, values: ArrayLike, name: str) -> NDArray[np.intp]:
    arr = np.atleast_1d(np.asarray(values))
    if arr.ndim != 1:
        raise ValueError(f"{name} must be a 1-D sequence of cell indices, got shape {arr.shape}")
    idx = grid.check_cells(arr)
    blocked = idx[~grid.free[idx]]
    if blocked.size:
        raise ValueError(f"{name} contains blocked cells {blocked[:5].tolist()}")
    return idx


@dataclass(frozen=True, eq=False)
class AreaRequest:
    """One area's planning problem for the team (validated on construction).

    Parameters
    ----------
    grid : Grid
        The world and its motion graph.
    starts, goals : array_like of int, shape (n,)
        Free cells s_k and t_k (the meeting cells) of each robot.
    area_cells : array_like of int
        The area's cells (blocked ones ignored): where waypoints are chosen.
    covariances : sequence of n arrays (N, N), optional
        Each robot's prior covariance over all N cells, measurement noise on the diagonal
        (exact mutual information). Exactly one of ``covariances`` and ``gains``.
    gains : sequence of n callables, optional
        Each robot's gain function (e.g. :class:`rmipp.planning.local_information.LocalGains`).
    sensed : sequence of n arrays of cells, optional
        Cells each robot has measured so far.
    alpha : float
        The paper planner's edge-cost inflation (>= 1); the other planners ignore it.
    budget : float or None
        The team's travel budget gamma per area in metres (paper eq. 10), None for none.
    time_limit : float or None
        Seconds each robot has to reach its goal (the time to the meeting), None for none.
    travel : TravelTime or None
        Turns a path into seconds; required with ``time_limit``.
    seed : int or numpy.random.SeedSequence or None
        Randomness of the planners that draw (``"random"``); the others ignore it.
    redundancy : int
        Robots per sensed region (>= 1; :mod:`rmipp.planning.redundancy`, beyond the paper).
        Only the paper planner squads its paths; the others refuse k > 1.
    """

    grid: Grid
    starts: ArrayLike
    goals: ArrayLike
    area_cells: ArrayLike
    covariances: Sequence[ArrayLike] | None = None
    gains: Sequence[GainFunction] | None = None
    sensed: Sequence[ArrayLike | None] | None = None
    alpha: float = 1.0
    budget: float | None = None
    time_limit: float | None = None
    travel: TravelTime | None = None
    seed: int | np.random.SeedSequence | None = None
    redundancy: int = 1
    graph: MotionGraph = field(init=False, repr=False)

    def __post_init__(self) -> None:
        grid = self.grid
        starts = _cells(grid, self.starts, "starts")
        goals = _cells(grid, self.goals, "goals")
        n = len(starts)
        if len(goals) != n or n == 0:
            raise ValueError(
                f"starts and goals must list the same n >= 1 robots, got {n} and {len(goals)}"
            )
        area = grid.free_cells(np.unique(np.asarray(self.area_cells).reshape(-1)))
        if area.size == 0:
            raise ValueError("area_cells holds no free cell to explore")
        if (self.covariances is None) == (self.gains is None):
            raise ValueError("an area request needs exactly one of covariances and gains")
        model = self.covariances if self.gains is None else self.gains
        if len(model) != n:
            name = "covariances" if self.gains is None else "gains"
            raise ValueError(f"{name} must hold one entry per robot ({n}), got {len(model)}")
        if self.sensed is not None and len(self.sensed) != n:
            raise ValueError(
                f"sensed must hold one cell list per robot ({n}), got {len(self.sensed)}"
            )
        for name, value in (("budget", self.budget), ("time_limit", self.time_limit)):
            if value is not None and (not math.isfinite(float(value)) or float(value) < 0):
                raise ValueError(f"{name} must be a finite number >= 0 or None, got {value!r}")
        if int(self.redundancy) != self.redundancy or self.redundancy < 1:
            raise ValueError(f"redundancy must be an integer >= 1, got {self.redundancy!r}")
        if self.time_limit is not None and self.travel is None:
            raise ValueError("time_limit needs a travel model (TravelTime) to time the paths")
        object.__setattr__(self, "starts", starts)
        object.__setattr__(self, "goals", goals)
        object.__setattr__(self, "area_cells", area)
        object.__setattr__(self, "graph", motion_graph(grid))
        for k in range(n):
            if not math.isfinite(self.graph.distance(int(starts[k]), int(goals[k]))):
                raise ValueError(
                    f"robot {k}'s goal cell {int(goals[k])} cannot be reached from its start "
                    f"cell {int(starts[k])}"
                )

    @property
    def n(self) -> int:
        """Number of robots."""
        return len(self.starts)

    def own_sensed(self, k: int) -> NDArray[np.intp]:
        """Cells robot ``k`` has measured (validated, duplicates kept)."""
        if self.sensed is None or self.sensed[k] is None:
            return np.empty(0, np.intp)
        return self.grid.check_cells(np.asarray(self.sensed[k]).reshape(-1))

    def shortest(self) -> NDArray[np.float64]:
        """Each robot's shortest start-to-goal length d(s_k, t_k) in metres."""
        return np.array([self.graph.distance(int(s), int(t))
                         for s, t in zip(self.starts, self.goals, strict=True)])

    def check_budgets(self) -> None:
        """Refuse budgets that no plan can meet (a ValueError naming the numbers).

        The team budget must cover the sum of the shortest start-to-goal lengths (paper eq.
        10); each robot's time limit must cover its shortest path driven straight at the
        travel model's speed (the bound the scenario check applies). A limit between that and
        the model's estimate of the shortest path (turns, corners, start) is not refused: no
        waypoint fits and the robot drives its shortest path.
        """
        shortest = self.shortest()
        if self.budget is not None and shortest.sum() > self.budget * (1 + 1e-12):
            raise ValueError(
                f"budget {self.budget:g} m is below {shortest.sum():g} m, the sum of the "
                "robots' shortest start-to-goal lengths"
            )
        if self.time_limit is not None:
            for k in range(self.n):
                need = shortest[k] / self.travel.speed
                if need > self.time_limit * (1 + 1e-12):
                    raise ValueError(
                        f"time_limit {self.time_limit:g} s is below the {need:.4g} s robot {k} "
                        f"needs for its shortest path ({shortest[k]:.4g} m) at "
                        f"{self.travel.speed:g} m/s"
                    )

    def seconds(self, cells: ArrayLike) -> float:
        """Estimated driving time of a path of cells (0 without a travel model)."""
        if self.travel is None:
            return 0.0
        return self.travel.seconds(self.grid.centres[np.asarray(cells, dtype=np.intp)])

    def allowance(self, k: int, spent: float) -> float:
        """Metres robot ``k`` may drive, the robots before it having driven ``spent``.

        Its shortest length plus an equal share of the team budget's slack plus what the
        robots before it left unused; infinite without a team budget.
        """
        if self.budget is None:
            return math.inf
        shortest = self.shortest()
        slack = (self.budget - shortest.sum()) / self.n
        planned_before = shortest[:k].sum() + k * slack
        return float(shortest[k] + slack + (planned_before - spent))

    def fits(self, k: int, cells: ArrayLike, spent: float) -> bool:
        """Whether robot ``k``'s path ``cells`` keeps to its allowance and its time limit."""
        length = path_length(self.grid, cells)
        tol = 1e-9 * max(1.0, length)
        if length > self.allowance(k, spent) + tol:
            return False
        return self.time_limit is None or self.seconds(cells) <= self.time_limit + 1e-9


def path_length(grid: Grid, cells: ArrayLike) -> float:
    """Euclidean length (m) of a path of cells, consecutive repeats counting zero."""
    pts = grid.centres[np.asarray(cells, dtype=np.intp).reshape(-1)]
    if len(pts) < 2:
        return 0.0
    return float(np.hypot(*np.diff(pts, axis=0).T).sum())


@dataclass(frozen=True, eq=False)
class AreaPlan(RobotPlans):
    """Result of an area planner: one plan per robot in planning order.

    Attributes
    ----------
    robots : tuple of RobotPlan
        ``cells`` run from the start to the goal; ``q`` is the waypoint of highest gain (None
        for a direct path) and ``gain`` the information of the whole path in nats where the
        planner measures it (nan otherwise).
    planner : str
        The registered name of the planner.
    waypoints : tuple of ndarray of int
        Each robot's chosen waypoints in visiting order, start and goal excluded.
    """

    robots: tuple[RobotPlan, ...]
    planner: str
    waypoints: tuple[NDArray[np.intp], ...] = ()

