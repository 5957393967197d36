"""The driving kernel: one robot's control tick, and the team's, compiled once (numba).

Every equation of the driving loop is written here once, as a scalar function on plain floats:
the wheel commands and their limits (:func:`wheel_command`), the exact arc integration of the
kinematic twin (:func:`arc_step`), odometry and its noise (:func:`odometry_increment`,
:func:`odometry_covariance`, Thrun et al. 2005, sec. 5.4; all in
:mod:`~rmipp.sim.physics.kernel.motion`), the EKF prediction and update (:func:`ekf_predict`,
Table 7.2, :func:`ekf_fix`; :mod:`~rmipp.sim.physics.kernel.ekf`), pure pursuit
(:func:`pursue`, Coulter 1992) with the acceptance radius from the covariance
(:func:`acceptance_radius`) and the recovery (:mod:`~rmipp.sim.physics.kernel.pure_pursuit`),
and reciprocal collision avoidance (:func:`orca_half_plane`, :func:`lp_closest`,
:func:`lp_least_violation`; van den Berg et al. 2011; :mod:`~rmipp.sim.physics.kernel.orca`).
The classes of :mod:`rmipp.sim.physics.robot`, :mod:`~rmipp.sim.physics.odometry`,
:mod:`~rmipp.sim.physics.localization` and :mod:`~rmipp.sim.physics.pursuit` call them for one
robot; :func:`run_team` (:mod:`~rmipp.sim.physics.kernel.team`) applies them to every row of the
team's state arrays (``(n, k)``, as VMAS keeps its agents' state), tick after tick, until the
drive ends or needs the caller (:mod:`rmipp.sim.physics.team_drive`). The arrays' columns, the
status and the exit codes are named in :mod:`~rmipp.sim.physics.kernel.layout` and re-exported
here (``kernel.X``, ``kernel.DONE``, ...).

Every compiled function of the kernel lives in this package and is compiled by
:func:`~rmipp.sim.physics.kernel.jit.kernel_jit`, whose on-disk cache is keyed on the source of
every module of the package: numba's own key, the defining file, would not see an edit of a
callee in another file (:mod:`~rmipp.sim.physics.kernel.jit`). No fast-math: every operation is
IEEE double in the order written, so the numbers equal those of the same expressions evaluated
by CPython, bit for bit (:func:`hypot` is CPython's algorithm for ``math.hypot``, which differs
from the C library's in the last bit).
"""

from __future__ import annotations

from rmipp.sim.physics.kernel.ekf import ekf_fix, ekf_predict
from rmipp.sim.physics.kernel.layout import *  # noqa: F403  (the columns and codes: kernel.X)
from rmipp.sim.physics.kernel.motion import (
    arc_step,
    hypot,
    odometry_covariance,
    odometry_increment,
    wheel_command,
)
from rmipp.sim.physics.kernel.orca import lp_closest, lp_least_violation, orca_half_plane
from rmipp.sim.physics.kernel.pure_pursuit import acceptance_radius, pursue
from rmipp.sim.physics.kernel.team import run_team

__all__ = [
    "acceptance_radius",
    "arc_step",
    "ekf_fix",
    "ekf_predict",
    "hypot",
    "lp_closest",
    "lp_least_violation",
    "odometry_covariance",
    "odometry_increment",
    "orca_half_plane",
    "pursue",
    "run_team",
    "wheel_command",
]
