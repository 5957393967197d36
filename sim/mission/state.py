"""The state of a mission: what is fixed before the robots move, and what changes as they do.

The paper's Algorithm 1 has offline computations (lines 1-8: areas, subareas, communication GPs,
meeting plan) and online ones (lines 9-18: plan, drive, measure, meet, per area). A mission keeps
them apart in two records, as dm_control keeps physics, task and loop apart:

* :class:`Offline` (frozen): the world's products (:class:`WorldProducts`: grid, areas,
  obstacles, communication map, meeting plan), shared by every run of the world in a process,
  and the run's own draws that never change afterwards (the true field and its values at the
  free cells, the attackers, sb^r of every meeting, the seeds of the random streams);
* :class:`MissionState` (mutable): the simulated world with the robots in it, their poses, what
  every robot has measured and believes (:class:`RobotState`), the faults so far, the meetings
  so far, the time, and how many children of each random stream have been drawn.

The stages of the loop (:mod:`rmipp.sim.mission.stages`, :mod:`rmipp.sim.mission.meeting`,
:mod:`rmipp.sim.mission.metrics`) read the first and change the second. Copying a
:class:`MissionState` while sharing the :class:`Offline` it refers to is all it takes to resume
a run from a saved point (:mod:`rmipp.sim.mission.fork`).

Randomness: one :class:`numpy.random.SeedSequence` per run, split into the named
:data:`STREAMS`. A stream that is drawn from repeatedly (a fresh generator per area for the GP
fits, per meeting for the rounds and the consensus) gives its k-th child,
``SeedSequence(seed, spawn_key=(stream, k))``, exactly what the k-th ``spawn(1)`` of the stream
gives; the state counts the children taken (:meth:`MissionState.next_seed`), so the offline
record holds seeds only and never changes.
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from rmipp.planning.gp import GPPosterior, Hyperparameters, condition
from rmipp.planning.grid import Grid
from rmipp.planning.meetings import AreaMeeting, MeetingPlan
from rmipp.sim.mission.faults import MissionFaults, Reading
from rmipp.sim.mission.results import MeetingOutcome
from rmipp.sim.mission.scenario import Scenario
from rmipp.sim.physics.comms import CommunicationMap, RadioModel
from rmipp.sim.physics.control import ControllerParams, Robot
from rmipp.sim.physics.field import Injection, ScalarField, Sensor
from rmipp.sim.physics.localization import PoseEstimator
from rmipp.sim.physics.world import Box, World

if TYPE_CHECKING:  # the fusion module builds on RobotState; only its type is needed here
    from rmipp.sim.mission.fusion import TeamFusion

__all__ = [
    "STREAMS",
    "MissionState",
    "Offline",
    "Reading",
    "RobotState",
    "Streams",
    "Timer",
    "WorldProducts",
]

#: Named random streams of a mission: stream ``k`` is child ``k`` of ``SeedSequence(seed)``.
STREAMS = (
    "field",
    "knowledge",
    "meetings",
    "survey",
    "rounds",
    "consensus",
    "fits",
    "robots",
)


@dataclass(frozen=True)
class Streams:
    """The seeds of a run's named random streams (:data:`STREAMS`), children of ``seed``."""

    seed: int

    def root(self, name: str) -> np.random.SeedSequence:
        """The stream ``name`` itself: ``SeedSequence(seed).spawn(len(STREAMS))[k]``."""
        return np.random.SeedSequence(self.seed, spawn_key=(STREAMS.index(name),))

    def child(self, name: str, index: int) -> np.random.SeedSequence:
        """Child ``index`` of the stream ``name``: what its ``index + 1``-th ``spawn(1)`` gives."""
        return np.random.SeedSequence(self.seed, spawn_key=(STREAMS.index(name), int(index)))


class Timer:
    """Wall-clock seconds per mission stage (reported only, never used in a decision)."""

    def __init__(self) -> None:
        self.seconds: dict[str, float] = {}

    @contextmanager
    def __call__(self, stage: str) -> Iterator[None]:
        start = time.perf_counter()
        try:
            yield
        finally:
            self.seconds[stage] = self.seconds.get(stage, 0.0) + time.perf_counter() - start


@dataclass
class RobotState:
    """What one robot knows: its own readings and its current hyperparameter estimate."""

    name: str
    attacked: bool
    hyper: Hyperparameters
    positions: list[NDArray[np.float64]] = field(default_factory=list)
    values: list[NDArray[np.float64]] = field(default_factory=list)
    own_readings: int = 0
    fits_converged: int = 0
    fits_fallback: int = 0
    fits_bound: int = 0
    stuck: int = 0
    parked: int = 0
    recoveries: int = 0
    skipped: int = 0
    robot_contacts: int = 0
    distance: float = 0.0
    tracking: list[float] = field(default_factory=list)
    localization: list[float] = field(default_factory=list)

    def data(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """All readings so far: (k, 2) estimated positions and (k,) values."""
        return np.concatenate(self.positions), np.concatenate(self.values)

    def posterior(self) -> GPPosterior:
        """The robot's GP posterior from all its readings under its hyperparameters (eqs. 1-2)."""
        x, y = self.data()
        return condition(x, y, self.hyper)


@dataclass(frozen=True)
class WorldProducts:
    """What belongs to the world, the radio and the team, not to one run (Algorithm 1, lines
    1-8): built once per world and process and shared by every run of it.

    Attributes
    ----------
    grid : the grid G_d with its motion graph.
    areas : cell indices of each of the m areas (line 2).
    free : indices of the free cells (the locations of interest).
    boxes : the obstacles.
    cell_sqdist : (N, N) squared distances between cell centres, read-only; None when the
        information gains are local (``planning.gain_approximation``), which need none.
    radio : the true radio (COST 231 multi-wall).
    comm : the communication GPs (paper III-B, eq. 7) and ``comm_error`` their mean absolute
        error against the true radio.
    plan : the offline meeting plan (lines 5-8, eq. 9); None with a single area.
    lo, hi : the lower (0, 0) and upper (width, depth) corners of the world.
    """

    grid: Grid
    areas: tuple[NDArray[np.intp], ...]
    free: NDArray[np.intp]
    boxes: tuple[Box, ...]
    cell_sqdist: NDArray[np.float64] | None
    radio: RadioModel
    comm: CommunicationMap
    comm_error: float
    plan: MeetingPlan | None
    lo: NDArray[np.float64]
    hi: NDArray[np.float64]

    def meeting(self, area: int) -> AreaMeeting | None:
        """The planned meeting at the end of ``area``; None after the last area (or no plan)."""
        if self.plan is None or area >= len(self.plan.meetings):
            return None
        return self.plan.meetings[area]


@dataclass(frozen=True)
class Offline:
    """Everything a run fixes before its robots move (a frozen record; module doc).

    Attributes
    ----------
    scenario : the validated scenario; ``rule`` the consensus rule of this run (``"wmsr"``,
        resilient R, or ``"linear"``, non-resilient NR), read first at the first meeting.
    seed : the run's seed; ``streams`` the seeds of its named random streams.
    names, attackers, attacked : the robots, the indices of the compromised ones and a flag
        per robot.
    world : the world's products (:class:`WorldProducts`).
    field : the true field (a GP sample, or a raster of ``[field] source = "raster"``);
        ``true_signal``, ``true_length`` the s_k and l_k it was drawn with, for a raster the
        full-field fit that stands in for them (:mod:`rmipp.sim.mission.field_source`);
        ``truth`` its values at the free cells (what err(y) is scored against).
    random_subareas : sb^r of every planned meeting (paper Table II), drawn per run.
    controller : the pure-pursuit settings of the team.
    """

    scenario: Scenario
    seed: int
    rule: str
    streams: Streams
    names: tuple[str, ...]
    attackers: tuple[int, ...]
    attacked: tuple[bool, ...]
    world: WorldProducts
    field: ScalarField
    true_signal: float
    true_length: float
    truth: NDArray[np.float64]
    random_subareas: tuple[int, ...]
    controller: ControllerParams

    @property
    def n(self) -> int:
        """Team size."""
        return len(self.names)

    @property
    def F(self) -> int:
        """Attackers the meetings are planned to tolerate (``consensus.F``)."""
        return int(self.scenario.consensus.F)

    @property
    def budget(self) -> float | None:
        """The planning budget per robot and area (eq. 10); None when unlimited."""
        budget = self.scenario.planning.budget
        return None if math.isinf(budget) else budget


@dataclass
class MissionState:
    """Everything the online loop changes (module doc).

    Attributes
    ----------
    world : the simulated world the robots drive in (its own PyBullet client; ray casts of
        the radio go through it). :meth:`close` releases it.
    robots : what every robot has measured and believes.
    sensors, injections : every robot's sensor, and the false-data injection of the
        compromised ones (paper III-A, or the colluders' smooth bias of ``[attack] shape``),
        with their random streams.
    drivers, estimators : every robot's drive and pose estimator.
    poses, est_poses : (n, 3) true and estimated poses (x, y, yaw) at the end of the last drive.
    faults : the faults injected so far and their log (``[faults]``).
    fusion : map fusion past the paper (``[fusion]``), or None.
    placement_rng : draws random placements (``planning.placement = "random"``).
    timer : wall-clock seconds per stage (reported, never used in a decision).
    t : simulated mission time (s).
    meetings : the record of every meeting so far.
    drawn : children taken so far of the streams that are drawn from repeatedly.
    """

    world: World
    robots: list[RobotState]
    sensors: list[Sensor]
    injections: dict[int, Injection]
    drivers: list[Robot]
    estimators: list[PoseEstimator]
    poses: NDArray[np.float64]
    est_poses: NDArray[np.float64]
    faults: MissionFaults
    fusion: TeamFusion | None
    placement_rng: np.random.Generator
    timer: Timer = field(default_factory=Timer)
    t: float = 0.0
    meetings: list[MeetingOutcome] = field(default_factory=list)
    drawn: dict[str, int] = field(default_factory=dict)

    def next_seed(self, streams: Streams, name: str) -> np.random.SeedSequence:
        """The next child of the stream ``name`` (a fresh one at every call)."""
        index = self.drawn.get(name, 0)
        self.drawn[name] = index + 1
        return streams.child(name, index)

    def close(self) -> None:
        """Release the simulated world."""
        self.world.close()
