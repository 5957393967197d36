"""The ``[radio]`` and ``[survey]`` tables: the radio model and the pre-mission survey."""

from __future__ import annotations

from dataclasses import dataclass, field

from rmipp.sim.mission.scenario.checks import (
    _Bool,
    _Int,
    _meta,
    _Real,
)


@dataclass(frozen=True, slots=True)
class RadioConfig:
    """The ``[radio]`` table: the multi-wall log-distance model (COST 231).

    Received power at distance d through w obstacles:
    ``tx_power - path_loss_d0 - 10 exponent log10(d / d0) - w wall_loss + X``,
    ``X ~ N(0, shadowing_std^2)``; a packet gets through when it is at least ``sensitivity``.
    The defaults (those of :class:`sim.comms.RadioModel`) give a link probability of 0.99 at
    5 m, 0.5 at 10 m, 0.09 at 15 m and 0.01 at 20 m in free space; each obstacle in the way
    costs 6 dB.

    Attributes
    ----------
    tx_power : float
        Transmit power, dBm. Default 0.
    path_loss_d0 : float
        Path loss at the reference distance, dB. Default 40.
    d0 : float
        Reference distance, metres (> 0). Default 1.
    exponent : float
        Path-loss exponent (> 0). Default 3.0.
    wall_loss : float
        Loss per obstacle crossed, dB (>= 0). Default 6.
    shadowing_std : float
        Log-normal shadowing standard deviation, dB (>= 0). Default 4.
    sensitivity : float
        Receiver sensitivity, dBm (at most tx_power - path_loss_d0). Default -70.
    """

    tx_power: float = field(default=0.0, metadata=_meta(_Real()))
    path_loss_d0: float = field(default=40.0, metadata=_meta(_Real()))
    d0: float = field(default=1.0, metadata=_meta(_Real(0.0, lo_open=True)))
    exponent: float = field(default=3.0, metadata=_meta(_Real(0.0, lo_open=True)))
    wall_loss: float = field(default=6.0, metadata=_meta(_Real(0.0)))
    shadowing_std: float = field(default=4.0, metadata=_meta(_Real(0.0)))
    sensitivity: float = field(default=-70.0, metadata=_meta(_Real()))


@dataclass(frozen=True, slots=True)
class SurveyConfig:
    """The ``[survey]`` table: the pre-mission survey that trains the communication GPs.

    Attributes
    ----------
    pilot_samples : int
        Partner locations sampled per location (>= 1). Default 40.
    pings : int
        Packets sent per sampled pair (>= 1). Default 8.
    cache : bool
        Reuse a survey computed earlier for the same world and radio. Default true.
    """

    pilot_samples: int = field(default=40, metadata=_meta(_Int(1)))
    pings: int = field(default=8, metadata=_meta(_Int(1)))
    cache: bool = field(default=True, metadata=_meta(_Bool()))
