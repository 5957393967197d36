"""The ``[motion]`` and ``[localization]`` tables: robots, controller, motion noise and pose
estimation."""

from __future__ import annotations

from dataclasses import dataclass, field

from rmipp.sim.mission.scenario.checks import (
    _Choice,
    _meta,
    _Real,
    _Vector,
)


@dataclass(frozen=True, slots=True)
class MotionConfig:
    """The ``[motion]`` table: robots, controller and motion noise.

    Attributes
    ----------
    backend : str
        ``"physics"`` (default, PyBullet) or ``"kinematic"`` (integrated unicycle model).
    noise_scale : float
        The one motion-noise knob (>= 0): multiplies odometry_alpha and wheel_slip. 0 gives
        noiseless motion. Default 1.0.
    odometry_alpha : (float, float, float, float)
        Odometry motion-model noise parameters alpha_1..alpha_4 (Thrun, Burgard & Fox 2005,
        Table 5.6), each >= 0. Default (0.02, 0.005, 0.02, 0.005).
    wheel_slip : float
        Fraction of wheel rotation lost to slip, in [0, 1). Default 0.0.
    lookahead : float
        Pure-pursuit lookahead distance (Coulter 1992), metres (> 0). Default 0.6.
    max_turn_rate : float
        Maximum yaw rate, rad/s (> 0). Default 1.5.
    arrival_tolerance : float
        Distance at which a waypoint counts as reached, metres (> 0). Default 0.25.
    control_rate : float
        Controller frequency, Hz (> 0, at most 1 / time_step). Default 20.
    time_step : float
        Physics time step, seconds (> 0). Default 1/60 (chosen by measurement,
        benchmarks/physics_settings.py; kinematic missions are the same for any step that
        divides the control period).
    max_area_time : float
        Simulated seconds allowed per area before the robots time out (> 0). Default 600.
    """

    backend: str = field(default="physics", metadata=_meta(_Choice("physics", "kinematic")))
    noise_scale: float = field(default=1.0, metadata=_meta(_Real(0.0)))
    odometry_alpha: tuple[float, float, float, float] = field(
        default=(0.02, 0.005, 0.02, 0.005), metadata=_meta(_Vector(4, _Real(0.0), "numbers >= 0"))
    )
    wheel_slip: float = field(default=0.0, metadata=_meta(_Real(0.0, 1.0, hi_open=True)))
    lookahead: float = field(default=0.6, metadata=_meta(_Real(0.0, lo_open=True)))
    max_turn_rate: float = field(default=1.5, metadata=_meta(_Real(0.0, lo_open=True)))
    arrival_tolerance: float = field(default=0.25, metadata=_meta(_Real(0.0, lo_open=True)))
    control_rate: float = field(default=20.0, metadata=_meta(_Real(0.0, lo_open=True)))
    time_step: float = field(default=1.0 / 60.0, metadata=_meta(_Real(0.0, lo_open=True)))
    max_area_time: float = field(default=600.0, metadata=_meta(_Real(0.0, lo_open=True)))


@dataclass(frozen=True, slots=True)
class LocalizationConfig:
    """The ``[localization]`` table: the robots' pose estimate.

    Attributes
    ----------
    kind : str
        ``"ekf"`` (default), ``"ukf"`` or ``"odometry"`` (dead reckoning, no fixes).
    fix_rate : float
        Rate of absolute position fixes, Hz (>= 0; 0 = none). Default 1.0.
    fix_std : float
        Standard deviation of a position fix, metres (> 0). Default 0.2.
    """

    kind: str = field(default="ekf", metadata=_meta(_Choice("ekf", "ukf", "odometry")))
    fix_rate: float = field(default=1.0, metadata=_meta(_Real(0.0)))
    fix_std: float = field(default=0.2, metadata=_meta(_Real(0.0, lo_open=True)))
