"""The ``[motion]`` and ``[localization]`` tables: robots, controller, motion noise and pose
estimation."""

from rmipp.sim.mission.scenario.values import choice, real, table, vector


@table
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

    backend: choice("physics", "kinematic") = "physics"
    noise_scale: real(0.0) = 1.0
    odometry_alpha: vector(4, real(0.0), "numbers >= 0") = (0.02, 0.005, 0.02, 0.005)
    wheel_slip: real(0.0, 1.0, hi_open=True) = 0.0
    lookahead: real(0.0, lo_open=True) = 0.6
    max_turn_rate: real(0.0, lo_open=True) = 1.5
    arrival_tolerance: real(0.0, lo_open=True) = 0.25
    control_rate: real(0.0, lo_open=True) = 20.0
    time_step: real(0.0, lo_open=True) = 1.0 / 60.0
    max_area_time: real(0.0, lo_open=True) = 600.0


@table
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

    kind: choice("ekf", "ukf", "odometry") = "ekf"
    fix_rate: real(0.0) = 1.0
    fix_std: real(0.0, lo_open=True) = 0.2
