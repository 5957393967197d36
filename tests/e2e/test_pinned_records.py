"""Pinned behaviour: two fixed-seed missions must reproduce their committed records.

The records in ``tests/e2e/pinned/`` hold every number of a mission result except the
wall-clock timings (:meth:`MissionResult.numbers`). A refactoring that is meant to change no
behaviour (moving modules, splitting them) must leave them unchanged: every count, flag, index
and name exactly, every float to within ``REL_TOL``/``ABS_TOL``. On one machine the records are
bit-identical; across machines OpenBLAS picks its kernels by CPU, which moves the LAPACK
factorisations of the GP fits in the last bits (measured on one machine, its SkylakeX kernels
against its Haswell ones, ``OPENBLAS_CORETYPE``: at most 6.4e-12 absolute, 2.4e-10 relative on a
difference of two close numbers), far below what a change of behaviour moves. A change that is
meant to change the numbers regenerates them on purpose::

    RMIPP_REGEN_PINNED=1 python -m pytest tests/e2e/test_pinned_records.py

and says so in its commit.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any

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
REL_TOL = 1e-8
ABS_TOL = 1e-9


def record_differences(got: Any, want: Any, where: str = "") -> list[str]:
    """Every leaf where ``got`` and ``want`` differ: floats beyond the tolerance, else exactly."""
    if isinstance(got, dict) and isinstance(want, dict):
        if set(got) != set(want):
            return [f"{where or '.'}: keys {sorted(set(got) ^ set(want))} on one side only"]
        return [d for k in sorted(got) for d in record_differences(got[k], want[k], f"{where}.{k}")]
    if isinstance(got, list) and isinstance(want, list):
        if len(got) != len(want):
            return [f"{where}: {len(got)} items, pinned {len(want)}"]
        return [d for i, (a, b) in enumerate(zip(got, want, strict=True))
                for d in record_differences(a, b, f"{where}[{i}]")]
    if isinstance(got, float) and isinstance(want, float):
        if math.isclose(got, want, rel_tol=REL_TOL, abs_tol=ABS_TOL):
            return []
        return [f"{where}: {got!r}, pinned {want!r}"]
    if type(got) is not type(want) or got != want:
        return [f"{where}: {got!r}, pinned {want!r}"]
    return []


def test_record_differences_sees_what_the_tolerance_must_not_hide():
    pinned = {"a": [1, 2.0, "x"], "b": {"c": None, "d": True, "e": 0.1}}
    assert record_differences(pinned, json.loads(json.dumps(pinned))) == []
    assert record_differences({**pinned, "b": {**pinned["b"], "e": 0.1 + 1e-12}}, pinned) == []
    assert record_differences({**pinned, "b": {**pinned["b"], "e": 0.1001}}, pinned) == [
        ".b.e: 0.1001, pinned 0.1"]
    assert record_differences({**pinned, "a": [1, 2.0, "y"]}, pinned) == [".a[2]: 'y', pinned 'x'"]
    assert record_differences({**pinned, "a": [2, 2.0, "x"]}, pinned) == [".a[0]: 2, pinned 1"]
    assert record_differences({**pinned, "a": [1.0, 2.0, "x"]}, pinned) == [".a[0]: 1.0, pinned 1"]
    assert record_differences({**pinned, "a": [1, 2.0]}, pinned) == [".a: 2 items, pinned 3"]
    assert record_differences({"a": pinned["a"]}, pinned) == [".: keys ['b'] on one side only"]
    assert record_differences({**pinned, "b": {**pinned["b"], "c": 0.0}}, pinned) == [
        ".b.c: 0.0, pinned None"]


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
    assert record_differences(numbers, expected) == []
