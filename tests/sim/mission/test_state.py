"""The mission's records (sim.mission.state) and its reporter (sim.mission.report).

Oracles: numpy's own ``SeedSequence.spawn`` for the stream seeds; counting observers and
counting the field's evaluations for what an absent observer must not cost.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rmipp.sim.mission import fork
from rmipp.sim.mission.loop import prepare_mission, run_mission
from rmipp.sim.mission.observer import ComposedObserver, NullObserver, is_listening
from rmipp.sim.mission.report import Reporter
from rmipp.sim.mission.scenario import load_scenario, with_overrides
from rmipp.sim.mission.state import STREAMS, Streams
from rmipp.sim.physics.field import GaussianField

ROOT = Path(__file__).resolve().parents[3]


def _quickstart(**overrides):
    sc = load_scenario(ROOT / "scenarios" / "quickstart.toml")
    return with_overrides(sc, {"motion.backend": "kinematic", **overrides})


# ------------------------------------------------------------------ streams
@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**63), name=st.sampled_from(STREAMS), k=st.integers(0, 5))
def test_a_streams_child_is_what_the_kth_spawn_gives(seed, name, k):
    root = np.random.SeedSequence(seed).spawn(len(STREAMS))[STREAMS.index(name)]
    for _ in range(k):
        root.spawn(1)
    expected = root.spawn(1)[0]
    got = Streams(seed).child(name, k)
    assert np.array_equal(got.generate_state(8), expected.generate_state(8))
    stream = np.random.SeedSequence(seed).spawn(len(STREAMS))[STREAMS.index(name)]
    assert np.array_equal(Streams(seed).root(name).generate_state(8), stream.generate_state(8))


def test_the_state_draws_a_fresh_child_at_every_call():
    offline, state = prepare_mission(_quickstart(), 3)
    try:
        first = state.next_seed(offline.streams, "fits")
        second = state.next_seed(offline.streams, "fits")
        other = state.next_seed(offline.streams, "rounds")
        assert first.spawn_key != second.spawn_key
        assert state.drawn == {"fits": 2, "rounds": 1}
        assert other.spawn_key == (STREAMS.index("rounds"), 0)
    finally:
        state.close()


def test_the_offline_record_is_frozen_and_knows_its_meetings():
    offline, state = prepare_mission(_quickstart(), 3)
    try:
        with pytest.raises(AttributeError):
            offline.seed = 4  # type: ignore[misc]
        m = len(offline.world.areas)
        assert offline.world.meeting(m - 1) is None  # the final goal meeting has no plan
        assert all(offline.world.meeting(a) is not None for a in range(m - 1))
        assert len(offline.random_subareas) == m - 1
        assert not offline.truth.flags.writeable
        cells = offline.world.grid.centres[offline.world.free]
        assert np.array_equal(offline.truth, offline.field.value(cells))
    finally:
        state.close()


# ------------------------------------------------------------------ listening
def test_who_listens():
    class Listener(NullObserver):
        pass

    class Deaf(NullObserver):
        listening = False

    assert not is_listening(NullObserver())
    assert is_listening(Listener())
    assert not is_listening(Deaf())
    assert is_listening(object())  # an observer that does not say listens
    assert not is_listening(ComposedObserver(NullObserver(), Deaf()))
    assert is_listening(ComposedObserver(NullObserver(), Listener()))


class _Events(NullObserver):
    def __init__(self) -> None:
        self.calls: list[tuple] = []

    def on_setup(self, **kw) -> None:
        self.calls.append(("setup",))

    def on_event(self, *, t, text, level="INFO") -> None:
        self.calls.append(("event", t, text, level))


def test_the_reporter_keeps_early_events_until_the_scene():
    obs, texts, steps = _Events(), [], []
    report = Reporter(obs, texts.append, lambda d, n, text: steps.append((d, n, text)), 3)
    report.step("one", t=0.0)
    report.event("two", "WARN", t=1.0)
    assert obs.calls == []
    report.setup(lambda: {})
    report.step("three", t=2.0, event=False)
    report.event("four", t=3.0)
    report.done()
    assert obs.calls == [("setup",), ("event", 0.0, "one", "INFO"),
                         ("event", 1.0, "two", "WARN"), ("event", 3.0, "four", "INFO")]
    assert texts == ["one", "two", "four"]
    assert steps == [(0, 3, "one"), (1, 3, "three"), (3, 3, "done")]
    assert not report.silent


def test_a_reporter_without_listener_builds_no_scene():
    report = Reporter(NullObserver())

    def scene():
        raise AssertionError("the scene was built for nobody")

    report.setup(scene)
    report.event("nobody hears this", t=0.0)
    assert report.silent
    assert not Reporter(NullObserver(), progress=lambda text: None).silent


def test_an_absent_observer_costs_no_field_at_every_cell(monkeypatch, tmp_path):
    """The true field at every cell goes to a listening observer only, and the truth at the
    free cells is evaluated once for the two rules of a seed."""
    monkeypatch.setenv("RMIPP_CACHE", str(tmp_path))  # no truth of this seed on disk yet
    sc = _quickstart()
    offline, state = prepare_mission(sc, 0)
    n_cells, n_free = offline.world.grid.n_cells, len(offline.world.free)
    state.close()
    assert n_cells != n_free  # the world has blocked cells: the two sizes tell the calls apart
    sizes: list[int] = []
    value = GaussianField.value

    def counting(self, points):
        sizes.append(len(np.atleast_2d(points)))
        return value(self, points)

    monkeypatch.setattr(GaussianField, "value", counting)
    fork.clear()
    seed = 987654  # no other test has evaluated its truth in this process
    quiet = {rule: run_mission(sc, seed=seed, rule=rule) for rule in ("wmsr", "linear")}
    assert n_cells not in sizes
    assert sizes.count(n_free) == 1
    sizes.clear()

    class Listener(NullObserver):
        pass

    heard = run_mission(sc, seed=seed, rule="wmsr", observer=Listener())
    assert sizes.count(n_cells) == 1
    assert heard.numbers() == quiet["wmsr"].numbers()
    fork.clear()
