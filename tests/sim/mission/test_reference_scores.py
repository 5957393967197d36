"""The other readings in the record (sim.mission.reference_scores): per robot against the
reference hyperparameters, the centralised baseline in every run and the same as fusion's."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from rmipp.planning.gp import Hyperparameters, condition
from rmipp.sim.mission.loop import run_mission
from rmipp.sim.mission.reference_scores import REFERENCE_ERRORS, robot_reference_errors
from rmipp.sim.mission.results import MissionResult
from rmipp.sim.mission.scenario import load_scenario, with_overrides
from rmipp.sim.mission.state import RobotState

ROOT = Path(__file__).resolve().parents[3]


def _quick(**overrides):
    sc = load_scenario(ROOT / "scenarios" / "quickstart.toml")
    return with_overrides(sc, {"motion.backend": "kinematic", **overrides})


def _robot(hyper: Hyperparameters) -> RobotState:
    rng = np.random.default_rng(0)
    x = rng.uniform(0, 8, (30, 2))
    y = np.sin(x[:, 0]) + 0.05 * rng.standard_normal(30)
    return RobotState("r", False, hyper, [x[:10], x[10:]], [y[:10], y[10:]])


def test_zero_when_the_robot_learned_the_reference():
    cells = np.stack(np.meshgrid(np.arange(8) + 0.5, np.arange(8) + 0.5), -1).reshape(-1, 2)
    robot = _robot(Hyperparameters(1.1, 2.2, 0.1))
    errors = robot_reference_errors(robot, cells, 1.1, 2.2)
    assert errors == {"err_mean_reference": 0.0, "bias_signal": 0.0, "bias_length": 0.0}
    errors = robot_reference_errors(robot, cells, 1.5, 3.0)
    x, y = robot.data()
    expected = np.mean(np.abs(condition(x, y, robot.hyper).mean(cells)
                              - condition(x, y, Hyperparameters(1.5, 3.0, 0.1)).mean(cells)))
    assert errors["err_mean_reference"] == pytest.approx(expected)
    assert errors["bias_signal"] == pytest.approx(-0.4)
    assert errors["bias_length"] == pytest.approx(-0.8)


@pytest.fixture(scope="module")
def runs():
    plain = run_mission(_quick(), seed=3)
    fused = run_mission(_quick(**{"fusion.method": "naive"}), seed=3)
    return plain, fused


def test_every_record_has_the_readings_and_they_round_trip(runs):
    plain, _ = runs
    data = json.loads(json.dumps(plain.to_dict()))
    for robot in data["robots"]:
        assert set(REFERENCE_ERRORS) <= set(robot)
        assert robot["err_mean_reference"] >= 0
        assert robot["bias_signal"] == pytest.approx(robot["signal"] - data["true_signal"])
        assert abs(robot["bias_length"]) == pytest.approx(robot["err_length"])
    assert data["baselines"]["centralised_rmse"] > 0
    again = MissionResult.from_dict(data)
    assert again == MissionResult.from_dict(json.loads(json.dumps(again.to_dict())))
    assert again.baselines == data["baselines"]


def test_the_centralised_baseline_is_the_fusions(runs):
    # fusion never changes what the robots do: the baseline of a run without fusion is the
    # fusion's centralised honest GP, to the last bit
    plain, fused = runs
    assert plain.baselines == {k: v for k, v in fused.to_dict()["baselines"].items()
                               if k.startswith("centralised_")}
    assert [r.err_mean_reference for r in plain.robots] == [
        r.err_mean_reference for r in fused.robots]
