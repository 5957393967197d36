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

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from rmipp.sim.mission.scenario.checks import _INVALID, Report, _got, _Int, _meta, _Real
from rmipp.sim.mission.scenario.fields import _dump_fields, _parse_fields


@dataclass(frozen=True, slots=True)
class RobotFailure:
    """One ``[[faults.failures]]`` entry: ``robot`` fails at ``time`` (s, >= 0)."""

    robot: int = field(default=0, metadata=_meta(_Int(0)))
    time: float = field(default=0.0, metadata=_meta(_Real(0.0)))


@dataclass(frozen=True, slots=True)
class Blackout:
    """One ``[[faults.blackouts]]`` entry: no message in the first ``rounds`` (>= 1) rounds of
    meeting ``meeting`` (an area index)."""

    meeting: int = field(default=0, metadata=_meta(_Int(0)))
    rounds: int = field(default=1, metadata=_meta(_Int(1)))


@dataclass(frozen=True, slots=True)
class StuckRobot:
    """One ``[[faults.stuck]]`` entry: ``robot`` cannot move during area ``area``."""

    robot: int = field(default=0, metadata=_meta(_Int(0)))
    area: int = field(default=0, metadata=_meta(_Int(0)))


class _Entries:
    """An array of tables of one fault kind; every key of an entry is required."""

    def __init__(self, cls: type) -> None:
        self.cls = cls
        self.keys = [f.name for f in dataclasses.fields(cls)]

    def parse(self, value: Any, key: str, report: Report) -> Any:
        if not isinstance(value, list | tuple):
            report(key, f"expected an array of tables ([[{key}]]), {_got(value)}")
            return _INVALID
        out = []
        for i, raw in enumerate(value):
            where = f"{key}[{i}]"
            if not isinstance(raw, Mapping):
                report(where, f"expected a table with {', '.join(self.keys)}, {_got(raw)}")
                out.append(_INVALID)
                continue
            missing = [k for k in self.keys if k not in raw]
            for k in missing:
                report(f"{where}.{k}", f"missing: every entry needs {', '.join(self.keys)}")
            values = _parse_fields(self.cls, raw, where, report)
            ok = not missing and len(values) == len(self.keys)
            out.append(self.cls(**values) if ok else _INVALID)
        return _INVALID if any(o is _INVALID for o in out) else tuple(out)

    def dump(self, value: Any) -> Any:
        return [_dump_fields(o) for o in value]


@dataclass(frozen=True, slots=True)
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

    failures: tuple[RobotFailure, ...] = field(default=(), metadata=_meta(_Entries(RobotFailure)))
    blackouts: tuple[Blackout, ...] = field(default=(), metadata=_meta(_Entries(Blackout)))
    stuck: tuple[StuckRobot, ...] = field(default=(), metadata=_meta(_Entries(StuckRobot)))

    @property
    def any(self) -> bool:
        """True when the table holds at least one fault."""
        return bool(self.failures or self.blackouts or self.stuck)


def check_faults(
    faults: dict[str, Any], n: int | None, areas: int | None, report: Report
) -> None:
    """Cross-key checks: robots within the team, meetings and areas within the plan, no
    robot failing twice, no meeting blacked out twice."""
    for kind, attr in (("failures", "robot"), ("stuck", "robot")):
        for i, entry in enumerate(faults.get(kind, ())):
            r = getattr(entry, attr)
            if n is not None and r >= n:
                report(
                    f"faults.{kind}[{i}].robot",
                    f"robot index {r} is out of range for team.n = {n} (expected 0..{n - 1})",
                )
    for kind, attr in (("blackouts", "meeting"), ("stuck", "area")):
        for i, entry in enumerate(faults.get(kind, ())):
            a = getattr(entry, attr)
            if areas is not None and a >= areas:
                report(
                    f"faults.{kind}[{i}].{attr}",
                    f"{attr} {a} is out of range for planning.areas = {areas} (expected "
                    f"0..{areas - 1})",
                )
    for kind, attr in (("failures", "robot"), ("blackouts", "meeting")):
        seen: dict[int, int] = {}
        for i, entry in enumerate(faults.get(kind, ())):
            v = getattr(entry, attr)
            if v in seen:
                report(
                    f"faults.{kind}[{i}].{attr}",
                    f"{attr} {v} is already listed in faults.{kind}[{seen[v]}]; expected one "
                    f"entry per {attr}",
                )
            seen.setdefault(v, i)
