"""ComposedObserver: a clean end closes every observer, a failure aborts those that can."""

from __future__ import annotations

import pytest

from rmipp.sim.mission.observer import ComposedObserver, NullObserver


class Tracking(NullObserver):
    def __init__(self, calls: list[str], name: str) -> None:
        self.calls, self.name = calls, name

    def close(self) -> None:
        self.calls.append(f"{self.name}.close")

    def abort(self) -> None:
        self.calls.append(f"{self.name}.abort")


class Plain(NullObserver):
    def __init__(self, calls: list[str]) -> None:
        self.calls = calls

    def close(self) -> None:
        self.calls.append("plain.close")


def test_close_and_a_clean_block_close_never_abort():
    calls: list[str] = []
    ComposedObserver(Tracking(calls, "a"), Plain(calls)).close()
    assert calls == ["a.close", "plain.close"]
    calls.clear()
    with ComposedObserver(Tracking(calls, "a"), Plain(calls)):
        pass
    assert calls == ["a.close", "plain.close"]


def test_an_exception_in_the_block_aborts_and_closes_the_rest():
    calls: list[str] = []
    with pytest.raises(RuntimeError, match="mission failed"), \
            ComposedObserver(Tracking(calls, "a"), Plain(calls)):
        raise RuntimeError("mission failed")
    assert calls == ["a.abort", "plain.close"]
