"""What a scenario's meetings can hope for, before any mission: a cheap upper bound of P_r.

``rmipp validate`` warns when a meeting can hardly ever be robust: a planned meeting whose best
candidate placement, or a final meeting at fixed goals, has a probability of (F+1, F+1)-robust
communication near zero (the mission then runs out its ``consensus.max_rounds`` rounds and
proceeds on a graph that is not robust). Validation must stay fast and start neither the
physics engine nor the communication GPs' survey, so the prediction here differs from the
mission's in two stated ways:

* links come from the true radio (:class:`rmipp.sim.physics.radio.RadioModel`, COST 231
  multi-wall, the walls counted in numpy by :func:`rmipp.sim.physics.crossings.count_crossings`)
  instead of the communication GPs that learn it (paper eq. 7; their mean absolute error, which
  ``rmipp run`` prints, is a few hundredths);
* ``P_r`` (eq. 6) is bounded from above by the probability of its degree test
  (:func:`rmipp.resilience.degree_bound.degree_bound`), exact and microseconds at any n, instead
  of being computed (a diagram or Monte Carlo: seconds for big teams).

A warning therefore holds for the true radio by construction: the meeting's best P_r is at
most the value named. The candidate placements are those the mission scores: the K random
placements of every feasible subarea (:func:`rmipp.planning.meetings.prepare_subarea`, same
streams as the meeting plan), and for the final meeting the goal positions, or with
``team.goals = "robust"`` the seed placements of the goal search (which only improves on them).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from rmipp.planning.grid import Grid
from rmipp.planning.meetings import prepare_subarea
from rmipp.resilience.degree_bound import degree_bound
from rmipp.sim.mission.scenario import Scenario
from rmipp.sim.physics.crossings import count_crossings
from rmipp.sim.physics.radio import RadioModel
from rmipp.sim.physics.world import DEFAULT_RAY_HEIGHT

__all__ = ["WARN_BELOW", "MeetingOutlook", "link_stack", "meeting_outlook", "outlook_warnings",
           "radio_model"]

#: A meeting whose best P_r is at most this is "near zero": robust in fewer than 1 in 20
#: attempts of a round, so that the 30 rounds of the default cap often end without a robust
#: union (the union of independent rounds helps only where the links are merely unreliable,
#: not where walls leave a robot without r reliable in-neighbours).
WARN_BELOW = 0.05

_SQRT2 = math.sqrt(2.0)
_erfc = np.frompyfunc(math.erfc, 1, 1)


def radio_model(scenario: Scenario) -> RadioModel:
    """The true radio of the scenario's ``[radio]`` table (COST 231 multi-wall model)."""
    r = scenario.radio
    return RadioModel(
        tx_power_dbm=r.tx_power,
        sensitivity_dbm=r.sensitivity,
        reference_loss_db=r.path_loss_d0,
        reference_distance=r.d0,
        path_loss_exponent=r.exponent,
        wall_loss_db=r.wall_loss,
        shadowing_std_db=max(r.shadowing_std, 1e-6),
    )


@dataclass(frozen=True)
class MeetingOutlook:
    """The bound of one meeting.

    Attributes
    ----------
    meeting : its index in a mission's meetings (the last is the final one at the goals).
    final : whether it is the final meeting.
    bound : the largest degree bound (>= P_r) over its candidate placements.
    placements : how many candidate placements were bounded.
    where : the candidates, in words.
    """

    meeting: int
    final: bool
    bound: float
    placements: int
    where: str

    def describe(self, r: int, s: int) -> str:
        """``meeting 2 (final, at the goals): ...`` (the warning line's text)."""
        what = "final, at the goals" if self.final else f"end of area {self.meeting}"
        best = "best " if self.placements > 1 else ""
        return (f"meeting {self.meeting} ({what}): {best}P_r of ({r}, {s})-robust communication "
                f"is at most {self.bound:.3g} (below {WARN_BELOW:g}) {self.where}; predicted "
                f"from the radio model with the degree bound")


def link_stack(scenario: Scenario, centres: NDArray[np.float64]) -> NDArray[np.float64]:
    """``P[k, u, v]``: the true radio's link probabilities of placements ``centres`` (M, n, 2).

    ``Phi(margin / sigma)`` of :meth:`RadioModel.success_probability`, with the normal CDF
    from :func:`math.erfc` (no scipy) and the walls counted in numpy.
    """
    radio = radio_model(scenario)
    m, n, _ = centres.shape
    u, v = np.nonzero(~np.eye(n, dtype=bool))
    a = centres[:, u].reshape(-1, 2)
    b = centres[:, v].reshape(-1, 2)
    boxes = [o.to_box() for o in scenario.world.obstacles]
    walls = count_crossings(a, b, boxes, ray_height=DEFAULT_RAY_HEIGHT)
    z = radio.margin(np.linalg.norm(a - b, axis=1), walls) / radio.shadowing_std_db
    p = np.zeros((m, n, n))
    p[:, u, v] = (0.5 * _erfc(-z / _SQRT2).astype(float)).reshape(m, -1)
    return p


def _sampled(grid: Grid, blocks: list[NDArray[np.intp]], n: int, samples: int, seed: int,
             area: int) -> NDArray[np.intp]:
    """The K placements of every block that holds the team (the meeting plan's draws)."""
    out = []
    for j, cells in enumerate(blocks):
        if grid.free_cells(cells).size < n:
            continue  # never chosen (planning.meetings), and prepare_subarea would log it
        prepared = prepare_subarea(grid, cells, n=n, samples=samples, entropy=seed, area=area,
                                   subarea=j)
        out.append(np.asarray(prepared[1]))
    return np.concatenate(out) if out else np.zeros((0, n), np.intp)


def meeting_outlook(scenario: Scenario) -> list[MeetingOutlook]:
    """The bound of every meeting of a mission of ``scenario`` (module doc)."""
    sc, pl = scenario, scenario.planning
    grid = sc.grid()
    n, m, r = sc.team.n, pl.areas, sc.robustness[0]
    areas = grid.areas(m)
    out = []
    for a in range(m):
        final = a == m - 1
        if final and not sc.team.robust_goals:
            cells = grid.index_of(np.asarray(sc.team.goal_positions, dtype=float))[None]
            where = "at team.goal_positions"
        else:
            cells = _sampled(grid, grid.subareas(areas[a], pl.subareas), n, pl.meeting_samples,
                             sc.seed, a)
            where = ("over the seed placements of the goal search" if final
                     else "over the placements the meeting plan samples")
            where = f"{where} ({len(cells)})"
        if not len(cells):
            continue
        bounds = np.atleast_1d(degree_bound(link_stack(sc, grid.centres[cells]), r))
        out.append(MeetingOutlook(a, final, float(bounds.max()), len(cells), where))
    return out


def outlook_warnings(scenario: Scenario, threshold: float = WARN_BELOW) -> list[str]:
    """One line per meeting whose bound is below ``threshold`` (:data:`WARN_BELOW`)."""
    r, s = scenario.robustness
    return [o.describe(r, s) for o in meeting_outlook(scenario) if o.bound < threshold]
