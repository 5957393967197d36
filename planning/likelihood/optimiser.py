"""Projected Newton ascent in a box, every start advanced in lockstep.

Maximises a smooth function of a few variables (the log-hyperparameters of a GP) from several
starts at once. Every round evaluates the trial points of all the starts still running together
(one call of ``values``), so that the caller can batch the expensive part (the Cholesky
factorisations of a GP fit) and pays the optimiser's Python overhead once per round rather than
once per start and evaluation.

Each start takes projected Newton steps (Bertsekas 1982): a coordinate on a bound whose
gradient points out of the box is held fixed, the others take the Newton step on their block of
the Hessian. Where that block is not negative definite its eigenvalues are replaced by their
absolute values (floored), which keeps the step an ascent direction (the saddle-free Newton step
of Dauphin et al. 2014), and the step goes to the start's radius, as a trust-region step along a
direction of non-negative curvature would. Steps are capped by that radius (doubled after a step
it cut short, shrunk after a backtrack) and projected onto the box, and accepted by
an Armijo test along the projected path with backtracking by quadratic interpolation. A start
whose point comes within ``merge_radius`` of a better start's (running or converged) is dropped:
both would converge to the same optimum (and so is one near a start that has converged).

References
----------
D. P. Bertsekas, "Projected Newton methods for optimization problems with simple constraints",
SIAM J. Control Optim. 20(2):221-246, 1982.
Y. N. Dauphin et al., "Identifying and attacking the saddle point problem in high-dimensional
non-convex optimization", NeurIPS 2014.
J. Nocedal and S. J. Wright, *Numerical Optimization*, 2nd ed., Springer, 2006: section 3.5
(backtracking by interpolation).
"""

from __future__ import annotations

import enum
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["Outcome", "Status", "maximise_lockstep",
           "newton_direction", "projected_gradient"]

#: ``values(points (m, p)) -> (values (m,), handles)``; a value of -inf marks a point that
#: cannot be evaluated. ``derivatives(handle) -> (gradient (p,), hessian (p, p))``.
Values = Callable[[NDArray[np.float64]], tuple[NDArray[np.float64], Sequence[Any]]]
Derivatives = Callable[[Any], tuple[NDArray[np.float64], NDArray[np.float64]]]

_ARMIJO = 1e-4  # sufficient-increase constant of the line search
_BACKTRACK = (0.1, 0.5)  # bounds of the step reduction per rejected trial


class Status(enum.StrEnum):
    """How a start ended."""

    CONVERGED = "converged"
    """The projected gradient, or the increase the Newton model predicts, is negligible."""
    STALLED = "stalled"
    """The line search could not increase the function along a non-negligible gradient."""
    MERGED = "merged"
    """The start came within the merge radius of a better one and was dropped."""
    MAX_ROUNDS = "max_rounds"
    """Still running when the round limit was reached."""
    FAILED = "failed"
    """The function could not be evaluated at the start."""


@dataclass(frozen=True, eq=False)
class Outcome:
    """Where one start ended.

    Attributes
    ----------
    point : ndarray (p,)
    value : float
        The function there (-inf for a failed start).
    gradient : ndarray (p,)
        The gradient there (zeros for a failed start).
    status : Status
    steps : int
        Accepted steps.
    """

    point: NDArray[np.float64]
    value: float
    gradient: NDArray[np.float64]
    status: Status
    steps: int


def projected_gradient(point: NDArray[np.float64], gradient: NDArray[np.float64],
                       lower: NDArray[np.float64],
                       upper: NDArray[np.float64]) -> NDArray[np.float64]:
    """The gradient with the components that push out of the box at an active bound zeroed.

    For a maximisation: a coordinate on its lower bound with a negative gradient, or on its
    upper bound with a positive one. Zero exactly at a KKT point of the box-constrained problem.
    Works on one point (p,) or a stack (m, p).
    """
    blocked = ((point <= lower) & (gradient < 0.0)) | ((point >= upper) & (gradient > 0.0))
    return np.where(blocked, 0.0, gradient)


def _free(point: list[float], grad: list[float], lower: list[float],
          upper: list[float]) -> list[bool]:
    """Coordinates not held on a bound (:func:`projected_gradient`, on lists)."""
    return [not ((x <= lo and g < 0.0) or (x >= hi and g > 0.0))
            for x, g, lo, hi in zip(point, grad, lower, upper, strict=True)]


def newton_direction(point: list[float], grad: list[float], hess: list[list[float]],
                     lower: list[float], upper: list[float],
                     radius: float) -> tuple[list[float], float, bool]:
    """Projected (saddle-free) Newton direction of one start, at most ``radius`` long.

    Returns ``(direction, predicted increase, exact)``: ``exact`` is True where the free block
    of -H was positive definite (a true Newton step, kept if shorter than ``radius``); otherwise
    its eigenvalues are replaced by their absolute values (floored at 1e-10 of the largest) and
    the step goes to the radius. Coordinates held on a bound do not move.
    """
    free = _free(point, grad, lower, upper)
    idx = [i for i, f in enumerate(free) if f]
    direction = [0.0] * len(point)
    if not idx:
        return direction, 0.0, True
    block = np.array([[-hess[i][j] for j in idx] for i in idx])
    w, v = np.linalg.eigh(block)
    top = float(np.max(np.abs(w)))
    floor = 1e-10 * top + 1e-300
    exact = bool(w[0] > floor)
    g = np.array([grad[i] for i in idx])
    d = (v @ ((v.T @ g) / np.maximum(np.abs(w), floor))).tolist()
    predicted = 0.5 * sum(gi * di for gi, di in zip(g.tolist(), d, strict=True))
    longest = max(abs(di) for di in d)
    scale = 1.0 if exact and longest <= radius else radius / max(longest, 1e-300)
    for i, di in zip(idx, d, strict=True):
        direction[i] = di * scale
    return direction, predicted, exact


class _Start:
    """The state of one start: its point, value, derivatives and line search."""

    __slots__ = ("direction", "fresh", "grad", "hess", "point", "radius", "status", "step",
                 "steps", "value")

    def __init__(self, point: list[float], value: float, radius: float) -> None:
        self.point, self.value, self.radius = point, value, radius
        self.grad: list[float] = [0.0] * len(point)
        self.hess: list[list[float]] = []
        self.direction: list[float] = [0.0] * len(point)
        self.step = 1.0
        self.fresh = True  # at a new point: needs a direction
        self.steps = 0
        self.status: Status | None = None

    def trial(self, lower: list[float], upper: list[float]) -> list[float]:
        """The point ``step`` along the direction, projected onto the box."""
        return [min(hi, max(lo, x + self.step * d))
                for x, d, lo, hi in zip(self.point, self.direction, lower, upper, strict=True)]


def maximise_lockstep(
    starts: NDArray[np.float64],
    lower: NDArray[np.float64],
    upper: NDArray[np.float64],
    values: Values,
    derivatives: Derivatives,
    *,
    max_rounds: int = 100,
    max_step: float = 2.0,
    gtol: float = 1e-8,
    ftol: float = 1e-11,
    xtol: float = 1e-10,
    merge_radius: float = 1e-2,
    converged_radius: float = 5e-2,
) -> list[Outcome]:
    """Maximise from every row of ``starts`` inside ``[lower, upper]``, all starts in lockstep.

    Parameters
    ----------
    starts : ndarray (r, p)
        Starting points; clipped into the box.
    lower, upper : ndarray (p,)
        The box.
    values, derivatives
        See :data:`Values` and :data:`Derivatives`. ``values`` is called once per round with
        the trial points of every running start; ``derivatives`` once per accepted point.
    max_rounds : int
        Rounds of trial evaluations (accepted steps and backtracks together).
    max_step : float
        Largest change of any coordinate in one step. Each start keeps its own radius below
        it: doubled after an accepted step that the radius had cut short, twice the step taken
        after any other accepted step (so a start that had to backtrack does not try the same
        overlong step again).
    gtol, ftol : float
        A start has converged when its projected gradient is at most
        ``gtol * max(1, |f|)`` in every component, or when a true Newton step predicts an
        increase of at most ``ftol * max(1, |f|)``.
    xtol : float
        A line search whose step shrinks below this length ends the start (converged if its
        projected gradient is small by the same test with ``sqrt(gtol)``, else stalled).
    merge_radius : float
        Running starts whose points are this close in every coordinate are merged into the
        better one.
    converged_radius : float
        A running start this close to a start that has converged with a higher value is
        dropped: it is in the converged one's neighbourhood, where the Newton iterates converge
        to the same maximum.

    Returns
    -------
    list of Outcome
        One per start, in order.
    """
    lo = np.asarray(lower, dtype=float).tolist()
    hi = np.asarray(upper, dtype=float).tolist()
    first = np.clip(np.array(starts, dtype=float), lo, hi)
    value, handles = values(first)
    runs = [_Start(row, float(f), float(max_step)) for row, f in zip(first.tolist(), value,
                                                                     strict=True)]
    for run, handle in zip(runs, handles, strict=True):
        derived = _derive(derivatives, handle) if math.isfinite(run.value) else None
        if derived is None:
            run.status, run.value = Status.FAILED, -math.inf
        else:
            run.grad, run.hess = derived
    for _ in range(max_rounds):
        _merge(runs, merge_radius, converged_radius)
        for run in runs:
            if run.status is None and run.fresh:
                _new_direction(run, lo, hi, max_step, gtol, ftol)
        running = [run for run in runs if run.status is None]
        if not running:
            break
        trials = [run.trial(lo, hi) for run in running]
        trial_values, trial_handles = values(np.array(trials))
        for run, trial, f_new, handle in zip(running, trials, trial_values.tolist(),
                                             trial_handles, strict=True):
            _line_search_step(run, trial, f_new, handle, derivatives, max_step, gtol, xtol,
                              lo, hi)
    for a, run in enumerate(runs):  # starts that converged in the same round
        if run.status is Status.CONVERGED and any(
            other.status is Status.CONVERGED and _better(other, b, run, a)
            and _close(run, other, converged_radius) for b, other in enumerate(runs)
        ):
            run.status = Status.MERGED
    return [
        Outcome(np.array(run.point), run.value, np.array(run.grad),
                run.status if run.status is not None else Status.MAX_ROUNDS, run.steps)
        for run in runs
    ]


def _new_direction(run: _Start, lo: list[float], hi: list[float], max_step: float,
                   gtol: float, ftol: float) -> None:
    """Test a start at a new point for convergence, else give it a Newton direction."""
    run.fresh = False
    run.step = 1.0
    free = _free(run.point, run.grad, lo, hi)
    tol = max(1.0, abs(run.value))
    if max((abs(g) for g, f in zip(run.grad, free, strict=True) if f), default=0.0) <= gtol * tol:
        run.status = Status.CONVERGED
        return
    direction, predicted, exact = newton_direction(run.point, run.grad, run.hess, lo, hi,
                                                   run.radius)
    if exact and predicted <= ftol * tol:
        run.status = Status.CONVERGED
        return
    moved = [min(h, max(lw, x + d)) - x
             for x, d, lw, h in zip(run.point, direction, lo, hi, strict=True)]
    if sum(g * m for g, m in zip(run.grad, moved, strict=True)) <= 0.0:
        # The projection turned the step downhill: scaled projected gradient instead.
        direction = [g / max(abs(run.hess[i][i]), 1e-12) if f else 0.0
                     for i, (g, f) in enumerate(zip(run.grad, free, strict=True))]
        longest = max(max(abs(d) for d in direction), 1e-300)
        direction = [d * min(1.0, run.radius / longest) for d in direction]
    run.direction = direction


def _line_search_step(run: _Start, trial: list[float], f_new: float, handle: Any,
                      derivatives: Derivatives, max_step: float, gtol: float, xtol: float,
                      lo: list[float], hi: list[float]) -> None:
    """Accept ``trial`` by the Armijo test (and adapt the radius), or backtrack."""
    moved = [t - x for t, x in zip(trial, run.point, strict=True)]
    slope = sum(g * m for g, m in zip(run.grad, moved, strict=True))
    if math.isfinite(f_new) and slope > 0.0 and f_new >= run.value + _ARMIJO * slope:
        derived = _derive(derivatives, handle)
        if derived is not None:
            taken = max(abs(m) for m in moved)
            full = run.step == 1.0 and taken >= run.radius * (1.0 - 1e-12)
            run.radius = (min(max_step, 2.0 * run.radius) if full
                          else max(min(run.radius, 2.0 * taken), xtol))
            run.point, run.value = trial, f_new
            run.grad, run.hess = derived
            run.fresh = True
            run.steps += 1
            return
        f_new = -math.inf
    run.step *= _backtrack(run.value, f_new, slope)
    if slope <= 0.0 or run.step * max(abs(d) for d in run.direction) < xtol:
        free = _free(run.point, run.grad, lo, hi)
        pg = max((abs(g) for g, f in zip(run.grad, free, strict=True) if f), default=0.0)
        small = pg <= math.sqrt(gtol) * max(1.0, abs(run.value))
        run.status = Status.CONVERGED if small else Status.STALLED


def _derive(derivatives: Derivatives,
            handle: Any) -> tuple[list[float], list[list[float]]] | None:
    """``derivatives(handle)`` as lists, or None where they are not finite."""
    grad, hess = derivatives(handle)
    grad = np.asarray(grad, dtype=float)
    hess = np.asarray(hess, dtype=float)
    if not (np.all(np.isfinite(grad)) and np.all(np.isfinite(hess))):
        return None
    return grad.tolist(), hess.tolist()


def _backtrack(f0: float, f1: float, slope: float) -> float:
    """Step reduction after a rejected trial: the maximiser of the quadratic through f(0),
    f'(0) = slope and f(1) = f1, kept within :data:`_BACKTRACK`."""
    low, high = _BACKTRACK
    if not math.isfinite(f1) or slope <= 0.0:
        return low
    curvature = f1 - f0 - slope  # negative when the trial fell short of the linear model
    if curvature >= 0.0:
        return high
    return min(high, max(low, -slope / (2.0 * curvature)))


def _better(other: _Start, b: int, run: _Start, a: int) -> bool:
    """Whether start ``other`` (index b) ranks above ``run`` (index a): higher value, or the
    same value and a lower index."""
    return b != a and (other.value > run.value or (other.value == run.value and b < a))


def _close(run: _Start, other: _Start, radius: float) -> bool:
    return all(abs(x - z) <= radius for x, z in zip(run.point, other.point, strict=True))


def _merge(runs: list[_Start], radius: float, converged_radius: float) -> None:
    """Drop every running start within ``radius`` of a running start, or ``converged_radius``
    of a converged one, that ranks above it (:func:`_better`)."""
    for a, run in enumerate(runs):
        if run.status is not None:
            continue
        for b, other in enumerate(runs):
            if other.status not in (None, Status.CONVERGED) or not _better(other, b, run, a):
                continue
            if _close(run, other, radius if other.status is None else converged_radius):
                run.status = Status.MERGED
                break
