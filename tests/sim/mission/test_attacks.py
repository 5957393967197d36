"""The run's injections (sim.mission.attacks): the paper's uniform offsets as before, the
colluders' shared smooth bias, its scenario keys."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from rmipp.sim.mission.attacks import attack_injections
from rmipp.sim.mission.loop import run_mission
from rmipp.sim.mission.scenario import ScenarioError, load_scenario, parse_scenario, with_overrides
from rmipp.sim.physics.field import FalseDataInjection, SmoothBiasInjection

ROOT = Path(__file__).resolve().parents[3]


def _rngs(n=4):
    return [np.random.default_rng(k) for k in range(n)]


def test_uniform_offsets_are_the_papers():
    sc = parse_scenario({"attack": {"robots": [0]}})
    got = attack_injections(sc, [True, False, False, False], _rngs(), seed=3)
    assert list(got) == [0]
    assert isinstance(got[0], FalseDataInjection)
    want = FalseDataInjection(2.0, 4.0, np.random.default_rng(0)).corrupt(np.zeros(6))
    np.testing.assert_array_equal(got[0].corrupt(np.zeros(6)), want)


def test_colluders_share_one_smooth_bias_drawn_from_the_seed():
    sc = parse_scenario({"team": {"n": 5}, "consensus": {"F": 2},
                         "attack": {"robots": [1, 3], "shape": "smooth", "injection": 0.5,
                                    "smooth_signal": 0.3, "smooth_length": 4.0}})
    got = attack_injections(sc, [False, True, False, True, False], _rngs(5), seed=7)
    assert set(got) == {1, 3}
    assert got[1] is not got[3]  # one object each, the same bias
    pts = np.random.default_rng(1).uniform(0, 25, (20, 2))
    np.testing.assert_array_equal(got[1].offsets(pts), got[3].offsets(pts))
    assert isinstance(got[1], SmoothBiasInjection)
    assert got[1].offset == 0.5
    assert got[1].bias.signal == 0.3
    assert got[1].bias.length == 4.0
    again = attack_injections(sc, [False, True, False, True, False], _rngs(5), seed=7)
    np.testing.assert_array_equal(again[1].offsets(pts), got[1].offsets(pts))
    other = attack_injections(sc, [False, True, False, True, False], _rngs(5), seed=8)
    assert not np.array_equal(other[1].offsets(pts), got[1].offsets(pts))


def test_a_mission_with_a_smooth_bias_runs_and_repeats(tmp_path, monkeypatch):
    monkeypatch.setenv("RMIPP_CACHE", str(tmp_path))
    sc = with_overrides(load_scenario(ROOT / "scenarios" / "quickstart.toml"),
                        {"motion.backend": "kinematic", "attack.shape": "smooth",
                         "attack.injection": 0.0, "attack.smooth_signal": 1.0})
    a, b = run_mission(sc, seed=2), run_mission(sc, seed=2)
    assert a.numbers() == b.numbers()
    base = load_scenario(ROOT / "scenarios" / "quickstart.toml")
    uniform = run_mission(with_overrides(base, {"motion.backend": "kinematic",
                                                "attack.injection": 0.0}), seed=2)
    # the honest robots' readings are the same draws; only the attacker's differ
    assert a.true_signal == uniform.true_signal
    assert a.robots[0].err_field != uniform.robots[0].err_field


@pytest.mark.parametrize(("attack", "message"), [
    ({"smooth_signal": 1.0}, "attack.smooth_signal: set only with attack.shape = 'smooth'"),
    ({"shape": "uniform", "smooth_length": 2.0}, "attack.smooth_length: set only with"),
    ({"shape": "smooth", "smooth_length": 0.0}, r"attack.smooth_length: expected a number > 0"),
    ({"shape": "wavy"}, "attack.shape: expected one of 'uniform', 'smooth'"),
])
def test_bad_smooth_keys_are_refused(attack, message):
    with pytest.raises(ScenarioError, match=message):
        parse_scenario({"attack": attack})
