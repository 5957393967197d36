"""The team driver on the compiled kernel against the naive per-robot reference, bit for bit.

Oracle: :mod:`reference_drive` (plain Python, one robot at a time, the equations as written).
Every report field, every callback argument, the final robot, estimator and random-stream
states and the world clock must be identical, on hand-picked cases that reach every branch
and on random teams.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rmipp.sim.physics.control import PursuitParams, drive
from rmipp.sim.physics.localization import PoseEstimator
from rmipp.sim.physics.robot import DriveParams, KinematicWorld, OdometryNoise, make_robot
from rmipp.sim.physics.team_drive import BUFFER_TICKS, MOTION_BLOCK
from rmipp.sim.physics.world import World

from . import reference_drive as ref

MOVES = [(1, 0), (-1, 0), (0, 1), (0, -1), (1, 1), (1, -1), (-1, 1), (-1, -1), (0, 0)]
NOISE = OdometryNoise(0.02, 0.005, 0.02, 0.005, wheel_slip=0.01)
BELIEVED = OdometryNoise(0.03, 0.01, 0.03, 0.01, wheel_slip=0.02)
#: every vertex sharp (corner_angle tiny), tolerances far below the fixes' 0.2 m noise
HOVER = PursuitParams(
    lookahead=0.6, corner_angle=1e-3, waypoint_tolerance=0.02, arrival_tolerance=0.02,
    stuck_time=3.0, stuck_reach=0.3,
)

NOISE_8 = OdometryNoise(**{**NOISE.__dict__, "scale": 8.0})
#: progress of 0.3 m every 0.6 s or a recovery; short, fast back-offs
RECOVER = PursuitParams(lookahead=0.6, arrival_tolerance=0.25, stuck_time=0.6,
                        stuck_distance=0.3, stuck_reach=0.05, back_distance=0.2,
                        back_speed=0.3, max_recoveries=2)


def _detour(i: int, start: np.ndarray, target: np.ndarray) -> np.ndarray:
    """A recovery's detour for the tests: two points beside the straight line."""
    mid = 0.5 * (start + target)
    side = np.array([-(target - start)[1], (target - start)[0]]) * 0.25
    return np.array([mid + side, target + 0.5 * side])


def _paths(rng: np.random.Generator, n: int, max_len: int) -> list[np.ndarray]:
    """Random walks on a 1 m grid (8-neighbour moves, some repeated points)."""
    paths = []
    for _ in range(n):
        k = int(rng.integers(1, max_len + 1))
        start = rng.integers(0, 10, size=2).astype(float) + 0.5
        steps = np.array([MOVES[j] for j in rng.integers(0, len(MOVES), size=k - 1)], float)
        paths.append(np.vstack([start, start + np.cumsum(steps.reshape(-1, 2), axis=0)]))
    return paths


def _team(case: dict) -> tuple:
    """(world, robots, estimators, paths, reference bots) of a case, both from one seed."""
    rng = np.random.default_rng(case["seed"])
    n = case["n"]
    paths = case["paths"] if "paths" in case else _paths(rng, n, case.get("max_len", 12))
    streams = np.random.SeedSequence(case["seed"]).spawn(2 * n)
    noise, believed = case.get("noise", NOISE), case.get("believed", BELIEVED)
    if case.get("world") == "pybullet":
        world = World((), size=(20.0, 20.0), time_step=1.0 / 240.0)
    else:
        world = KinematicWorld(case.get("time_step", 0.05))
    if case.get("pre_steps"):  # the world clock does not start at 0 (a later area)
        world.step(case["pre_steps"])
    robots, ests, bots = [], [], []
    for i, path in enumerate(paths):
        pose = (path[0, 0] + 0.1, path[0, 1] - 0.05, float(rng.uniform(-math.pi, math.pi)))
        speed, act = case.get("speed", 0.5), case.get("actuation", 0.0)
        kw = dict(fix_rate=case.get("fix_rate", 1.0), fix_std=0.2, kind=case.get("kind", "ekf"))
        robots.append(make_robot(
            "kinematic", world, pose, params=DriveParams(max_speed=speed), odometry_noise=noise,
            rng=np.random.default_rng(streams[2 * i]), actuation_noise=act,
        ))
        ests.append(PoseEstimator(pose, 1e-4, odometry_noise=believed,
                                  rng=np.random.default_rng(streams[2 * i + 1]), **kw))
        e = ests[-1]
        bots.append(ref.Bot(
            *robots[-1].pose_values(), rng=np.random.default_rng(streams[2 * i]),
            fix_rng=np.random.default_rng(streams[2 * i + 1]),
            noise=tuple(noise.__dict__.values()), model=tuple(believed.__dict__.values()),
            kind=kw["kind"], fix_rate=kw["fix_rate"], fix_std=0.2,
            lim=robots[-1].params.max_wheel_speed, act=act, mean=e.pose_values(),
            cov=e.filter_values()[1],
        ))
    return world, robots, ests, paths, bots


def _compare(case: dict) -> list:
    """Drive a case both ways; assert equality; return the library's reports."""
    world, robots, ests, paths, bots = _team(case)
    params = case.get("params", PursuitParams(lookahead=0.6, arrival_tolerance=0.25))
    rate = case.get("control_rate", 20.0)
    substeps = round(1.0 / (rate * world.time_step))
    period = substeps * world.time_step
    max_ticks = math.floor(case.get("max_time", 120.0) / period + 1e-9)
    got_wp: list = []
    steps0 = world.steps
    calls: dict[str, list] = {"lib": [], "ref": []}

    def replanner(log: list):
        def replan(i: int, start: np.ndarray, target: np.ndarray,
                   mates: np.ndarray) -> np.ndarray:
            log.append((i, *start.tolist(), *target.tolist(), *mates.ravel().tolist()))
            return case["replan"](i, start, target)
        return replan if "replan" in case else None

    reports = drive(
        world, robots, ests, paths, params=params, control_rate=rate,
        max_time=case.get("max_time", 120.0),
        on_waypoint=lambda i, wp, tp, ep, t: got_wp.append((i, wp, *tp, *ep, t)),
        replan=replanner(calls["lib"]),
    )
    want_wp: list = []
    out = ref.drive(
        bots, paths, params, dt=period, time_step=world.time_step, substeps=substeps,
        steps0=steps0, max_ticks=max_ticks,
        on_waypoint=lambda i, wp, tp, ep, t: want_wp.append((i, wp, *tp, *ep, t)),
        replan=replanner(calls["ref"]),
    )
    assert calls["lib"] == calls["ref"]  # the same detours asked for, from the same estimates
    assert bool(calls["lib"]) or "replan" not in case
    # callbacks: the same waypoints with the same poses and times, in the same order (the
    # reference calls back as it goes, the driver when the kernel returns)
    assert got_wp == want_wp
    assert world.steps == steps0 + substeps * out["ticks"]
    for i, (rep, b, tr) in enumerate(zip(reports, bots, out["tracks"], strict=True)):
        assert rep.status == b.status, i
        assert rep.time == b.end
        assert list(rep.waypoints_passed) == b.passed
        rec = np.array(tr["rec"])
        assert np.array_equal(rep.times, rec[:, 0])
        assert np.array_equal(rep.true_trajectory, rec[:, 1:4])
        assert np.array_equal(rep.est_trajectory, rec[:, 4:7])
        assert rep.localization_error_mean == sum(tr["loc"]) / len(tr["loc"])
        assert rep.localization_error_final == tr["loc"][-1]
        xy = np.array(tr["pos"])
        xte = np.array(tr["xte"])  # numpy's, to the reference's path of each tick
        assert (rep.cross_track_mean, rep.cross_track_max) == (xte.mean(), xte.max())
        assert list(rep.waypoints_skipped) == b.skipped
        assert rep.recoveries == out["recoveries"][i]
        assert rep.robot_contacts == out["contacts"][i]
        assert rep.distance == (float(np.sum(np.hypot(*np.diff(xy, axis=0).T)))
                                if len(xy) > 1 else 0.0)
        # final states of the objects and of the random streams
        x, y, th, al, ar, last, cl, cr = robots[i].kinematic_state()
        assert (x, y, th, al, ar, last, cl, cr) == (b.x, b.y, b.th, b.al, b.ar, b.last, b.cl, b.cr)
        assert ests[i].filter_values() == (b.mean, b.cov)
        assert (ests[i].next_fix, ests[i].fixes_used) == (b.next_fix, b.fixes * (b.kind == "ekf"))
        assert robots[i].rng.bit_generator.state == b.rng.bit_generator.state
        assert ests[i].rng.bit_generator.state == b.fix_rng.bit_generator.state
    if isinstance(world, World):
        world.close()
    return reports


CASES = {
    "one robot": dict(seed=1, n=1),
    "team of seven": dict(seed=2, n=7, max_len=20),
    "dead reckoning": dict(seed=3, n=3, kind="odometry"),
    "no fixes, no noise": dict(seed=4, n=3, fix_rate=0.0, noise=OdometryNoise()),
    "frequent fixes, no slip in the model": dict(
        seed=5, n=3, fix_rate=4.0, believed=OdometryNoise(0.03, 0.01, 0.03, 0.01)
    ),
    "actuation noise": dict(seed=6, n=4, actuation=0.05),
    "timeout": dict(seed=7, n=4, max_time=3.0, max_len=20),
    "stuck": dict(
        seed=8, n=4, params=PursuitParams(lookahead=0.6, stuck_time=0.3, stuck_distance=0.5)
    ),
    "single-point paths": dict(seed=10, n=4, max_len=1),
    "later area, slow control": dict(seed=11, n=3, pre_steps=37, control_rate=5.0),
    "pybullet world without bodies, 240 Hz steps": dict(seed=12, n=3, world="pybullet"),
    "fast robots, wheel limit": dict(seed=13, n=3, speed=0.2),
    # every vertex sharp with a tolerance far below the fixes' noise: robots hover at their
    # waypoints and pass them by the stuck_reach rule
    "hovering at waypoints": dict(seed=14, n=4, params=HOVER),
    "a long drive (buffers refilled and emptied)": dict(seed=15, n=2, max_len=60,
                                                         max_time=400.0),
    # progress is hard to make (0.3 m in 0.6 s): robots recover, replan straight from their
    # estimates, and give waypoints up after their recoveries
    "recoveries, straight replans": dict(seed=16, n=4, max_len=10, noise=NOISE_8, params=RECOVER),
    "recoveries through detours": dict(seed=17, n=4, max_len=10, noise=NOISE_8, params=RECOVER,
                                       replan=_detour),
    "recoveries without fixes": dict(seed=18, n=3, max_len=8, noise=NOISE_8, params=RECOVER,
                                     fix_rate=0.0),
    # robot 0 arrives at once in robot 1's way, and gives way to it (ORCA after finishing)
    "a robot that has finished gives way": dict(seed=20, n=2, paths=[
        np.array([[3.0, 0.55]]), np.array([[0.5, 0.5], [6.0, 0.5]])]),
    "the fixed tolerances (acceptance_sigmas = 0)": dict(
        seed=19, n=3, params=PursuitParams(lookahead=0.6, arrival_tolerance=0.25,
                                           acceptance_sigmas=0.0)),
}


@pytest.mark.parametrize("name", sorted(CASES))
def test_drive_matches_the_reference(name: str) -> None:
    _compare(CASES[name])


def test_cases_reach_every_outcome() -> None:
    # the cases above are only an oracle if they drive through every branch
    statuses = set()
    for name in ("timeout", "stuck", "one robot", "team of seven"):
        statuses |= {rep.status for rep in _compare(CASES[name])}
    assert statuses == {"arrived", "stuck", "timeout"}
    hover = _compare(CASES["hovering at waypoints"])
    assert {rep.status for rep in hover} == {"arrived"}  # passed by reach, none gave up
    ends = set()
    for name in ("recoveries, straight replans", "recoveries through detours",
                 "recoveries without fixes"):
        reps = _compare(CASES[name])
        assert sum(r.recoveries for r in reps) >= 3, name  # recoveries, replans
        assert any(r.waypoints_skipped for r in reps), name  # and waypoints given up
        assert "arrived" in {r.status for r in reps}, name
        ends |= {r.status for r in reps}
    assert "parked" in ends  # short of the last waypoint after the recoveries
    still, mover = _compare(CASES["a robot that has finished gives way"])
    assert (still.status, mover.status) == ("arrived", "arrived")
    # it moved after it had arrived (its share of the avoidance; its last record is where it
    # stands at the end), and the two never touched
    assert np.hypot(*(still.final_pose[:2] - still.true_trajectory[0, :2])) > 1e-3
    assert still.times[-1] > still.time
    assert still.robot_contacts == mover.robot_contacts == 0
    long = _compare(CASES["a long drive (buffers refilled and emptied)"])
    assert max(len(r.times) for r in long) > BUFFER_TICKS  # the buffers were emptied
    assert 5 * max(len(r.times) for r in long) > 2 * MOTION_BLOCK  # and the streams refilled


@settings(max_examples=15, deadline=None)
@given(
    seed=st.integers(0, 10_000),
    n=st.integers(1, 5),
    fix_rate=st.sampled_from([0.0, 1.0, 2.5]),
    actuation=st.sampled_from([0.0, 0.02]),
    kind=st.sampled_from(["ekf", "odometry"]),
    scale=st.sampled_from([0.0, 1.0, 8.0]),
)
def test_drive_matches_the_reference_on_random_teams(seed, n, fix_rate, actuation, kind,
                                                     scale) -> None:
    noise = OdometryNoise(**{**NOISE.__dict__, "scale": scale})
    _compare(dict(seed=seed, n=n, fix_rate=fix_rate, actuation=actuation, kind=kind,
                  max_len=8, noise=noise))


def test_physics_drive_matches_the_reference() -> None:
    """The physics backend: PyBullet integrates, the kernel senses and controls; the same
    numbers as the reference's loop on an identical world."""
    paths = [np.array([[0.5, 0.5], [2.5, 0.5], [2.5, 2.0]]), np.array([[1.0, 3.0], [3.0, 4.0]])]
    params = PursuitParams(lookahead=0.6, arrival_tolerance=0.25)

    def team() -> tuple:
        world = World((), size=(6.0, 6.0))
        streams = np.random.SeedSequence(3).spawn(4)
        robots, ests = [], []
        for i, path in enumerate(paths):
            pose = (*path[0], 0.2 * i)
            robots.append(make_robot("physics", world, pose, odometry_noise=NOISE,
                                     rng=np.random.default_rng(streams[2 * i])))
            ests.append(PoseEstimator(pose, 1e-4, odometry_noise=BELIEVED, fix_rate=1.0,
                                      fix_std=0.2, rng=np.random.default_rng(streams[2 * i + 1])))
        return world, robots, ests, streams

    world, robots, ests, _ = team()
    got_wp: list = []
    reports = drive(world, robots, ests, paths, params=params, max_time=20.0,
                    on_waypoint=lambda i, wp, tp, ep, t: got_wp.append((i, wp, *tp, *ep, t)))
    world.close()
    world, robots, ests, streams = team()
    bots = [
        ref.Bot(*r.pose_values(), rng=np.random.default_rng(streams[2 * i]),
                fix_rng=np.random.default_rng(streams[2 * i + 1]),
                noise=tuple(NOISE.__dict__.values()), model=tuple(BELIEVED.__dict__.values()),
                kind="ekf", fix_rate=1.0, fix_std=0.2, lim=r.params.max_wheel_speed,
                al=r.wheel_angles()[0], ar=r.wheel_angles()[1], mean=e.pose_values(),
                cov=e.filter_values()[1])
        for i, (r, e) in enumerate(zip(robots, ests, strict=True))
    ]
    want_wp: list = []
    substeps = round(0.05 / world.time_step)
    out = ref.drive(bots, paths, params, dt=0.05, time_step=world.time_step, substeps=substeps,
                    steps0=0, max_ticks=400, bodies=robots, world=world,
                    on_waypoint=lambda i, wp, tp, ep, t: want_wp.append((i, wp, *tp, *ep, t)))
    world.close()
    assert got_wp == want_wp
    assert [r.status for r in reports] == [b.status for b in bots] == ["arrived", "arrived"]
    for rep, tr in zip(reports, out["tracks"], strict=True):
        rec = np.array(tr["rec"])
        assert np.array_equal(rep.true_trajectory, rec[:, 1:4])
        assert np.array_equal(rep.est_trajectory, rec[:, 4:7])


def test_the_team_kernel_is_the_per_robot_code_at_n_1() -> None:
    # without collision avoidance a robot driven alone equals the same robot in a team:
    # nothing else couples the rows
    alone_params = PursuitParams(lookahead=0.6, arrival_tolerance=0.25, avoidance=False)
    case = dict(seed=2, n=4, max_len=10, params=alone_params)
    team = _compare(case)
    for i in range(4):
        world, robots, ests, paths, _ = _team(case)
        world2 = KinematicWorld(world.time_step, robots=(robots[i],))
        (alone,) = drive(world2, [robots[i]], [ests[i]], [paths[i]], params=alone_params)
        assert alone.true_trajectory.tobytes() == team[i].true_trajectory.tobytes()
        assert alone.waypoints_passed == team[i].waypoints_passed


def test_passive_robots_move_and_shared_streams_keep_their_order() -> None:
    world = KinematicWorld(0.05)
    shared = np.random.default_rng(0)
    a = make_robot("kinematic", world, (0, 0, 0), rng=shared, odometry_noise=NOISE)
    b = make_robot("kinematic", world, (1, 0, 0), rng=shared, odometry_noise=NOISE)
    passive = make_robot("kinematic", world, (0, 5, 0))
    passive.command(0.2, 0.0)
    ests = [PoseEstimator((0, 0, 0), rng=shared), PoseEstimator((1, 0, 0), rng=shared)]
    paths = [np.array([[0.0, 0.0], [2.0, 0.0]]), np.array([[1.0, 0.0], [1.0, 2.0]])]
    reps = drive(world, [a, b], ests, paths, max_time=30.0)
    assert [r.status for r in reps] == ["arrived", "arrived"]
    # the robot in the world that is not driven kept its command for the whole drive
    assert passive.pose_values()[0] == pytest.approx(0.2 * world.time, rel=1e-9)
    # one stream for everyone: the draws were taken in the per-robot order, one at a time
    # (five per robot and tick, two per fix of each estimator), and the stream left there
    ticks = [len(r.times) for r in reps]  # every tick is recorded (record_every None)
    fixes = [e.next_fix for e in ests]
    used = 5 * sum(ticks) + 2 * sum(fixes)
    fresh = np.random.default_rng(0)
    fresh.standard_normal(used)
    assert shared.bit_generator.state == fresh.bit_generator.state


def test_a_robot_outside_the_world_and_a_raising_callback() -> None:
    world, other = KinematicWorld(0.05), KinematicWorld(0.05)
    robot = make_robot("kinematic", other, (0, 0, 0))
    with pytest.raises(ValueError, match="not in the world"):
        drive(world, [robot], [PoseEstimator((0, 0, 0))], [np.array([[0.0, 0.0], [1.0, 0.0]])])
    world, robots, ests, paths, _ = _team(dict(seed=21, n=3, max_len=10))

    def on_waypoint(i, wp, tp, ep, t) -> None:
        raise RuntimeError("stop")

    with pytest.raises(RuntimeError, match="stop"):
        drive(world, robots, ests, paths, on_waypoint=on_waypoint)
    # the states were written back: the clock and the robots agree, and a new drive goes on
    assert world.steps > 0
    reps = drive(world, robots, ests, paths, max_time=120.0)
    assert all(r.status in ("arrived", "stuck") for r in reps)
