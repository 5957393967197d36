"""The ``[recording]`` table: what the rerun recording holds."""

from __future__ import annotations

from dataclasses import dataclass, field

from rmipp.sim.mission.scenario.checks import (
    _Bool,
    _meta,
    _Real,
)


@dataclass(frozen=True, slots=True)
class RecordingConfig:
    """The ``[recording]`` table: what the rerun recording holds.

    Attributes
    ----------
    enabled : bool
        Write a recording. Default true.
    pose_rate : float
        Rate at which poses are logged, Hz (> 0). Default 5.
    maps_every_area : bool
        Log the robots' GP maps at the end of every area. Default true.
    map_resolution : float
        Spacing of the logged map images, metres (> 0). Default 0.5.
    """

    enabled: bool = field(default=True, metadata=_meta(_Bool()))
    pose_rate: float = field(default=5.0, metadata=_meta(_Real(0.0, lo_open=True)))
    maps_every_area: bool = field(default=True, metadata=_meta(_Bool()))
    map_resolution: float = field(default=0.5, metadata=_meta(_Real(0.0, lo_open=True)))
