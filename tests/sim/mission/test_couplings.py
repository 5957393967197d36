"""The mission's couplings: where readings are tagged, what they sense, and the injection.

The design's central claim is that tracking error reaches the GP and the consensus through the
measurement locations: a robot senses the field at its TRUE position, tags the reading with its
ESTIMATED position, and a compromised robot's readings carry ``m + epsilon``,
``epsilon ~ U(a, b)`` (paper section III-A). These tests drive short kinematic missions and
look only through public seams, so that they hold however the mission is split into modules:

* :func:`run_mission`, :func:`load_scenario`, :func:`with_overrides` and the result's robots;
* an observer (:mod:`rmipp.sim.mission.observer`) that copies the poses of every control tick
  and every batch of readings as the mission reports them;
* the sensor class (``Sensor.measure`` wrapped to log its input points and its clean output)
  and the pose estimator's constructor (its ``initial_pose`` moved by a known bias), patched on
  the classes themselves. The drive is the production one: with exact odometry and dead
  reckoning an estimate that starts BIAS off the true start stays BIAS off it (the same
  increments are added to both), so the estimate is true + BIAS throughout.

Independent oracles: the field itself (``GaussianField.value``) at the logged true positions,
the GP posterior recomputed with :func:`rmipp.planning.gp.condition` from the reported data,
and a second run with the same seed and the bias or the attack switched off.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from rmipp.planning.gp import Hyperparameters, condition
from rmipp.sim.mission.loop import run_mission
from rmipp.sim.mission.observer import NullObserver
from rmipp.sim.mission.results import MissionResult
from rmipp.sim.mission.scenario import Scenario, load_scenario, with_overrides
from rmipp.sim.physics.field import Sensor
from rmipp.sim.physics.localization import PoseEstimator

SCENARIOS = Path(__file__).resolve().parents[3] / "scenarios"

#: The known localisation bias (m) of the biased estimator: est = true + BIAS.
BIAS = np.array([0.3, -0.2])

#: One area (plans depend only on the seed), kinematic robots with exact odometry and dead
#: reckoning (the estimate is the true pose up to rounding), every control tick observed.
BASE = {
    "motion.backend": "kinematic",
    "motion.noise_scale": 0.0,
    "localization.kind": "odometry",
    "localization.fix_rate": 0.0,
    "planning.areas": 1,
    "recording.pose_rate": 20.0,
    "motion.control_rate": 20.0,
    "knowledge.pilot_measurements": 0,
}


@dataclasses.dataclass
class Batch:
    """One batch of readings as reported to the observer, with what the sensor saw."""

    robot: int
    times: np.ndarray
    positions: np.ndarray  # the reported (stored) locations
    values: np.ndarray  # the reported (stored) values
    attacked: bool
    true: np.ndarray  # true positions at the reading times (from on_poses)
    est: np.ndarray  # estimated positions at the reading times (from on_poses)
    sensed_at: np.ndarray | None = None  # the points the sensor was given
    clean: np.ndarray | None = None  # the sensor's own output, before any injection


class Capture(NullObserver):
    """Copies the poses of every tick, the readings, the plans and the consensus inputs."""

    def __init__(self) -> None:
        self.poses: dict[float, tuple[np.ndarray, np.ndarray]] = {}
        self.raw: list[dict[str, Any]] = []
        self.plans: dict[int, np.ndarray] = {}
        self.consensus: list[np.ndarray] = []
        self.setup: dict[str, Any] = {}

    def on_setup(self, **kw: Any) -> None:
        self.setup = {k: np.array(v, copy=True) if isinstance(v, np.ndarray) else v
                      for k, v in kw.items()}

    def on_poses(self, *, t: float, true_poses: np.ndarray, est_poses: np.ndarray) -> None:
        self.poses[t] = (np.array(true_poses, copy=True), np.array(est_poses, copy=True))

    def on_plan(self, *, t, area, robot, path, q, gain) -> None:
        self.plans[robot] = np.array(path, copy=True)

    def on_measurements(self, *, t, robot, positions, values, attacked, times=None) -> None:
        self.raw.append(
            {"robot": robot, "positions": np.array(positions, copy=True),
             "values": np.array(values, copy=True), "attacked": attacked,
             "times": np.array(times, copy=True)}
        )

    def on_consensus(self, *, t, meeting, values, rule, converged, probability=None) -> None:
        self.consensus.append(np.array(values, copy=True))


@dataclasses.dataclass
class Run:
    result: MissionResult
    batches: list[Batch]
    capture: Capture
    field: Any  # the ground-truth field the sensors read

    def robot(self, i: int) -> Batch:
        """All readings of robot i, concatenated in time order."""
        mine = [b for b in self.batches if b.robot == i]
        assert mine, f"robot {i} took no readings"
        cat = {f.name: np.concatenate([getattr(b, f.name) for b in mine])
               for f in dataclasses.fields(Batch) if f.name not in ("robot", "attacked")}
        return Batch(robot=i, attacked=mine[0].attacked, **cat)


def _mission(scenario: Scenario, *, bias: np.ndarray | None = None, seed: int = 1) -> Run:
    """Run ``scenario`` with a logging sensor (and, given ``bias``, estimators that start
    ``bias`` off the robots' true starts)."""
    sensed: list[tuple[Any, np.ndarray, np.ndarray]] = []
    measure = Sensor.measure
    init = PoseEstimator.__init__

    def logging_measure(self, true_points):
        values = measure(self, true_points)
        sensed.append((self.field, np.array(true_points, dtype=float), np.array(values)))
        return values

    def biased_init(self, initial_pose, *args, **kwargs):
        pose = np.array(initial_pose, dtype=float)
        pose[:2] += bias
        init(self, pose, *args, **kwargs)

    capture = Capture()
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(Sensor, "measure", logging_measure)
        if bias is not None:
            mp.setattr(PoseEstimator, "__init__", biased_init)
        result = run_mission(scenario, seed=seed, observer=capture)
    batches = []
    for raw in capture.raw:
        ticks = [capture.poses[t] for t in raw["times"].tolist()]  # exact times of readings
        true = np.array([tp[raw["robot"], :2] for tp, _ in ticks])
        est = np.array([ep[raw["robot"], :2] for _, ep in ticks])
        batches.append(Batch(raw["robot"], raw["times"], raw["positions"], raw["values"],
                             raw["attacked"], true, est))
    # Pair every batch with the sensor call that was given exactly its true positions.
    for batch in batches:
        calls = [c for c in sensed if c[1].shape == batch.true.shape and
                 np.array_equal(c[1], batch.true)]
        assert len(calls) == 1, f"robot {batch.robot}: {len(calls)} sensor calls at its poses"
        batch.sensed_at, batch.clean = calls[0][1], calls[0][2]
    fields = {id(f): f for f, _, _ in sensed}
    assert len(fields) == 1, "the sensors read one field"
    return Run(result, batches, capture, next(iter(fields.values())))


def _scenario(extra: dict[str, Any]) -> Scenario:
    return with_overrides(load_scenario(SCENARIOS / "quickstart.toml"), {**BASE, **extra})


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("RMIPP_CACHE", str(tmp_path_factory.mktemp("cache")))
        yield


# ---------------------------------------------------------------- localisation coupling
@pytest.fixture(scope="module")
def located(cache) -> tuple[Run, Run]:
    """Same seed, noise-free sensor: (biased estimator, perfect dead reckoning)."""
    scenario = _scenario({"field.noise": 0.0, "attack.robots": []})
    return _mission(scenario, bias=BIAS), _mission(scenario)


def test_readings_are_tagged_with_the_estimate_and_sensed_at_the_true_position(located):
    biased, _ = located
    n = biased.result.n
    for i in range(n):
        r = biased.robot(i)
        assert len(r.values) >= 5
        # the biased estimator is what it claims: est = true + BIAS at every reading
        np.testing.assert_allclose(r.est - r.true, np.broadcast_to(BIAS, r.true.shape),
                                   atol=1e-9)
        # stored locations are the estimates, bit for bit
        np.testing.assert_array_equal(r.positions, r.est)
        # the sensor was given the true positions, and the values are the field there
        np.testing.assert_array_equal(r.sensed_at, r.true)
        np.testing.assert_allclose(r.values, biased.field.value(r.true), rtol=0, atol=1e-12)
        # ... which is not the field at the stored locations (the bias is visible in values)
        assert np.max(np.abs(r.values - biased.field.value(r.positions))) > 1e-2


def _gp_summary(result: MissionResult, run: Run, i: int, x: np.ndarray, y: np.ndarray,
                noise: float) -> tuple[float, float]:
    """(err_field, mean_variance) of robot i recomputed from data (x, y)."""
    outcome = result.robots[i]
    hyper = Hyperparameters(outcome.signal, outcome.length, noise)
    free = ~run.capture.setup["blocked"].astype(bool)
    centres = run.capture.setup["centres"][free]
    mean, var = condition(x, y, hyper).predict(centres, return_var=True)
    truth = run.capture.setup["true_field"][free]
    return float(np.abs(mean - truth).mean()), float(var.mean())


def test_the_gp_learns_from_the_estimated_locations(located):
    """The robots' maps (err_field, mean_variance of the result) are the GP on the estimated
    locations with the reported values, not on the true sensing positions."""
    biased, _ = located
    noise = load_scenario(SCENARIOS / "quickstart.toml").knowledge.prior_noise
    for i, outcome in enumerate(biased.result.robots):
        r = biased.robot(i)
        assert outcome.measurements == len(r.values)
        err, var = _gp_summary(biased.result, biased, i, r.positions, r.values, noise)
        assert outcome.err_field == pytest.approx(err, rel=1e-9, abs=1e-12)
        assert outcome.mean_variance == pytest.approx(var, rel=1e-9, abs=1e-12)
        err_true, var_true = _gp_summary(biased.result, biased, i, r.true, r.values, noise)
        assert abs(err_true - err) + abs(var_true - var) > 1e-6, "the bias must show in the map"


def test_removing_the_localisation_error_removes_the_offset_of_the_locations(located):
    """Same seed, bias off: the plans are the same, the locations become the sensing points.

    The robot drives its ESTIMATE along the plan, so in both runs the stored locations follow
    the plan; what the bias moves is where the values are sensed. Per reading, location minus
    sensing point is the bias in the biased run and zero without it.
    """
    biased, clean = located
    for i in range(biased.result.n):
        np.testing.assert_array_equal(biased.capture.plans[i], clean.capture.plans[i])
        b, c = biased.robot(i), clean.robot(i)
        np.testing.assert_allclose(b.positions - b.true, np.broadcast_to(BIAS, b.true.shape),
                                   atol=1e-9)
        np.testing.assert_allclose(c.positions - c.true, 0.0, atol=1e-9)
        np.testing.assert_allclose(c.values, clean.field.value(c.positions), atol=1e-9)
        # one reading per waypoint in both runs: the k-th sensing points differ by the bias
        # up to where on the way past a waypoint the reading was triggered
        assert len(b.values) == len(c.values)
        shift = (b.true - c.true) + BIAS
        assert np.median(np.linalg.norm(shift, axis=1)) < 0.1, shift


# ---------------------------------------------------------------- false-data injection
@pytest.fixture(scope="module")
def attacked(cache) -> tuple[Run, Run, tuple[float, float]]:
    """Same seed, quickstart's attacker (robot 0, epsilon ~ U(2, 4)): (attack on, attack off)."""
    on = _scenario({})
    assert on.attackers == (0,)
    assert on.attack.behaviour == "paper"  # its consensus history[0] is its own fit
    off = with_overrides(on, {"attack.robots": []})
    return _mission(on), _mission(off), on.attack.injection


def test_attacked_readings_carry_the_injection_and_honest_ones_do_not(attacked):
    on, _, (low, high) = attacked
    for i in range(on.result.n):
        r = on.robot(i)
        assert len(r.values) >= 10
        np.testing.assert_array_equal(r.sensed_at, r.true)
        offset = r.values - r.clean
        if i in on.result.attackers:
            assert r.attacked
            assert on.result.robots[i].attacked
            assert np.all(offset >= low)
            assert np.all(offset <= high)
            # an independent draw per reading, not one constant shift
            assert np.ptp(offset) > 0.25 * (high - low), offset
        else:
            assert not r.attacked
            np.testing.assert_array_equal(offset, 0.0)


def test_the_attack_is_the_only_difference_in_the_readings(attacked):
    """Same seed with the attack off: same paths, same clean readings; the attacker's stored
    values differ from them by the injection, the honest robots' not at all."""
    on, off, (low, high) = attacked
    for i in range(on.result.n):
        a, b = on.robot(i), off.robot(i)
        np.testing.assert_array_equal(a.positions, b.positions)
        np.testing.assert_array_equal(a.clean, b.values)
        if i in on.result.attackers:
            assert np.all((a.values - b.values >= low) & (a.values - b.values <= high))
        else:
            np.testing.assert_array_equal(a.values, b.values)


def test_the_attacked_robot_fits_different_hyperparameters(attacked):
    """The (s_k, l_k) each robot brings to the first meeting (its own maximum-likelihood fit,
    the first row of the consensus history) change with the attack only for the attacker."""
    on, off, _ = attacked
    fit_on, fit_off = on.capture.consensus[0][0], off.capture.consensus[0][0]
    for i in range(on.result.n):
        if i in on.result.attackers:
            assert np.all(np.abs(fit_on[i] - fit_off[i]) > 1e-3), (fit_on[i], fit_off[i])
        else:
            np.testing.assert_array_equal(fit_on[i], fit_off[i])
