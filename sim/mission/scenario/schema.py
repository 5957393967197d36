"""The complete :class:`Scenario`: the top-level keys, one table per group, the checks across
them as a model validator."""

import dataclasses
from typing import TYPE_CHECKING, Any

from pydantic import ValidationInfo, model_validator
from pydantic_core import InitErrorDetails, PydanticCustomError, ValidationError

from rmipp.sim.mission.scenario.comms import RadioConfig, SurveyConfig
from rmipp.sim.mission.scenario.faults import FaultsConfig
from rmipp.sim.mission.scenario.fusion import FusionConfig
from rmipp.sim.mission.scenario.motion import LocalizationConfig, MotionConfig
from rmipp.sim.mission.scenario.planning import ConsensusConfig, PlanningConfig
from rmipp.sim.mission.scenario.recording import RecordingConfig
from rmipp.sim.mission.scenario.sensing import FieldConfig, KnowledgeConfig
from rmipp.sim.mission.scenario.team import AttackConfig, TeamConfig
from rmipp.sim.mission.scenario.values import (
    derived,
    free_text,
    integer,
    scenario_name,
    table,
)
from rmipp.sim.mission.scenario.world import WorldConfig

if TYPE_CHECKING:
    import numpy as np
    from numpy.typing import NDArray

#: The error type of a problem found across keys (its message is complete, like
#: :data:`~rmipp.sim.mission.scenario.values.PROBLEM`).
CROSS = "scenario_cross"

#: The context key that asks :class:`Scenario` for the checks across keys; its value is the
#: collection of dotted keys that are invalid in the file (see :class:`Findings`).
CHECK = "check_across_keys"


def _table(cls: type) -> Any:
    return dataclasses.field(default_factory=cls)


@table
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
        One table per group (see each).
    source : str
        The file the scenario came from (not compared, not written back).

    Notes
    -----
    Constructing a Scenario in Python validates every key's type and range; the checks across
    keys (:mod:`.consistency`) and the resolved start and goal positions come with
    :func:`~rmipp.sim.mission.scenario.parse_scenario` and its callers, which ask for them.
    """

    name: scenario_name = "scenario"
    description: free_text = ""
    seed: integer(0) = 0
    world: WorldConfig = _table(WorldConfig)
    team: TeamConfig = _table(TeamConfig)
    attack: AttackConfig = _table(AttackConfig)
    field: FieldConfig = _table(FieldConfig)
    knowledge: KnowledgeConfig = _table(KnowledgeConfig)
    planning: PlanningConfig = _table(PlanningConfig)
    consensus: ConsensusConfig = _table(ConsensusConfig)
    motion: MotionConfig = _table(MotionConfig)
    localization: LocalizationConfig = _table(LocalizationConfig)
    radio: RadioConfig = _table(RadioConfig)
    survey: SurveyConfig = _table(SurveyConfig)
    recording: RecordingConfig = _table(RecordingConfig)
    faults: FaultsConfig = _table(FaultsConfig)
    fusion: FusionConfig = _table(FusionConfig)
    source: str = derived("<string>", compare=False)

    @model_validator(mode="after")
    def _consistent(self, info: ValidationInfo) -> "Scenario":
        """The checks across keys (on request, see :data:`CHECK`); then the resolved
        positions."""
        context = info.context or {}
        if CHECK not in context:
            return self
        from rmipp.sim.mission.scenario.consistency import Findings, check_settings, check_world
        from rmipp.sim.mission.scenario.generated import expand_generator
        from rmipp.sim.mission.scenario.injection import check_injection
        from rmipp.sim.mission.scenario.raster import check_raster

        found = Findings(invalid=context[CHECK])
        expand_generator(self, found)  # [world] generator: the obstacles drawn from its seed
        check_raster(self, found)  # [field] source = "raster": the file and its window
        check_injection(self, found)  # [attack] shape = "smooth": its keys
        check_settings(self, found)
        resolved = check_world(self, found)
        if found.problems:
            raise ValidationError.from_exception_data("Scenario", [
                InitErrorDetails(type=PydanticCustomError(CROSS, "{message}", {"message": m}),
                                 loc=(key,), input=None)
                for key, m in found.problems])
        if resolved is not None:
            team = dataclasses.replace(self.team, start_positions=resolved[0],
                                       goal_positions=resolved[1])
            object.__setattr__(self, "team", team)  # frozen: set once, while validating
        return self

    @property
    def attackers(self) -> tuple[int, ...]:
        """Indices of the compromised robots."""
        return self.attack.robots

    @property
    def robustness(self) -> tuple[int, int]:
        """The meeting target ``(F + 1, F + 1)`` (LeBlanc 2013, Thm. 6)."""
        f = self.consensus.F
        return (f + 1, f + 1)

    def cell_centres(self) -> "NDArray[np.float64]":
        """``(ny, nx, 2)`` array of cell centres; cell (row j, column i) spans
        ``[i c, (i+1) c] x [j c, (j+1) c]``."""
        from rmipp.sim.mission.scenario.occupancy import cell_centres

        return cell_centres(self.world)

    def blocked(self) -> "NDArray[np.bool_]":
        """``(ny, nx)`` occupancy: True where a cell centre is within clearance of a box."""
        from rmipp.sim.mission.scenario.occupancy import blocked_cells

        return blocked_cells(self.world)

    def grid(self) -> Any:
        """The :class:`planning.grid.Grid` of the world, obstacles rasterised with clearance."""
        from rmipp.sim.mission.scenario.occupancy import make_grid

        return make_grid(self.world)


#: The tables of the file, in file order, with their classes.
TABLES: dict[str, type] = {
    f.name: f.default_factory for f in dataclasses.fields(Scenario)  # type: ignore[misc]
    if f.default_factory is not dataclasses.MISSING
}

