"""The controller made for noisy odometry: the acceptance rule from the covariance, the
recovery (stop for a fix, back off, replan from the estimate), waypoints given up and
recorded, and the replan over the grid's motion graph.

Oracles: numpy's eigenvalues for the acceptance radius; the phases and commands of the
recovery written down from its definition for hand-fed estimates; networkx's Dijkstra on the
grid graph for the detour; a PyBullet robot held by a wall. The team driver's recoveries are
checked bit for bit against the naive reference in ``test_team_drive.py``.
"""

from __future__ import annotations

import math

import networkx as nx
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rmipp.planning.grid import Grid
from rmipp.sim.physics import kernel
from rmipp.sim.physics.control import PurePursuit, PursuitParams, drive
from rmipp.sim.physics.localization import PoseEstimator
from rmipp.sim.physics.replan import GridReplanner
from rmipp.sim.physics.robot import OdometryNoise, make_robot
from rmipp.sim.physics.world import Box, World

from . import reference_drive as ref


# ----------------------------------------------------------------------- acceptance radius
@settings(max_examples=300, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    scale=st.floats(1e-6, 1.0),
    k=st.floats(0.0, 4.0),
    base=st.floats(0.01, 0.3),
    cap=st.floats(0.05, 1.0),
)
def test_acceptance_radius_is_k_sigma_of_the_worst_axis(seed, scale, k, base, cap) -> None:
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(3, 3)) * scale
    P = A @ A.T
    got = kernel.acceptance_radius(P[0, 0], P[0, 1], P[1, 1], base, k, cap)
    sigma = math.sqrt(max(np.linalg.eigvalsh(P[:2, :2]).max(), 0.0))
    want = base if k == 0.0 else max(base, min(cap, k * sigma))
    assert got == pytest.approx(want, rel=1e-9, abs=1e-15)
    # the reference's form (the oracle of the team tests) is the same number
    p = PursuitParams(acceptance_sigmas=k, acceptance_cap=cap)
    cov = (P[0, 0], P[0, 1], P[0, 2], P[1, 1], P[1, 2], P[2, 2])
    assert ref.acceptance(p, cov, base) == got


def test_acceptance_radius_laws() -> None:
    # an isotropic 0.1 m estimate: 2 sigma = 0.2 m; capped; never below the fixed tolerance
    assert kernel.acceptance_radius(0.01, 0.0, 0.01, 0.1, 2.0, 0.45) == pytest.approx(0.2)
    assert kernel.acceptance_radius(1.0, 0.0, 1.0, 0.1, 2.0, 0.45) == 0.45
    assert kernel.acceptance_radius(1e-6, 0.0, 1e-6, 0.1, 2.0, 0.45) == 0.1
    assert kernel.acceptance_radius(1.0, 0.0, 1.0, 0.1, 0.0, 0.45) == 0.1  # k = 0: fixed
    # the worst axis counts: a long thin ellipse along x accepts by its long axis
    assert kernel.acceptance_radius(0.04, 0.0, 1e-6, 0.05, 2.0, 1.0) == pytest.approx(0.4)


def test_acceptance_lets_a_noisy_estimate_pass_where_the_fixed_tolerance_does_not() -> None:
    path = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]])  # vertex 1 is sharp
    pose = (0.8, 0.05, 0.0)  # 0.21 m short of vertex 1
    for cov, passed in (((0.0004, 0.0, 0.0004), [0]), ((0.0144, 0.0, 0.0144), [0, 1])):
        ctrl = PurePursuit(PursuitParams())
        ctrl.reset(path)
        ctrl.update_values(*pose, t=0.0, cov=cov)  # sigma 0.02 m: 0.1 m; 0.12 m: 0.24 m
        assert ctrl.newly_passed == passed


# ----------------------------------------------------------------------- recovery phases
def _feed(ctrl: PurePursuit, pose, t: float, cov=(1e-4, 0.0, 1e-4)):
    v, w = ctrl.update_values(*pose, t=t, cov=cov)
    return v, w


def test_recovery_stops_for_a_fix_backs_off_straight_then_replans() -> None:
    """An estimate that hovers 0.4 m short of a sharp vertex (out of reach and acceptance):
    after stuck_time the robot stands still for one fix period, reverses straight at
    back_speed until its estimate has moved back_distance, then follows a path replanned
    from that estimate and reaches the vertex."""
    prm = PursuitParams(stuck_time=1.0, stuck_reach=0.2, back_distance=0.3, back_speed=0.15)
    ctrl = PurePursuit(prm, fix_rate=2.0)
    ctrl.reset(np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]]))
    dt, t, x = 0.05, 0.0, 0.6
    log = []
    while t < 1.0 - 1e-9:  # hovering: no progress
        log.append(_feed(ctrl, (x + 0.01 * (len(log) % 2), 0.0, 0.0), t))
        t += dt
    assert ctrl.recoveries == 0
    assert log[0][0] > 0.0
    # stuck_time reached: the recovery starts, the robot stops for 1 / fix_rate = 0.5 s
    stops = []
    while t < 1.5 - 1e-9:
        stops.append(_feed(ctrl, (x, 0.0, 0.0), t))
        t += dt
    assert ctrl.recoveries == 1
    assert ctrl.status == "driving"
    assert stops == [(0.0, 0.0)] * len(stops)
    assert len(stops) == 10
    # back off: straight reverse at back_speed while the estimate moves back 0.3 m
    backs = []
    while True:
        v, w = _feed(ctrl, (x, 0.0, 0.0), t)
        t += dt
        if v >= 0.0:
            break
        backs.append((v, w))
        x -= 0.15 * dt
    assert backs == [(-0.15, 0.0)] * len(backs)
    assert abs(len(backs) - 0.3 / (0.15 * dt)) <= 1  # 40 steps of 7.5 mm (rounding: 41)
    assert (v, w) == (0.0, 0.0)  # the tick of the replan
    # replanned from the estimate: it drives forward again and reaches the vertex
    v, w = _feed(ctrl, (x, 0.0, 0.0), t)
    assert v > 0.0
    assert ctrl.status == "driving"
    for _ in range(200):
        t += dt
        if ctrl.newly_passed:
            break
        x += v * dt
        v, w = _feed(ctrl, (x, 0.0, 0.0), t)
    assert ctrl.newly_passed == [1]
    assert ctrl.recoveries == 1
    assert ctrl.path.tolist() == [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]]  # the plan is kept


def test_back_off_ends_after_twice_its_time_when_the_estimate_does_not_move() -> None:
    prm = PursuitParams(stuck_time=0.5, stuck_reach=0.05, back_distance=0.3, back_speed=0.3)
    ctrl = PurePursuit(prm)  # no fixes: no stop period
    ctrl.reset(np.array([[0.0, 0.0], [1.0, 0.0]]))
    t, reverse = 0.0, 0
    while ctrl.recoveries == 0 or ctrl.newly_passed == []:
        v, _ = _feed(ctrl, (0.5, 0.0, 0.0), t)  # held: the estimate never moves
        reverse += v < 0.0
        t += 0.05
        if ctrl.recoveries and v >= 0.0 and reverse:
            break
    # 2 s of reversing (40 ticks of 0.05 s, 41 by the clock's rounding), then it replans
    assert abs(reverse - 2 * 0.3 / 0.3 / 0.05) <= 1


def test_waypoints_given_up_after_the_recoveries_are_recorded() -> None:
    """A robot that never closes in on vertex 1 gives it up after max_recoveries (a skipped
    waypoint, no reading) and drives on; at the last waypoint it ends stuck."""
    prm = PursuitParams(stuck_time=0.5, stuck_reach=0.05, back_distance=0.1, back_speed=0.5,
                        max_recoveries=2)
    ctrl = PurePursuit(prm)
    ctrl.reset(np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]]))
    skipped, passed, t = [], [], 0.0
    while ctrl.status == "driving" and t < 60.0:
        _feed(ctrl, (0.6, 0.0, 0.0) if not skipped else (0.7, 0.6, 0.0), t)
        skipped += ctrl.newly_skipped
        passed += ctrl.newly_passed
        t += 0.05
    assert skipped == [1, 2]
    assert passed == [0]
    # the last one, 0.5 m away after its own two recoveries: parked within park_reach
    assert ctrl.status == "parked"
    assert ctrl.recoveries == 4


def test_a_robot_far_from_its_last_waypoint_after_the_recoveries_is_stuck() -> None:
    prm = PursuitParams(stuck_time=0.5, stuck_reach=0.05, back_distance=0.1, back_speed=0.5,
                        max_recoveries=1, park_reach=1.0)
    ctrl = PurePursuit(prm)
    ctrl.reset(np.array([[0.0, 0.0], [3.0, 0.0]]))
    t, skipped = 0.0, []
    while ctrl.status == "driving" and t < 60.0:
        _feed(ctrl, (1.5, 0.0, 0.0), t)  # held 1.5 m short
        skipped += ctrl.newly_skipped
        t += 0.05
    assert ctrl.status == "stuck"
    assert skipped == []


def test_max_recoveries_zero_is_the_controller_without_recovery() -> None:
    prm = PursuitParams(stuck_time=1.0, max_recoveries=0)
    ctrl = PurePursuit(prm)
    ctrl.reset(np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]]))
    t = 0.0
    while ctrl.status == "driving":
        _feed(ctrl, (0.6, 0.0, 0.0), t)
        t += 0.05
    assert ctrl.status == "stuck"
    assert ctrl.recoveries == 0
    assert t == pytest.approx(1.05)


@pytest.mark.parametrize("bad", [-1, 1.5, True])
def test_max_recoveries_must_be_a_count(bad) -> None:
    with pytest.raises(ValueError, match="max_recoveries"):
        PursuitParams(max_recoveries=bad)


def test_acceptance_sigmas_may_be_zero_not_negative() -> None:
    assert PursuitParams(acceptance_sigmas=0.0).acceptance_sigmas == 0.0
    with pytest.raises(ValueError, match="acceptance_sigmas must be a finite number >= 0"):
        PursuitParams(acceptance_sigmas=-1.0)


# ----------------------------------------------------------------------- grid replanner
def _walled_grid() -> Grid:
    blocked = np.zeros((5, 6), dtype=bool)
    blocked[0:4, 3] = True  # a wall across column 3, open at the top row
    return Grid(6, 5, 1.0, blocked=blocked)


def test_grid_replanner_follows_the_shortest_path_of_the_motion_graph() -> None:
    grid = _walled_grid()
    replan = GridReplanner(grid)
    est, wp = np.array([2.7, 0.4]), np.array([4.5, 0.5])
    via = replan(0, est, wp)
    cells = grid.index_of(np.vstack([via, wp]))
    want = nx.dijkstra_path(grid.graph, int(cells[0]), int(cells[-1]))
    assert cells.tolist() == want  # networkx's path: around the wall through the top row
    assert not grid.blocked.ravel()[cells].any()
    assert cells[0] == grid.index_of(est[None])[0]  # from the estimate's own cell
    # one cell: straight; an estimate inside the wall starts from the nearest free cell
    assert replan(0, np.array([4.2, 0.7]), wp).shape == (0, 2)
    inside = replan(0, np.array([3.4, 1.5]), wp)
    assert not grid.blocked.ravel()[grid.index_of(inside)].any()


def test_grid_replanner_without_a_path_goes_straight() -> None:
    blocked = np.zeros((3, 3), dtype=bool)
    blocked[:, 1] = True
    replan = GridReplanner(Grid(3, 3, 1.0, blocked=blocked))
    assert replan(0, np.array([0.5, 0.5]), np.array([2.5, 0.5])).shape == (0, 2)
    with pytest.raises(ValueError, match="planning Grid"):
        GridReplanner("grid")  # type: ignore[arg-type]


# ----------------------------------------------------------------------- physics: a wall
def _wall_drive(replan) -> tuple:
    """A PyBullet robot sent straight through a wall (a gap above it, y > 4)."""
    wall = (Box((3.5, 2.0), (0.5, 2.0)),)
    noise = OdometryNoise(0.001, 0.0005, 0.0005, 0.0005)
    with World(wall, size=(6.0, 5.0)) as world:
        streams = np.random.SeedSequence(0).spawn(2)
        robot = make_robot("physics", world, (1.5, 0.5, 0.0), odometry_noise=noise,
                           rng=np.random.default_rng(streams[0]))
        est = PoseEstimator((1.5, 0.5, 0.0), 1e-4, odometry_noise=noise, fix_rate=1.0,
                            fix_std=0.05, rng=np.random.default_rng(streams[1]))
        (rep,) = drive(world, [robot], [est], [np.array([[1.5, 0.5], [5.5, 0.5]])],
                       params=PursuitParams(stuck_time=2.0), max_time=200.0, replan=replan)
    return rep


def test_a_robot_held_by_a_wall_backs_off_and_detours_over_the_grid() -> None:
    grid = Grid(6, 5, 1.0, blocked=np.array([[c == 3 for c in range(6)]] * 4 + [[False] * 6]))
    rep = _wall_drive(GridReplanner(grid))
    assert rep.status == "arrived"
    assert rep.recoveries == 1
    assert rep.true_trajectory[:, 1].max() > 4.0  # around the wall, through the gap
    assert np.hypot(*(rep.final_pose[:2] - (5.5, 0.5))) < 0.5


def test_a_robot_held_by_a_wall_without_a_detour_records_why() -> None:
    rep = _wall_drive(None)
    assert rep.status == "stuck"
    assert rep.recoveries == PursuitParams().max_recoveries
    x = rep.true_trajectory[:, 0]
    assert x.max() < 3.0 - 0.18 + 0.02  # held at the wall's face (half a chassis before it)
    # every recovery backed off from the wall by about back_distance (0.3 m): three times
    back = (np.maximum.accumulate(x) - x) >= 0.2
    assert int(np.count_nonzero(back[1:] & ~back[:-1])) == 3
