"""The ``[faults]`` table: faults injected into a mission, to test that it survives them.

Three kinds (issue: a mission must complete with robots lost or cut off):

- ``[[faults.failures]]``: robot ``robot`` fails at simulated time ``time`` (seconds): it stops
  where it is and its radio goes silent for the rest of the mission;
- ``[[faults.blackouts]]``: at meeting ``meeting`` (the area index; the last area's meeting is
  the final one at the goals) the first ``rounds`` communication rounds carry no message;
- ``[[faults.stuck]]``: robot ``robot`` cannot move during area ``area`` (caught behind an
  obstacle, wheels jammed); it stays where the area began and its radio keeps working.

The table is omitted from :func:`scenario_to_dict` when it holds no fault, so that scenarios
without faults are written exactly as before.
"""

from rmipp.sim.mission.scenario.values import entries, integer, real, table


@table
class RobotFailure:
    """One ``[[faults.failures]]`` entry: ``robot`` fails at ``time`` (s, >= 0)."""

    robot: integer(0)
    time: real(0.0)


@table
class Blackout:
    """One ``[[faults.blackouts]]`` entry: no message in the first ``rounds`` (>= 1) rounds of
    meeting ``meeting`` (an area index)."""

    meeting: integer(0)
    rounds: integer(1)


@table
class StuckRobot:
    """One ``[[faults.stuck]]`` entry: ``robot`` cannot move during area ``area``."""

    robot: integer(0)
    area: integer(0)


@table
class FaultsConfig:
    """The ``[faults]`` table (default: no fault).

    Attributes
    ----------
    failures : tuple of RobotFailure
        Robots that fail for good (at most one entry per robot).
    blackouts : tuple of Blackout
        Radio blackouts at meetings (at most one entry per meeting).
    stuck : tuple of StuckRobot
        Robots that cannot move during an area.
    """

    failures: entries(RobotFailure, "entry", "faults.failures") = ()
    blackouts: entries(Blackout, "entry", "faults.blackouts") = ()
    stuck: entries(StuckRobot, "entry", "faults.stuck") = ()

    @property
    def any(self) -> bool:
        """True when the table holds at least one fault."""
        return bool(self.failures or self.blackouts or self.stuck)
