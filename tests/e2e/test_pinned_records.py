"""Pinned behaviour: two fixed-seed missions must reproduce their committed records exactly.

The records in ``tests/e2e/pinned/`` hold every number of a mission result except the
wall-clock timings (:meth:`MissionResult.numbers`). A refactoring that is meant to change no
behaviour (moving modules, splitting them) must leave them bit-identical. A change that is
meant to change the numbers regenerates them on purpose::

    RMIPP_REGEN_PINNED=1 python -m pytest tests/e2e/test_pinned_records.py

and says so in its commit.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from rmipp.sim.mission.loop import run_mission
from rmipp.sim.mission.results import _finite_or_none
from rmipp.sim.mission.scenario import load_scenario, with_overrides

ROOT = Path(__file__).resolve().parents[2]
PINNED = Path(__file__).resolve().parent / "pinned"

CASES = {
    "quickstart-kinematic": ("quickstart", 1),
    "paper_n4_f1-kinematic": ("paper_n4_f1", 1),
}


@pytest.mark.parametrize("name", sorted(CASES))
def test_mission_matches_pinned_record(name, tmp_path, monkeypatch):
    scenario_name, seed = CASES[name]
    monkeypatch.setenv("RMIPP_CACHE", str(tmp_path / "cache"))  # the plan is recomputed too
    scenario = load_scenario(ROOT / "scenarios" / f"{scenario_name}.toml")
    scenario = with_overrides(scenario, {"motion.backend": "kinematic"})
    result = run_mission(scenario, seed=seed)
    numbers = json.loads(json.dumps(_finite_or_none(result.numbers())))
    record = PINNED / f"{name}.json"
    if os.environ.get("RMIPP_REGEN_PINNED"):
        record.write_text(json.dumps(numbers, indent=1, sort_keys=True) + "\n")
    expected = json.loads(record.read_text())
    assert numbers == expected
