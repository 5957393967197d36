"""ORCA against its geometry (van den Berg, Guy, Lin, Manocha, "Reciprocal n-body collision
avoidance", 2011): the velocity obstacle, the half-planes, reciprocity, and the linear
programs; then robots driven head-on and crossing.

Oracles: the velocity obstacle by its definition, ``v in VO^tau`` iff ``min_{t in [0, tau]} |t v
- p| < r`` (closed form for the minimising t), and the distance to it as a 1D minimum over the
union of discs ``D(p s, r s)``, ``s >= 1 / tau`` (dense search); a dense grid search and
scipy's SLSQP for the closest feasible velocity; scipy's ``linprog`` on inscribed and
circumscribed polygons of the speed disc for the least-violation program.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import linprog, minimize

from rmipp.sim.physics import kernel
from rmipp.sim.physics.control import PursuitParams, drive
from rmipp.sim.physics.localization import PoseEstimator
from rmipp.sim.physics.robot import KinematicWorld, OdometryNoise, make_robot
from rmipp.sim.physics.world import World

TAU, DT = 2.0, 0.05


def in_vo(x: np.ndarray, p: np.ndarray, r: float, tau: float = TAU) -> np.ndarray:
    """Points x (k, 2) in the open VO: the closest approach of t x to p for t in [0, tau]."""
    x = np.atleast_2d(x)
    xx = np.einsum("ij,ij->i", x, x)
    t = np.clip(np.where(xx > 0, x @ p / np.where(xx > 0, xx, 1.0), 0.0), 0.0, tau)
    return np.hypot(*(t[:, None] * x - p).T) < r


def distance_to_vo(v: np.ndarray, p: np.ndarray, r: float, tau: float = TAU) -> float:
    """Distance from v (outside) to the VO, the union of the discs D(p s, r s), s >= 1/tau."""
    s = 1.0 / tau + np.geomspace(1e-6, 1e3, 400_000)
    s = np.concatenate([[1.0 / tau], s])
    return float(max(np.min(np.hypot(*(v - p * s[:, None]).T) - r * s), 0.0))


def _case(seed: int) -> tuple[np.ndarray, np.ndarray, float]:
    rng = np.random.default_rng(seed)
    r = rng.uniform(0.2, 1.0)
    p = rng.normal(size=2) * 2.0
    while np.hypot(*p) <= r * 1.05:
        p = rng.normal(size=2) * 2.0
    v = rng.normal(size=2) * rng.choice([0.2, 1.0, 3.0])
    return p, v, r


@settings(max_examples=120, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_u_reaches_the_nearest_point_of_the_vo_boundary(seed: int) -> None:
    p, v, r = _case(seed)
    nx, ny, ux, uy = kernel.orca_half_plane(*p, *v, r, TAU, DT)
    n, u = np.array([nx, ny]), np.array([ux, uy])
    assert np.hypot(*n) == pytest.approx(1.0)
    edge = v + u
    # v + u lies on the boundary: just outside along n, just inside against it
    assert not in_vo(edge + 1e-7 * n, p, r)[0]
    assert in_vo(edge - 1e-7 * n, p, r)[0]
    inside = bool(in_vo(v, p, r)[0])
    assert u @ n == pytest.approx(np.hypot(*u) * (1 if inside else -1), abs=1e-9)
    if not inside:  # |u| is the distance to the VO
        assert np.hypot(*u) == pytest.approx(distance_to_vo(v, p, r), abs=1e-5, rel=1e-4)
    else:  # the open disc of radius |u| about v lies in the VO
        rng = np.random.default_rng(seed)
        ang = rng.uniform(0, 2 * np.pi, 2000)
        rad = np.hypot(*u) * np.sqrt(rng.uniform(0, 1, 2000)) * (1 - 1e-6)
        pts = v + np.column_stack([np.cos(ang), np.sin(ang)]) * rad[:, None]
        assert in_vo(pts, p, r).all()
    # the half-plane through v + u with normal n holds no point of the VO
    rng = np.random.default_rng(seed + 1)
    pts = rng.normal(size=(4000, 2)) * 3.0 + p / TAU
    vo = pts[in_vo(pts, p, r)]
    assert np.all((vo - edge) @ n <= 1e-9)


@settings(max_examples=120, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_reciprocity_and_collision_freedom(seed: int) -> None:
    """ORCA_{B|A} is ORCA_{A|B} mirrored (u and n change sign), and every pair of velocities
    in them is collision-free for tau (the relative velocity is outside VO_{A|B})."""
    p, v_rel, r = _case(seed)
    rng = np.random.default_rng(seed)
    va = rng.normal(size=2)
    vb = va - v_rel
    na, ua = np.array(kernel.orca_half_plane(*p, *(va - vb), r, TAU, DT)).reshape(2, 2)
    nb, ub = np.array(kernel.orca_half_plane(*-p, *(vb - va), r, TAU, DT)).reshape(2, 2)
    np.testing.assert_allclose(nb, -na, atol=1e-12)
    np.testing.assert_allclose(ub, -ua, atol=1e-12)
    qa, qb = va + 0.5 * ua, vb + 0.5 * ub
    xa = rng.normal(size=(3000, 2)) * 2.0 + qa
    xb = rng.normal(size=(3000, 2)) * 2.0 + qb
    xa, xb = xa[(xa - qa) @ na >= 0], xb[(xb - qb) @ nb >= 0]
    k = min(len(xa), len(xb))
    rel = xa[:k] - xb[:k]
    # (tolerance: points within 1e-9 of the boundary)
    assert not in_vo(rel - 1e-9 * na, p, r).any()


def test_overlapping_robots_separate_within_one_step() -> None:
    p, v = np.array([0.3, 0.0]), np.array([0.0, 0.0])  # closer than r = 0.6, at rest
    nx, ny, ux, uy = kernel.orca_half_plane(*p, *v, 0.6, TAU, DT)
    assert (nx, ny) == (-1.0, 0.0)  # away from B
    # the relative velocity v + u moves them apart by r - |p| within dt
    assert (v + np.array([ux, uy])) @ (-p / np.hypot(*p)) * DT == pytest.approx(0.6 - 0.3)


def test_head_on_robots_choose_velocities_outside_each_others_vo() -> None:
    """A at the origin and B 1.8 m ahead, each at 0.5 m/s towards the other, combined radius 0.6
    m: each solves its program with the one half-plane; the new relative velocity leaves the
    VO, and the two sidestep to opposite sides (reciprocity)."""
    pa, pb = np.zeros(2), np.array([1.8, 0.01])
    va, vb = np.array([0.5, 0.0]), np.array([-0.5, 0.0])
    assert in_vo(va - vb, pb - pa, 0.6)[0]  # on a collision course within tau
    new = []
    for (p, v, w) in ((pb - pa, va, vb), (pa - pb, vb, va)):
        nx, ny, ux, uy = kernel.orca_half_plane(*p, *(v - w), 0.6, TAU, DT)
        W = np.array([[nx, ny, nx * (v[0] + 0.5 * ux) + ny * (v[1] + 0.5 * uy)]])
        got, x, y = kernel.lp_closest(W, 1, 1.0, *v, False)
        assert got == 1
        new.append(np.array([x, y]))
    assert not in_vo(new[0] - new[1] - 1e-9 * (new[0] - new[1]), pb - pa, 0.6)[0]
    assert new[0][1] * new[1][1] < 0  # opposite sidesteps
    assert new[0][1] == pytest.approx(-new[1][1])  # equal shares of the avoidance


# ----------------------------------------------------------------------- linear programs
def _planes(rng: np.random.Generator, m: int) -> np.ndarray:
    ang = rng.uniform(0, 2 * np.pi, m)
    W = np.column_stack([np.cos(ang), np.sin(ang), rng.uniform(-0.8, 0.3, m)])
    return W


@settings(max_examples=80, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), m=st.integers(1, 8))
def test_lp_gives_the_closest_feasible_velocity(seed: int, m: int) -> None:
    rng = np.random.default_rng(seed)
    W, radius = _planes(rng, m), 1.0
    pref = rng.normal(size=2) * 1.2
    got, x, y = kernel.lp_closest(W, m, radius, *pref, False)
    # dense grid: the feasible points and the closest of them
    g = np.linspace(-radius, radius, 801)
    X, Y = np.meshgrid(g, g)
    pts = np.column_stack([X.ravel(), Y.ravel()])
    ok = (np.hypot(*pts.T) <= radius) & np.all(pts @ W[:, :2].T >= W[:, 2], axis=1)
    if got < m:  # infeasible: the grid has no feasible point either (up to its spacing)
        assert not ok.any() or np.all(pts[ok] @ W[:, :2].T - W[:, 2] < 0.01)
        return
    assert ok.any()
    assert np.hypot(x, y) <= radius + 1e-9
    assert np.all(W[:, :2] @ (x, y) - W[:, 2] >= -1e-9)
    # feasible (above), and no feasible grid point is closer to the preferred velocity
    best = np.min(np.hypot(*(pts[ok] - pref).T))
    assert np.hypot(x - pref[0], y - pref[1]) <= best + 1e-9
    # SLSQP, started at the program's answer's neighbour, finds no closer feasible point
    cons = [{"type": "ineq", "fun": lambda z: W[:, :2] @ z - W[:, 2]},
            {"type": "ineq", "fun": lambda z: radius**2 - z @ z}]
    res = minimize(lambda z: np.sum((z - pref) ** 2), np.zeros(2), constraints=cons,
                   method="SLSQP", options={"ftol": 1e-12, "maxiter": 500})
    if res.success and np.all(W[:, :2] @ res.x - W[:, 2] >= -1e-7):
        assert np.hypot(x - pref[0], y - pref[1]) <= np.sqrt(res.fun) + 1e-5


def _minimax(W: np.ndarray, poly: np.ndarray) -> float:
    """min over x in the polygon (vertices, anticlockwise) of max_i c_i - n_i . x (linprog)."""
    m = len(W)
    # variables (x, y, d): minimise d; c_i - n_i . x <= d; polygon edges a_k . x <= b_k
    a_ub = [np.r_[-W[i, :2], -1.0] for i in range(m)]
    b_ub = [-W[i, 2] for i in range(m)]
    for k in range(len(poly)):
        e = poly[(k + 1) % len(poly)] - poly[k]
        normal = np.array([e[1], -e[0]])
        a_ub.append(np.r_[normal, 0.0])
        b_ub.append(normal @ poly[k])
    res = linprog([0, 0, 1], A_ub=np.array(a_ub), b_ub=np.array(b_ub),
                  bounds=[(None, None)] * 3, method="highs")
    assert res.success
    return float(res.fun)


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), m=st.integers(2, 8))
def test_least_violation_is_the_minimax_velocity(seed: int, m: int) -> None:
    rng = np.random.default_rng(seed)
    ang = rng.uniform(0, 2 * np.pi, m)
    W = np.column_stack([np.cos(ang), np.sin(ang), rng.uniform(0.2, 1.5, m)])  # often empty
    radius = 1.0
    got, x, y = kernel.lp_closest(W, m, radius, 0.1, 0.0, False)
    if got == m:
        return
    x, y = kernel.lp_least_violation(W, m, got, radius, x, y, np.zeros((m, 3)))
    assert np.hypot(x, y) <= radius + 1e-9
    worst = float(np.max(W[:, 2] - W[:, :2] @ (x, y)))
    k = 256
    phi = np.arange(k) * 2 * np.pi / k
    ring = np.column_stack([np.cos(phi), np.sin(phi)])
    inscribed = _minimax(W, ring * radius)  # a smaller region: an upper bound
    circumscribed = _minimax(W, ring * radius / math.cos(math.pi / k))  # a lower bound
    assert circumscribed - 1e-7 <= worst <= inscribed + 1e-7


# ----------------------------------------------------------------------- robots
def _crossing(backend: str, avoidance: bool) -> tuple[list, float]:
    """Three robots: two head-on along y = 5, one crossing them along x = 5."""
    world = World((), size=(10.0, 10.0)) if backend == "physics" else KinematicWorld(1 / 60)
    paths = [np.array([[1.0, 5.0], [9.0, 5.0]]), np.array([[9.0, 5.02], [1.0, 5.02]]),
             np.array([[5.0, 1.0], [5.0, 9.0]])]
    noise = OdometryNoise(0.001, 0.0005, 0.0005, 0.0005)
    robots, ests = [], []
    for i, path in enumerate(paths):
        pose = (*path[0], float(np.arctan2(*(path[1] - path[0])[::-1])))
        robots.append(make_robot(backend, world, pose, odometry_noise=noise,
                                 rng=np.random.default_rng(i)))
        ests.append(PoseEstimator(pose, 1e-4, odometry_noise=noise, fix_rate=1.0, fix_std=0.05,
                                  rng=np.random.default_rng(10 + i)))
    closest = [math.inf]

    def on_tick(t, true, est) -> None:
        for a in range(3):
            for b in range(a + 1, 3):
                closest[0] = min(closest[0], float(np.hypot(*(true[a, :2] - true[b, :2]))))

    reps = drive(world, robots, ests, paths, params=PursuitParams(avoidance=avoidance),
                 max_time=100.0, on_tick=on_tick)
    if backend == "physics":
        world.close()
    return reps, closest[0]


@pytest.mark.parametrize("backend", ["kinematic", "physics"])
def test_robots_on_collision_courses_avoid_each_other(backend: str) -> None:
    reps, closest = _crossing(backend, True)
    assert [r.status for r in reps] == ["arrived"] * 3
    assert [r.robot_contacts for r in reps] == [0, 0, 0]
    assert closest > 2 * 0.2163  # their footprints never met
    blind, closest_blind = _crossing(backend, False)
    assert sum(r.robot_contacts for r in blind) >= 2  # without ORCA they collide
    assert closest_blind < 2 * 0.2163
