"""The final goals of ``team.goals = "robust"``: chosen offline by the probability of resilience.

With ``"robust"`` the scenario's goal positions are not known when the file is read: they
follow from the communication GPs (paper III-B, eq. 7), which belong to the world. A mission
chooses them once per world, as it chooses the meeting subareas (Algorithm 1, lines 5-7), with
:func:`rmipp.planning.goal_placement.place_goals` over the free cells of the last area that the
starts reach, seeded by the K random placements of each of its ``planning.subareas`` subareas;
:func:`resolve_goals` writes them into the run's copy of the scenario, so that every stage reads
``team.goal_positions`` as for fixed goals. Scenarios with fixed goals are returned unchanged.
"""

from __future__ import annotations

import copy
import dataclasses

import numpy as np

from rmipp.planning.goal_placement import GoalPlacement, place_goals
from rmipp.planning.grid import Grid
from rmipp.sim.mission.cache import offline, world_key
from rmipp.sim.mission.scenario import Scenario
from rmipp.sim.physics.comms import CommunicationMap

__all__ = ["goal_placement", "goal_placement_key", "resolve_goals"]


def goal_placement_key(scenario: Scenario) -> str:
    """The in-process cache key of the goal placement: what it depends on."""
    return world_key(scenario, "world", "team", "radio", "survey", "planning",
                     extra=(scenario.consensus.F,))


def goal_placement(scenario: Scenario, grid: Grid, comm: CommunicationMap) -> GoalPlacement:
    """The goal cells of highest P_r in the last area (built once per world and process)."""
    sc = scenario
    pl = sc.planning

    def build() -> GoalPlacement:
        last = grid.areas(pl.areas)[-1]
        starts = grid.index_of(np.asarray(sc.team.start_positions, dtype=float))
        reach = grid.reachable(starts)
        candidates = last[grid.free[last] & reach[last]]
        r, s = sc.robustness
        return place_goals(
            grid, comm.link_probability, candidates, n=sc.team.n, r=r, s=s,
            blocks=grid.subareas(last, pl.subareas), samples=pl.meeting_samples,
            entropy=sc.seed, area=pl.areas - 1, method=pl.probability_method,
            probability_options={"samples": pl.probability_samples},
        )

    placement: GoalPlacement = offline("goals", goal_placement_key(sc), build)
    return placement


def resolve_goals(scenario: Scenario, grid: Grid, comm: CommunicationMap) -> Scenario:
    """``scenario`` with ``team.goal_positions`` set to the chosen cells' centres when
    ``team.goals = "robust"``; unchanged otherwise."""
    team = scenario.team
    if not team.robust_goals or team.goal_positions:
        return scenario
    placement = goal_placement(scenario, grid, comm)
    centres = grid.centres[placement.cells]
    goals = tuple((float(x), float(y)) for x, y in centres)
    resolved = copy.copy(scenario)
    # frozen: set on the copy, as the validator sets the resolved positions (scenario.schema)
    object.__setattr__(resolved, "team", dataclasses.replace(team, goal_positions=goals))
    return resolved
