"""The ``[motion]`` and ``[localization]`` tables: robots, controller, motion noise and pose
estimation."""

from rmipp.sim.mission.scenario.values import boolean, choice, integer, real, table, vector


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
    acceptance_sigmas : float
        A waypoint is accepted when the estimate is within this many standard deviations of
        the position estimate (its worst axis) of it, at most 0.45 cell widths, at least the
        fixed tolerances (>= 0; 0 keeps the fixed tolerances). Default 2.
    max_recoveries : int
        Recoveries (stop for a fix, back off, replan from the estimate over the grid) a robot
        attempts at a waypoint it makes no progress towards, before it gives the waypoint up
        (recorded; the last one: it parks within 1.5 cell widths, else it is stuck) (>= 0; 0:
        stuck at once, the controller before recoveries). Default 3.
    avoidance : bool
        Reciprocal collision avoidance among the robots (ORCA, van den Berg et al. 2011), both
        backends. Default true.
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
    acceptance_sigmas: real(0.0) = 2.0
    max_recoveries: integer(0) = 3
    avoidance: boolean = True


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
