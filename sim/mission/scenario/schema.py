"""The complete :class:`Scenario`: the top-level keys and one dataclass per table."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rmipp.sim.mission.scenario.checks import (
    _Int,
    _Name,
    _Text,
)
from rmipp.sim.mission.scenario.comms import RadioConfig, SurveyConfig
from rmipp.sim.mission.scenario.faults import FaultsConfig
from rmipp.sim.mission.scenario.fusion import FusionConfig
from rmipp.sim.mission.scenario.motion import LocalizationConfig, MotionConfig
from rmipp.sim.mission.scenario.planning import ConsensusConfig, PlanningConfig
from rmipp.sim.mission.scenario.recording import RecordingConfig
from rmipp.sim.mission.scenario.sensing import FieldConfig, KnowledgeConfig
from rmipp.sim.mission.scenario.team import AttackConfig, TeamConfig
from rmipp.sim.mission.scenario.world import (
    WorldConfig,
    _blocked,
    _cell_centres,
    _grid,
)

#: The top-level tables, in file order, with their dataclasses.
_TABLES: dict[str, type] = {
    "world": WorldConfig,
    "team": TeamConfig,
    "attack": AttackConfig,
    "field": FieldConfig,
    "knowledge": KnowledgeConfig,
    "planning": PlanningConfig,
    "consensus": ConsensusConfig,
    "motion": MotionConfig,
    "localization": LocalizationConfig,
    "radio": RadioConfig,
    "survey": SurveyConfig,
    "recording": RecordingConfig,
    "faults": FaultsConfig,
    "fusion": FusionConfig,
}

_TOP_KEYS: dict[str, Any] = {"name": _Name(), "description": _Text(), "seed": _Int(0)}


@dataclass(frozen=True, slots=True)
class Scenario:
    """A complete, validated scenario.

    Attributes
    ----------
    name : str
        Default: the file's stem.
    description : str
        Free text. Default empty.
    seed : int
        Base seed (>= 0) of every random stream of the mission. Default 0.
    world, team, attack, field, knowledge, planning, consensus, motion, localization, radio,
    survey, recording, faults, fusion
        One dataclass per table (see each).
    source : str
        The file the scenario came from (not compared, not written back).
    """

    name: str = "scenario"
    description: str = ""
    seed: int = 0
    world: WorldConfig = dataclasses.field(default_factory=WorldConfig)
    team: TeamConfig = dataclasses.field(default_factory=TeamConfig)
    attack: AttackConfig = dataclasses.field(default_factory=AttackConfig)
    field: FieldConfig = dataclasses.field(default_factory=FieldConfig)
    knowledge: KnowledgeConfig = dataclasses.field(default_factory=KnowledgeConfig)
    planning: PlanningConfig = dataclasses.field(default_factory=PlanningConfig)
    consensus: ConsensusConfig = dataclasses.field(default_factory=ConsensusConfig)
    motion: MotionConfig = dataclasses.field(default_factory=MotionConfig)
    localization: LocalizationConfig = dataclasses.field(default_factory=LocalizationConfig)
    radio: RadioConfig = dataclasses.field(default_factory=RadioConfig)
    survey: SurveyConfig = dataclasses.field(default_factory=SurveyConfig)
    recording: RecordingConfig = dataclasses.field(default_factory=RecordingConfig)
    faults: FaultsConfig = dataclasses.field(default_factory=FaultsConfig)
    fusion: FusionConfig = dataclasses.field(default_factory=FusionConfig)
    source: str = dataclasses.field(default="<string>", compare=False)

    @property
    def attackers(self) -> tuple[int, ...]:
        """Indices of the compromised robots."""
        return self.attack.robots

    @property
    def robustness(self) -> tuple[int, int]:
        """The meeting target ``(F + 1, F + 1)`` (LeBlanc 2013, Thm. 6)."""
        f = self.consensus.F
        return (f + 1, f + 1)

    def cell_centres(self) -> NDArray[np.float64]:
        """``(ny, nx, 2)`` array of cell centres; cell (row j, column i) spans
        ``[i c, (i+1) c] x [j c, (j+1) c]``."""
        return _cell_centres(self.world)

    def blocked(self) -> NDArray[np.bool_]:
        """``(ny, nx)`` occupancy: True where a cell centre is within clearance of a box."""
        return _blocked(self.world)

    def grid(self) -> Any:
        """The :class:`planning.grid.Grid` of the world, obstacles rasterised with clearance."""
        return _grid(self.world)
