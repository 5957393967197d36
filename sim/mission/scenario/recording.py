"""The ``[recording]`` table: what the rerun recording holds."""

from rmipp.sim.mission.scenario.values import boolean, real, table


@table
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

    enabled: boolean = True
    pose_rate: real(0.0, lo_open=True) = 5.0
    maps_every_area: boolean = True
    map_resolution: real(0.0, lo_open=True) = 0.5
