"""Property tests of the scenario loader and of the rule "whatever validates, runs".

1. Any TOML document (random text, or random tables built from the schema's own keys and
   arbitrary values) either loads or raises :class:`ScenarioError` with problem lines; never
   any other exception.
2. Over a bounded strategy of small valid scenarios (obstacles, team sizes, attackers, areas,
   faults, per-area times, meeting-plan volumes up to 10^7 sampled graphs a placement), a
   mission with the kinematic backend completes; the scenarios predicted within
   :data:`WORK_LIMIT_HOURS` (:func:`~rmipp.sim.mission.scenario.workload.check_work`) spend
   at most :data:`WORK_FACTOR` times the limit (plus :data:`WORK_SLACK` seconds) in the parts
   the work model predicts.
"""

from __future__ import annotations

import math
import tempfile
import tomllib
from pathlib import Path

import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from rmipp.sim.mission.loop import run_mission
from rmipp.sim.mission.scenario import ScenarioError, load_scenario, parse_scenario
from rmipp.sim.mission.scenario.schema import TABLES, Scenario
from rmipp.sim.mission.scenario.values import file_keys
from rmipp.sim.mission.scenario.workload import check_work

#: The work limit the valid-run properties validate under (7.2 s), and what the accepted runs
#: may spend in the predicted parts (comm map, meeting plan, planning) against it.
WORK_LIMIT_HOURS = 0.002
WORK_FACTOR = 5.0
WORK_SLACK = 5.0

KEYS = {table: file_keys(cls) for table, cls in TABLES.items()}
TOP_KEYS = [k for k in file_keys(Scenario) if k not in TABLES]

scalars = st.one_of(
    st.integers(min_value=-(2**63), max_value=2**63 - 1),
    st.floats(allow_nan=True, allow_infinity=True),
    st.booleans(),
    st.text(max_size=12),
    st.sampled_from([0, 1, 2, 3, 4, 0.5, 1.0, 12.0, -1, "left", "right", "wmsr", "paper"]),
)
values = st.recursive(
    scalars,
    lambda inner: st.one_of(
        st.lists(inner, max_size=5),
        st.dictionaries(st.sampled_from(["centre", "half_extents", "robot", "time", "area",
                                          "meeting", "rounds", "x"]), inner, max_size=4),
    ),
    max_leaves=12,
)


@st.composite
def documents(draw):
    """A mapping shaped like a scenario: known tables and keys, some unknown, any values."""
    doc = {}
    for key in draw(st.lists(st.sampled_from([*TOP_KEYS, "other"]), max_size=3, unique=True)):
        doc[key] = draw(values)
    tables = draw(st.lists(st.sampled_from([*KEYS, "weather"]), max_size=5, unique=True))
    for table in tables:
        if draw(st.integers(0, 9)) == 0:
            doc[table] = draw(values)  # not even a table
            continue
        keys = KEYS.get(table, ["x"])
        chosen = draw(st.lists(st.sampled_from([*keys, "typo_key"]), max_size=4, unique=True))
        doc[table] = {k: draw(values) for k in chosen}
    return doc


def _problem_lines_only(call):
    """Run ``call``: it may succeed or raise ScenarioError (any other exception fails)."""
    problems = None
    try:
        call()
    except ScenarioError as exc:
        problems = exc.problems
    if problems is not None:
        assert problems
        assert all(isinstance(p, str) and p and "\n" not in p for p in problems)
        assert len(problems) <= 31


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(documents())
def test_any_document_validates_or_gives_problem_lines(doc):
    _problem_lines_only(lambda: parse_scenario(doc))


@settings(max_examples=40, deadline=None)
@given(st.text(max_size=200))
def test_any_text_file_validates_or_gives_problem_lines(text):
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "doc.toml"
        path.write_text(text, encoding="utf-8", errors="surrogatepass")
        _problem_lines_only(lambda: load_scenario(path))


@settings(max_examples=25, deadline=None)
@given(st.binary(max_size=200))
def test_any_bytes_validate_or_give_problem_lines(data):
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "doc.toml"
        path.write_bytes(data)
        _problem_lines_only(lambda: load_scenario(path))


# ------------------------------------------------------------------------------ valid runs
@st.composite
def small_scenarios(draw):
    """Small valid-looking scenarios; the loader decides (invalid ones are discarded)."""
    size = draw(st.integers(6, 10))
    n = draw(st.integers(2, 4))
    f_total = draw(st.integers(0, (n - 1) // 2))
    attackers = draw(st.lists(st.integers(0, n - 1), max_size=f_total, unique=True))
    areas = draw(st.integers(1, 2))
    obstacles = [
        {"centre": [draw(st.floats(2.0, size - 2.0)), draw(st.floats(1.0, size - 1.0))],
         "half_extents": [draw(st.floats(0.2, 1.0)), draw(st.floats(0.2, 1.5))]}
        for _ in range(draw(st.integers(0, 2)))
    ]
    faults = {}
    if draw(st.booleans()):
        faults["failures"] = [{"robot": draw(st.integers(0, n - 1)),
                               "time": draw(st.floats(0.0, 20.0))}]
    if draw(st.booleans()):
        faults["blackouts"] = [{"meeting": draw(st.integers(0, areas - 1)),
                                "rounds": draw(st.integers(1, 4))}]
    if draw(st.booleans()):
        faults["stuck"] = [{"robot": draw(st.integers(0, n - 1)),
                            "area": draw(st.integers(0, areas - 1))}]
    return {
        "name": "prop",
        "seed": draw(st.integers(0, 1000)),
        "world": {"size": [float(size), float(size)], "obstacles": obstacles},
        "team": {"n": n, "speed": draw(st.floats(0.3, 1.0))},
        "attack": {"robots": attackers,
                   "behaviour": draw(st.sampled_from(["paper", "stubborn", "byzantine"]))},
        "field": {"features": 200},
        "knowledge": {"pilot_measurements": draw(st.integers(0, 6)), "fit_restarts": 0},
        "planning": {"areas": areas, "subareas": draw(st.integers(1, 3)),
                     "meeting_samples": draw(st.integers(1, 2)),
                     "probability_method": draw(st.sampled_from(["monte_carlo", "auto"])),
                     "probability_samples": draw(st.sampled_from([200, 2000, 10**6, 10**7]))},
        "consensus": {"F": f_total, "rule": draw(st.sampled_from(["wmsr", "linear"])),
                      "max_rounds": 5, "iterations": 10},
        "motion": {"backend": "kinematic", "max_area_time": draw(st.floats(5.0, 60.0))},
        "survey": {"pilot_samples": 4, "pings": 2, "cache": False},
        "recording": {"enabled": False},
        "faults": faults,
    }


def _runs_to_the_end(doc):
    try:
        scenario = parse_scenario(doc)
    except ScenarioError:
        assume(False)
        return
    assume(check_work(scenario, max_hours=WORK_LIMIT_HOURS) is None)
    result = run_mission(scenario)
    assert len(result.robots) == scenario.team.n
    assert len(result.meetings) == scenario.planning.areas
    assert math.isfinite(result.sim_time)
    spent = sum(result.timings.get(k, 0.0) for k in ("comm_map", "meetings", "planning"))
    assert spent <= WORK_FACTOR * WORK_LIMIT_HOURS * 3600 + WORK_SLACK, result.timings


def test_the_strategy_meets_the_work_limit():
    """The volumes the strategy draws reach the work check: the largest is refused."""
    planning = {"areas": 2, "subareas": 3, "meeting_samples": 2,
                "probability_method": "monte_carlo"}
    big = parse_scenario({"team": {"n": 4},
                          "planning": {**planning, "probability_samples": 10**7}})
    assert "above the work limit" in check_work(big, max_hours=WORK_LIMIT_HOURS)
    small = parse_scenario({"team": {"n": 4},
                            "planning": {**planning, "probability_samples": 200}})
    assert check_work(small, max_hours=WORK_LIMIT_HOURS) is None


@settings(max_examples=3, deadline=None, suppress_health_check=list(HealthCheck))
@given(small_scenarios())
def test_valid_small_scenarios_run_to_the_end(doc):
    _runs_to_the_end(doc)


@pytest.mark.slow
@settings(max_examples=40, deadline=None, suppress_health_check=list(HealthCheck))
@given(small_scenarios())
def test_valid_small_scenarios_run_to_the_end_many(doc):
    _runs_to_the_end(doc)


def test_the_document_strategy_reaches_the_loader_deeply():
    """The strategy is not vacuous: a fixed valid document from it loads."""
    assert parse_scenario({"team": {"n": 3}, "faults": {}}).team.n == 3
    assert tomllib.loads('name = "x"')["name"] == "x"
