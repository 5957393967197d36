"""MissionResult.summary against sums written out by hand on a pinned record."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import pytest

from rmipp.sim.mission.results import MissionResult

PINNED = Path(__file__).resolve().parents[2] / "e2e" / "pinned" / "quickstart-kinematic.json"


def test_summary_separates_held_and_final_meetings():
    """Rounds of the meetings held in subareas and of the final meeting at the goals are
    averaged apart (distinct round counts so that mixing them shows)."""
    base = MissionResult.from_dict(json.loads(PINNED.read_text()))
    held, final = base.meetings
    assert held.subarea is not None
    assert final.subarea is None
    meetings = [dataclasses.replace(held, rounds=3, random_rounds_realised=7),
                dataclasses.replace(held, rounds=5, random_rounds_realised=9),
                dataclasses.replace(final, rounds=11)]
    summary = dataclasses.replace(base, meetings=meetings).summary
    assert summary["rounds"] == pytest.approx(4.0)
    assert summary["random_rounds_realised"] == pytest.approx(8.0)
    assert summary["final_rounds"] == pytest.approx(11.0)
    normal = [r for r in base.robots if not r.attacked]
    assert summary["err_signal"] == pytest.approx(sum(r.err_signal for r in normal) / len(normal))
