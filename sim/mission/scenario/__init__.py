"""Scenario files: TOML in, frozen dataclasses out, validated strictly.

A scenario file describes one mission of the paper's simulation study (Wehbe & Williams,
"Probabilistically Resilient Multi-Robot Informative Path Planning", Section IV): the world and its
obstacles, the team and its compromised robots, the unknown field, the robots' initial knowledge,
the planner (areas, subareas, meeting selection), the consensus rule, the motion and localisation
models, the radio and the recording. Every table and every key is optional; the defaults (listed
in each dataclass's docstring) give the paper's 25 m x 25 m world of 625 one-metre cells, three
areas of ten subareas, four robots, one attacker and resilient (W-MSR) consensus.

Loading is strict, on pydantic v2 models (frozen pydantic dataclasses, unknown keys forbidden,
strict scalars). Unknown keys (with a "did you mean" suggestion), wrong types (an integer is
accepted where a float is expected; a boolean is never a number, a number never a boolean),
out-of-range values and inconsistent combinations (a start inside an obstacle, more attackers
than the robustness target tolerates, a meeting subarea too small for the team, ...) are all
collected and reported together in one :class:`ScenarioError`, each problem naming the dotted
key (``radio.shadowing_std``) and what was expected.

Units are metres, seconds, radians and decibels throughout.

The package has one module per concept:

- :mod:`.values`: the value types of the keys (a number in a range, a choice, a vector, ...)
  as annotated pydantic types, with the words the messages use;
- one module per group of tables, each table a frozen pydantic dataclass: :mod:`.world` (with
  the occupancy grid), :mod:`.team` (team and attack), :mod:`.sensing` (field and knowledge),
  :mod:`.planning` (planning and consensus), :mod:`.motion` (motion and localization),
  :mod:`.comms` (radio and survey), :mod:`.recording`, :mod:`.faults`, :mod:`.fusion` (map
  fusion, beyond the paper);
- :mod:`.schema`: the :class:`Scenario` that holds them, whose model validator runs
  :mod:`.consistency`, the checks across keys (with :mod:`.feasibility`: memory, reachability,
  time per area);
- :mod:`.formatting`: pydantic's errors as problem lines; :mod:`.errors`: :class:`ScenarioError`;
- :mod:`.loading`: files and mappings in, overrides, the scenario back to plain data;
- :mod:`.workload`: the predicted computing time, reported, never a reason to refuse unless a
  limit is asked for.

Adding a key is one line in its table's class (``redundancy: integer(1) = 1``) and one entry in
its docstring; a check across keys is a few lines in :mod:`.consistency`.
"""

from __future__ import annotations

from rmipp.sim.mission.scenario.comms import RadioConfig, SurveyConfig
from rmipp.sim.mission.scenario.errors import ScenarioError
from rmipp.sim.mission.scenario.faults import Blackout, FaultsConfig, RobotFailure, StuckRobot
from rmipp.sim.mission.scenario.fusion import FusionConfig
from rmipp.sim.mission.scenario.loading import (
    list_scenarios,
    load_scenario,
    parse_scenario,
    scenario_to_dict,
    with_overrides,
)
from rmipp.sim.mission.scenario.motion import LocalizationConfig, MotionConfig
from rmipp.sim.mission.scenario.planning import ConsensusConfig, PlanningConfig
from rmipp.sim.mission.scenario.recording import RecordingConfig
from rmipp.sim.mission.scenario.schema import Scenario
from rmipp.sim.mission.scenario.sensing import FieldConfig, KnowledgeConfig
from rmipp.sim.mission.scenario.team import AttackConfig, TeamConfig
from rmipp.sim.mission.scenario.world import Obstacle, WorldConfig

__all__ = [
    "AttackConfig",
    "Blackout",
    "ConsensusConfig",
    "FaultsConfig",
    "FieldConfig",
    "FusionConfig",
    "KnowledgeConfig",
    "LocalizationConfig",
    "MotionConfig",
    "Obstacle",
    "PlanningConfig",
    "RadioConfig",
    "RecordingConfig",
    "RobotFailure",
    "Scenario",
    "ScenarioError",
    "StuckRobot",
    "SurveyConfig",
    "TeamConfig",
    "WorldConfig",
    "list_scenarios",
    "load_scenario",
    "parse_scenario",
    "scenario_to_dict",
    "with_overrides",
]
