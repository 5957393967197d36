"""The ``[radio]`` and ``[survey]`` tables: the radio model and the pre-mission survey."""

from rmipp.sim.mission.scenario.values import boolean, integer, real, table


@table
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

    tx_power: real() = 0.0
    path_loss_d0: real() = 40.0
    d0: real(0.0, lo_open=True) = 1.0
    exponent: real(0.0, lo_open=True) = 3.0
    wall_loss: real(0.0) = 6.0
    shadowing_std: real(0.0) = 4.0
    sensitivity: real() = -70.0


@table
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

    pilot_samples: integer(1) = 40
    pings: integer(1) = 8
    cache: boolean = True
