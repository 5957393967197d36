"""The physical world: a PyBullet client with a ground plane and static box obstacles.

One :class:`World` owns one PyBullet client in ``p.DIRECT`` mode; every call passes its
``physicsClientId``, so several worlds in one process never interfere. The engine runs with a
fixed time step, a fixed number of solver iterations and deterministic overlapping pairs, so two
runs of the same scenario give bit-identical trajectories. There is no wall clock: ``World.time``
is the number of steps times the time step.

:class:`Box` and :func:`obstacle_mask` (a pure analytic point-in-box test, usable without a
client) live in :mod:`rmipp.sim.physics.obstacles` and are re-exported here;
:meth:`World.count_obstacles` counts the obstacles crossed by line segments with
``p.rayTestBatch`` (the wall count of the COST 231 multi-wall model).

PyBullet is imported on the first use of a client (:func:`bullet`), not with this module, so
that the pure geometry (and scenario validation, which uses it) does not load it. A Monte Carlo
worker reuses its worlds across runs (:func:`reuse_worlds`, :func:`open_world`): a released
world loses its robots and its clock and is handed to the next run of the same world settings,
instead of a new client with its ground and obstacles being built for every run.
"""

from __future__ import annotations

import contextlib
import logging
import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rmipp.sim.physics.bullet import bullet, silenced_stdout
from rmipp.sim.physics.obstacles import Box, finite_pair, obstacle_mask


def __getattr__(name: str) -> Any:
    """``p``: the ``pybullet`` module, imported on first access (:func:`bullet`)."""
    if name == "p":
        return bullet()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = [
    "DEFAULT_RAY_HEIGHT",
    "Box",
    "World",
    "bullet",
    "obstacle_mask",
    "open_world",
    "reuse_worlds",
    "silenced_stdout",
]

logger = logging.getLogger(__name__)

#: Height (m) at which 2D query points are placed for :meth:`World.count_obstacles`: above the
#: robots (their chassis tops are below 0.15 m) and below the obstacle tops.
DEFAULT_RAY_HEIGHT = 0.5


class World:
    """A PyBullet world with a ground plane and static box obstacles.

    Parameters
    ----------
    obstacles : sequence of Box
        Static obstacles (mass 0).
    size : (width, height)
        Extent of the mission area (m): x in [0, width], y in [0, height]. Informational (no
        boundary walls); the ground plane is infinite.
    time_step : float
        Fixed physics time step (s). The default, 1/60 s with 10 solver iterations, moves the
        mean cross-track error of a mission-like 7-robot drive by at most 0.005 m against
        1/240 s (the former default) at a third of the CPU time; 1/60 s with 4 iterations or
        1/40 s move it by 0.012 m (benchmarks/physics_settings.py).
    gravity : float
        Gravitational acceleration (m/s^2), pointing down.
    solver_iterations : int
        Fixed number of constraint solver iterations per step.
    ray_height : float
        Height (m) to which 2D points are raised by :meth:`count_obstacles`. It must be above
        the robots and below the tops of the obstacles that should count; boxes lower than
        ``ray_height`` are never counted for 2D queries.
    ground_friction : float
        Lateral friction coefficient of the ground.

    Notes
    -----
    Engine settings: ``setPhysicsEngineParameter(fixedTimeStep=time_step,
    numSolverIterations=solver_iterations, deterministicOverlappingPairs=1)``, real-time
    simulation off. Two worlds stepped interleaved in one process give the same results as
    each stepped alone.
    """

    def __init__(
        self,
        obstacles: Sequence[Box] = (),
        *,
        size: tuple[float, float] = (20.0, 20.0),
        time_step: float = 1.0 / 60.0,
        gravity: float = 9.81,
        solver_iterations: int = 10,
        ray_height: float = DEFAULT_RAY_HEIGHT,
        ground_friction: float = 1.0,
    ) -> None:
        width, height = finite_pair(size, "World size")
        if width <= 0 or height <= 0:
            raise ValueError(f"World size must be positive (width, height), got {size!r}")
        time_step = float(time_step)
        if not math.isfinite(time_step) or not 0.0 < time_step <= 0.1:
            raise ValueError(f"time_step must be in (0, 0.1] seconds, got {time_step!r}")
        if int(solver_iterations) != solver_iterations or solver_iterations < 1:
            raise ValueError(
                f"solver_iterations must be an integer >= 1, got {solver_iterations!r}"
            )
        ray_height = float(ray_height)
        if not math.isfinite(ray_height) or ray_height <= 0.0:
            raise ValueError(f"ray_height must be a finite number > 0, got {ray_height!r}")
        obstacles = tuple(obstacles)
        for box in obstacles:
            if not isinstance(box, Box):
                raise ValueError(f"obstacles must be Box instances, got {box!r}")

        self.size: tuple[float, float] = (width, height)
        self.time_step: float = time_step
        self.ray_height: float = ray_height
        self.obstacles: tuple[Box, ...] = obstacles
        self._steps = 0
        self._client: int | None = None
        self._dynamic = 0
        self._robot_bodies: list[int] = []
        self._kinematic: list[Any] = []
        self._pool_key: tuple[Any, ...] | None = None  # set by open_world when reused

        p = bullet()
        with silenced_stdout():
            client = p.connect(p.DIRECT)
        if client < 0:  # pragma: no cover - pybullet failure
            raise RuntimeError("could not start a PyBullet DIRECT client")
        self._client = client
        cid = client
        p.resetSimulation(physicsClientId=cid)
        p.setRealTimeSimulation(0, physicsClientId=cid)
        p.setGravity(0.0, 0.0, -float(gravity), physicsClientId=cid)
        p.setPhysicsEngineParameter(
            fixedTimeStep=time_step,
            numSolverIterations=int(solver_iterations),
            numSubSteps=0,
            deterministicOverlappingPairs=1,
            physicsClientId=cid,
        )
        with silenced_stdout():
            plane = p.createCollisionShape(p.GEOM_PLANE, physicsClientId=cid)
            self.ground_id: int = p.createMultiBody(
                baseMass=0.0, baseCollisionShapeIndex=plane, physicsClientId=cid
            )
            p.changeDynamics(
                self.ground_id, -1, lateralFriction=float(ground_friction), physicsClientId=cid
            )
            ids = []
            for box in obstacles:
                shape = p.createCollisionShape(
                    p.GEOM_BOX,
                    halfExtents=[box.half_extents[0], box.half_extents[1], box.height / 2.0],
                    physicsClientId=cid,
                )
                body = p.createMultiBody(
                    baseMass=0.0,
                    baseCollisionShapeIndex=shape,
                    basePosition=[box.centre[0], box.centre[1], box.height / 2.0],
                    baseOrientation=p.getQuaternionFromEuler([0.0, 0.0, box.yaw]),
                    physicsClientId=cid,
                )
                ids.append(body)
        self.obstacle_ids: NDArray[np.int64] = np.asarray(ids, dtype=np.int64)
        # body unique id -> obstacle index (-1 for ground, robots and misses)
        top = max([self.ground_id, *ids]) + 1
        self._body_to_obstacle = np.full(top, -1, dtype=np.int64)
        self._body_to_obstacle[self.obstacle_ids] = np.arange(len(ids))
        logger.debug("world %d: %d obstacles, dt=%g", cid, len(ids), time_step)

    # ------------------------------------------------------------------ lifecycle
    @property
    def client(self) -> int:
        """The PyBullet physics client id (raises if the world is closed)."""
        if self._client is None:
            raise ValueError("this World is closed")
        return self._client

    @property
    def closed(self) -> bool:
        return self._client is None

    def close(self) -> None:
        """Disconnect the client. Idempotent.

        A world from :func:`open_world` while :func:`reuse_worlds` is on is released instead:
        :meth:`reset` and kept for the next :func:`open_world` of the same settings.
        """
        if self._client is None:
            return
        if self._pool_key is not None and _POOL.enabled:
            _POOL.release(self)
            return
        with contextlib.suppress(Exception):
            bullet().disconnect(physicsClientId=self._client)
        self._client = None

    def reset(self) -> None:
        """Remove every attached robot and set the clock to zero: the world as built.

        Physics robots' bodies are removed from the client (the ground and the obstacles keep
        their bodies); kinematic robots are forgotten. A robot attached afterwards starts in a
        world whose bodies, settings and clock are those of a new one
        (``tests/sim/physics/test_world.py`` compares the runs).
        """
        p = bullet()
        cid = self.client
        for body in reversed(self._robot_bodies):
            p.removeBody(body, physicsClientId=cid)
        self._robot_bodies.clear()
        self._kinematic.clear()
        self._dynamic = 0
        self._steps = 0

    def __enter__(self) -> World:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __del__(self) -> None:  # pragma: no cover - best effort
        with contextlib.suppress(Exception):
            self.close()

    # ------------------------------------------------------------------ stepping
    @property
    def time(self) -> float:
        """Simulated time (s): steps taken times the time step."""
        return self._steps * self.time_step

    @property
    def steps(self) -> int:
        """Number of physics steps taken."""
        return self._steps

    def attach(self, robot: Any) -> None:
        """Register a robot: physics robots (with a ``body_id``) make the world dynamic;
        others (kinematic robots, with ``step(dt)``) are advanced by :meth:`step`."""
        if hasattr(robot, "body_id"):
            # Robots are bodies: they collide with each other as with obstacles (and avoid
            # each other with ORCA, rmipp.sim.physics.kernel; contacts: robot_contact_pairs).
            self._robot_bodies.append(int(robot.body_id))
            self._dynamic += 1
        elif callable(getattr(robot, "step", None)):
            self._kinematic.append(robot)
        else:
            raise ValueError(f"cannot attach {robot!r}: neither a body nor a step(dt) method")

    @property
    def robot_bodies(self) -> tuple[int, ...]:
        """The body ids of the attached physics robots, in attachment order."""
        return tuple(self._robot_bodies)

    def robot_contact_pairs(self) -> set[tuple[int, int]]:
        """The pairs ``(a, b)``, ``a < b``, of attached physics robots (by attachment order)
        that touch now: PyBullet's contact points of the last step (``getContactPoints``)
        between their bodies."""
        if len(self._robot_bodies) < 2:
            return set()
        order = {body: k for k, body in enumerate(self._robot_bodies)}
        pairs = set()
        for point in bullet().getContactPoints(physicsClientId=self.client):
            a, b = order.get(point[1]), order.get(point[2])
            if a is not None and b is not None and a != b:
                pairs.add((min(a, b), max(a, b)))
        return pairs

    @property
    def kinematic_robots(self) -> tuple[Any, ...]:
        """The attached kinematic robots (advanced by :meth:`step`), in attachment order."""
        return tuple(self._kinematic)

    @property
    def has_bodies(self) -> bool:
        """Whether a physics robot is attached (then :meth:`step` runs the engine)."""
        return self._dynamic > 0

    def advance_clock(self, n: int) -> None:
        """Count ``n`` steps without moving anything (for a driver that integrates the
        kinematic robots itself, :mod:`rmipp.sim.physics.team_drive`; no physics bodies)."""
        if self._dynamic:
            raise ValueError("advance_clock needs a world without physics robots")
        self._steps += int(n)

    def step(self, n: int = 1) -> None:
        """Advance the simulation by ``n`` fixed time steps.

        The physics engine is stepped only when a physics robot is attached (static boxes do
        not move); attached kinematic robots are advanced by ``n * time_step``.
        """
        if int(n) != n or n < 0:
            raise ValueError(f"n must be an integer >= 0, got {n!r}")
        cid = self.client
        if self._dynamic:
            step = bullet().stepSimulation
            for _ in range(int(n)):
                step(physicsClientId=cid)
        if n:
            for robot in self._kinematic:
                robot.step(int(n) * self.time_step)
        self._steps += int(n)

    # ------------------------------------------------------------------ queries
    def _lift(self, points: ArrayLike, name: str) -> NDArray[np.float64]:
        arr = np.asarray(points, dtype=float)
        if arr.ndim != 2 or arr.shape[1] not in (2, 3):
            raise ValueError(f"{name} must have shape (k, 2) or (k, 3), got {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"{name} must be finite")
        if arr.shape[1] == 2:
            arr = np.column_stack([arr, np.full(len(arr), self.ray_height)])
        return arr

    def _inside(self, pts: NDArray[np.float64]) -> NDArray[np.bool_]:
        """inside[i, j]: point i lies in the (closed) solid of obstacle j."""
        inside = np.zeros((len(pts), len(self.obstacles)), dtype=bool)
        for j, box in enumerate(self.obstacles):
            in_z = (pts[:, 2] >= 0.0) & (pts[:, 2] <= box.height)
            inside[:, j] = in_z & obstacle_mask(pts[:, :2], (box,))
        return inside

    def count_obstacles(
        self, a: ArrayLike, b: ArrayLike, *, num_threads: int = 1
    ) -> NDArray[np.int64]:
        """Number of distinct obstacles crossed by each segment ``a[i] -> b[i]``.

        The wall count of the COST 231 multi-wall model. Rays are cast with
        ``p.rayTestBatch(..., reportHitNumber=k)`` for k = 0, 1, ... (each call returns the
        k-th hit of every ray, one hit per body, in no particular order) in batches of at
        most ``p.MAX_RAY_INTERSECTION_BATCH_SIZE - 1`` rays (the largest batch pybullet
        3.2.7 accepts), re-casting only the rays that still hit, until none has a k-th hit.
        Only obstacle bodies are counted (robots and the ground are ignored). A ray that
        starts inside a box does not report that box, so boxes containing the start point are
        added from the analytic containment test: the count is correct for endpoints inside
        boxes too (a segment with both ends inside the same box counts it once). Bullet
        decides segments that graze a box (within about 1 mm of its boundary) with that
        tolerance.

        Parameters
        ----------
        a, b : array (k, 2) or (k, 3)
            Segment endpoints (m). 2D points are raised to ``self.ray_height``, above the
            robots and below the obstacle tops, so robots are never counted.
        num_threads : int
            Threads used by Bullet for each batch (results do not depend on it).

        Returns
        -------
        ndarray of int64, shape (k,)
        """
        pa = self._lift(a, "a")
        pb = self._lift(b, "b")
        if pa.shape[0] != pb.shape[0]:
            raise ValueError(f"a and b must hold as many points, got {len(pa)} and {len(pb)}")
        k = len(pa)
        n_obs = len(self.obstacles)
        if k == 0 or n_obs == 0:
            return np.zeros(k, dtype=np.int64)
        p = bullet()
        cid = self.client
        hit = self._inside(pa)  # (k, n_obs); boxes containing the start are crossed
        degenerate = np.all(pa == pb, axis=1)
        # pybullet 3.2.7 accepts at most MAX_RAY_INTERSECTION_BATCH_SIZE - 1 rays per call
        batch = int(p.MAX_RAY_INTERSECTION_BATCH_SIZE) - 1
        active = np.flatnonzero(~degenerate)
        number = 0
        while active.size:
            bodies = np.empty(active.size, dtype=np.int64)
            for start in range(0, active.size, batch):
                idx = active[start : start + batch]
                res = p.rayTestBatch(
                    pa[idx].tolist(),
                    pb[idx].tolist(),
                    numThreads=int(num_threads),
                    reportHitNumber=number,
                    physicsClientId=cid,
                )
                bodies[start : start + idx.size] = np.fromiter(
                    (r[0] for r in res), dtype=np.int64, count=idx.size
                )
            got = bodies >= 0
            ids = bodies[got]
            obstacle = np.full(ids.shape, -1, dtype=np.int64)
            known = ids < len(self._body_to_obstacle)
            obstacle[known] = self._body_to_obstacle[ids[known]]
            rows = active[got]
            is_obs = obstacle >= 0
            hit[rows[is_obs], obstacle[is_obs]] = True
            active = rows
            number += 1
        return hit.sum(axis=1).astype(np.int64)


class _WorldPool:
    """The worlds of this process released for reuse, by their settings (see
    :func:`open_world`); at most :attr:`limit` are kept, the most recently released first."""

    limit = 4

    def __init__(self) -> None:
        self.enabled = False
        self.idle: list[World] = []

    def take(self, key: tuple[Any, ...]) -> World | None:
        for i, world in enumerate(self.idle):
            if world._pool_key == key:
                return self.idle.pop(i)
        return None

    def release(self, world: World) -> None:
        try:
            world.reset()
        except Exception:  # a world that cannot be reset is not kept
            world._pool_key = None
            world.close()
            return
        self.idle.insert(0, world)
        for extra in self.idle[self.limit :]:
            extra._pool_key = None
            extra.close()
        del self.idle[self.limit :]

    def clear(self) -> None:
        for world in self.idle:
            world._pool_key = None
            world.close()
        self.idle.clear()


_POOL = _WorldPool()


def reuse_worlds(enabled: bool = True) -> None:
    """Turn the reuse of worlds in this process on (a Monte Carlo worker) or off (the default;
    turning it off closes the worlds kept)."""
    _POOL.enabled = bool(enabled)
    if not enabled:
        _POOL.clear()


def open_world(obstacles: Sequence[Box] = (), **settings: Any) -> World:
    """A :class:`World` of ``obstacles`` and ``settings`` (the keyword arguments of
    :class:`World`): a released one of the same obstacles and settings when :func:`reuse_worlds`
    is on and one is kept (reset: no robot, clock at zero), else a new one.

    Its :meth:`World.close` releases it for the next call while reuse is on.
    """
    if not _POOL.enabled:
        return World(obstacles, **settings)
    key = (tuple(obstacles), tuple(sorted(settings.items())))
    world = _POOL.take(key)
    if world is None:
        world = World(obstacles, **settings)
        world._pool_key = key
    return world
