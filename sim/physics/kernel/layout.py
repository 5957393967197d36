"""The kernel's state layout: the column indices of its arrays, its status and exit codes.

The column indices below name the columns of ``F`` (floats, per robot), ``N`` (integers, per
robot), ``C`` (constants, per robot), ``PF``/``PI`` (path tables, one row per vertex of every
robot's path), ``prm`` (pursuit parameters) and the loop registers ``L``/``G``. Plain ints: the
compiled functions read them as constants."""

from __future__ import annotations

# F: per-robot floats
X, Y, TH, AL, AR, LL, LR, CL, CR = range(9)  # true pose, wheel angles, last read, commands
MX, MY, MTH, P11, P12, P13, P22, P23, P33 = range(9, 18)  # estimate and covariance
PROG, REF_T, REF_PROG, REF_DIST, REF_CLOSE = range(18, 23)  # pursuit progress, stuck clock
LOC_SUM, LOC_LAST, END_T = range(23, 26)  # statistics
INC, ZX, ZY = 26, 31, 32  # odometry increment (5) and position fix for the caller's hooks
REC_T, BACK_X, BACK_Y = range(33, 36)  # recovery: phase start, where the back-off started
VCMD, WCMD, EPX, EPY, EVX, EVY = range(36, 42)  # pursuit's command; ORCA's effective centre
NF = 42
# N: per-robot integers
STATUS, PASSED, TURNING, REF_PASSED, HAS_READ, NEXT_FIX, FIXES, TICKS = range(8)
PATH0, NPTS, MSTREAM, FSTREAM, EST, HOOK, NPOS, NREC = range(8, 16)
RMODE, RCOUNT, RTOTAL, SKIPS = range(16, 20)  # recovery phase and counters
CONTACTS = 20  # robot-robot contacts begun (kinematic: body overlaps; physics: the driver's)
YIELDED = 21  # gave way (ORCA) after it had finished
NN = 22
# status codes (STATUS); PASSIVE: a robot of the world that is not driven, only integrated
DRIVING, ARRIVED, STUCK, TIMEOUT, PASSIVE, PARKED = range(6)
# recovery phases (RMODE): none, stop for a fix, back off, waiting for the caller's replan
NO_RECOVERY, STOP, BACK_OFF, REPLAN_DUE = range(4)
# waypoint events (EVI column 3): reached, or given up after the recoveries (skipped)
REACHED, SKIPPED = range(2)
# estimators (EST): dead reckoning and the EKF run here; EXTERNAL is the caller's object
DEAD_RECKONING, EKF, EXTERNAL = range(3)
# hooks (HOOK): what the caller must do for a robot before the control phase
NO_HOOK, ESTIMATE = range(2)
# C: per-robot constants
LIM, ACT, SLIP, O1, O2, O3, O4, B1, B2, B3, B4, SLIPK, MSLIP = range(13)
FIX_RATE, FIX_STD, RADIUS, TRACK = range(13, 17)
NC = 17
# PF: path tables (PI holds the first sharp vertex at or after each vertex, local index);
# WPK: the vertex's index in the planned path, -1 for a vertex a recovery inserted
PX, PY, ARC, SHARP, DX, DY, LEN, LEN2, WPK = range(9)
NPF = 9
# prm: pursuit parameters
(LOOKAHEAD, MAX_SPEED, RATE, MIN_SPEED, SLOW, ARRIVE_TOL, WP_TOL, TURN_ANGLE, ALIGN,
 TURN_GAIN, STUCK_TIME, STUCK_DIST, STUCK_REACH, WINDOW) = range(14)
ACC_K, ACC_CAP, MAX_RECOV, BACK_DIST, BACK_SPEED = range(14, 19)
ORCA_ON, ORCA_R, ORCA_TAU, ORCA_D, ORCA_RANGE, BODY_R, PARK_REACH = range(19, 26)
NPRM = 26
# L: loop registers (integers); G: loop constants (floats)
TICK, PHASE, MAX_TICKS, RECORD_N, TICK_N, STEPS0, SUBSTEPS, INTEGRATE = range(8)
N_DRIVE, NEV, NPUB, INTEGRATED, ERR_ROBOT, PUBLISH, REPLANS = range(8, 15)
NL = 15
TIME_STEP, T0, DT = range(3)
NG = 3
#: ORCA: the share of u a driving robot takes against a finished one (which takes all of it)
DRIVER_SHARE = 0.25
# exit codes of run_team
DONE, REFILL, FULL, HOOKS, STEP, NONFINITE, REPLAN = range(7)

__all__ = [name for name in dir() if name.isupper()]
