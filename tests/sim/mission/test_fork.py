"""The first area shared between the rules of one seed (rmipp.sim.mission.fork).

Oracle: the same runs from the start, without the fork; the records must be equal, bit for bit.
"""

from __future__ import annotations

import json
import types
from pathlib import Path

import numpy as np
import pytest

from rmipp.sim.mission import fork
from rmipp.sim.mission.loop import run_mission
from rmipp.sim.mission.observer import NullObserver
from rmipp.sim.mission.report import Reporter
from rmipp.sim.mission.scenario import load_scenario, with_overrides

ROOT = Path(__file__).resolve().parents[3]


def _numbers(result) -> str:
    return json.dumps(result.numbers(), sort_keys=True, default=str)


def _scenario(name: str, **overrides):
    sc = load_scenario(ROOT / "scenarios" / f"{name}.toml")
    return with_overrides(sc, {"motion.backend": "kinematic", **overrides})


def _alone(sc, seed: int, rule: str) -> str:
    fork.clear()
    out = _numbers(run_mission(sc, seed=seed, rule=rule))
    fork.clear()
    return out


@pytest.mark.parametrize(
    ("name", "overrides"),
    [("quickstart", {}), ("quickstart", {"fusion.method": "resilient"}),
     ("quickstart", {"attack.behaviour": "stubborn", "consensus.max_rounds": 1}),
     ("fault_robot_failure", {})],
)
def test_a_resumed_run_equals_a_run_from_the_start(name, overrides) -> None:
    sc = _scenario(name, **overrides)
    for seed in (3, 4):
        expected = {rule: _alone(sc, seed, rule) for rule in ("wmsr", "linear")}
        fork.clear()
        first = _numbers(run_mission(sc, seed=seed, rule="wmsr"))
        assert fork.saved() is not None, "the first run saves its first area"
        resumed = _numbers(run_mission(sc, seed=seed, rule="linear"))
        again = _numbers(run_mission(sc, seed=seed, rule="wmsr"))  # the slot is reusable
        assert (first, resumed, again) == (expected["wmsr"], expected["linear"],
                                           expected["wmsr"])
    fork.clear()


def test_the_fork_is_keyed_by_seed_and_scenario_not_rule() -> None:
    sc = _scenario("quickstart")
    assert fork.fork_key(sc, 1) == fork.fork_key(
        with_overrides(sc, {"consensus.rule": "linear"}), 1)
    assert fork.fork_key(sc, 1) != fork.fork_key(sc, 2)
    assert fork.fork_key(sc, 1) != fork.fork_key(with_overrides(sc, {"team.speed": 0.4}), 1)
    fork.clear()
    run_mission(sc, seed=1, rule="wmsr")
    other = with_overrides(sc, {"field.noise": 0.1})
    # another scenario does not resume from it, and still equals its run from the start
    assert _numbers(run_mission(other, seed=1, rule="linear")) == _alone(other, 1, "linear")


def test_observed_or_physics_runs_never_fork() -> None:
    class Observer(NullObserver):
        pass

    sc = _scenario("quickstart")
    fork.clear()
    run_mission(sc, seed=2, observer=Observer())
    run_mission(sc, seed=2, progress=lambda text: None)
    run_mission(sc, seed=2, on_step=lambda done, total, text: None)
    assert fork.saved() is None
    physics = with_overrides(sc, {"motion.backend": "physics"})
    assert not fork.can_fork(physics, Reporter(NullObserver()))
    assert fork.can_fork(sc, Reporter(NullObserver()))
    assert not fork.can_fork(with_overrides(sc, {"planning.areas": 1}), Reporter(NullObserver()))


def test_a_resumed_run_shares_the_offline_record_and_copies_the_state() -> None:
    sc = _scenario("quickstart")
    fork.clear()
    run_mission(sc, seed=5, rule="wmsr")
    saved = fork.saved()
    assert saved is not None
    linear = with_overrides(sc, {"consensus.rule": "linear"})
    resumed = fork.restore(linear, 5, "linear")
    assert resumed is not None
    offline, state = resumed
    try:
        assert (offline.scenario, offline.rule) == (linear, "linear")
        assert offline.world is saved.offline.world
        assert offline.field is saved.offline.field
        assert offline.truth is saved.offline.truth
        assert state is not saved.state
        assert state.robots is not saved.state.robots
        for a, b in zip(state.robots, saved.state.robots, strict=True):
            assert a.hyper == b.hyper
            assert a.own_readings == b.own_readings
            assert all(np.array_equal(x, y) for x, y in zip(a.values, b.values, strict=True))
        assert state.sensors[0].field is offline.field  # the shared field, not a copy
        assert state.world.steps == saved.steps
        assert fork.restore(sc, 6, "linear") is None  # another seed
    finally:
        state.close()
    fork.clear()


def _closures(obj, path, seen, found) -> None:
    """Closures reachable from ``obj`` (a deep copy shares them with the original)."""
    if id(obj) in seen or isinstance(obj, (str, bytes, int, float, np.ndarray, type)):
        return
    seen.add(id(obj))
    if isinstance(obj, types.FunctionType):
        if obj.__closure__:
            found.append(path)
        return
    if isinstance(obj, dict):
        items = obj.items()
    elif isinstance(obj, (list, tuple, set)):
        items = enumerate(obj)
    elif hasattr(obj, "__dict__"):
        items = vars(obj).items()
    else:
        return
    for key, value in items:
        _closures(value, f"{path}.{key}", seen, found)


@pytest.mark.parametrize("overrides", [{"fusion.method": "resilient"}, {}])
def test_the_saved_state_holds_no_closure(overrides) -> None:
    """A closure in the state would tie the resumed run to the first run's objects (the bug
    the fusion's offset recorder had as a closure)."""
    fork.clear()
    run_mission(_scenario("quickstart", **overrides), seed=1, rule="wmsr")
    saved = fork.saved()
    assert saved is not None
    shared = set(fork._shared(saved.offline))
    found: list[str] = []
    _closures(saved.state, "state", shared, found)
    fork.clear()
    assert found == []
