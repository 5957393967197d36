"""Tests of the scenario schema, the strict loader and the shipped scenario files."""

from __future__ import annotations

import dataclasses
import math
import re
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rmipp.sim.mission.scenario import (
    Obstacle,
    Scenario,
    ScenarioError,
    WorldConfig,
    list_scenarios,
    load_scenario,
    parse_scenario,
    scenario_to_dict,
    with_overrides,
)

ROOT = Path(__file__).resolve().parents[3]
SCENARIOS = ROOT / "scenarios"
MALFORMED = Path(__file__).resolve().parent / "malformed"

#: The scenario files the project ships (the "registry"); the directory must match it.
SHIPPED = {
    "quickstart",
    "paper_n4_f1",
    "paper_n5_f1",
    "paper_n6_f1",
    "paper_n6_f2",
    "paper_n7_f2",
    "raster_terrain",
    "walls",
    "noisy_motion",
    "fault_robot_failure",
    "fault_radio_blackout",
    "fault_stuck_robot",
    "world_50m",
    "world_100m",
}

#: Malformed file -> a fragment (regex) its error message must contain.
MALFORMED_CASES: dict[str, str] = {
    "unknown_table.toml": r"weather: unknown key; valid keys here: name, description, seed, world",
    "typo_key.toml": r"radio\.shadowing_sd: unknown key; did you mean 'radio\.shadowing_std'\?",
    "key_in_wrong_table.toml": r"radio\.noise_scale: unknown key; did you mean "
    r"'motion\.noise_scale' \(in another table\)\?",
    "wrong_type_string.toml": r"team\.n: expected an integer in \[2, 20\], got string 'four'",
    "bool_is_not_number.toml": r"motion\.noise_scale: expected a number >= 0, got boolean true",
    "float_for_integer.toml": r"planning\.areas: expected an integer >= 1, got float 3\.0",
    "fraction_out_of_range.toml": r"motion\.wheel_slip: expected a number in \[0, 1\), got 1\.5",
    "negative_length_scale.toml": r"field\.length: expected a number > 0 or an array|"
    r"field\.length: expected a number > 0, got -2\.0",
    "injection_reversed.toml": r"attack\.injection: expected low <= high, got \[4, 2\]",
    "start_in_obstacle.toml": r"team\.starts\[1\]: position \[2, 5\] is inside an obstacle",
    "start_outside_world.toml": r"team\.starts\[3\]: position \[0\.5, 13\] is outside the world "
    r"\[0, 12\] x \[0, 12\]",
    "too_many_attackers.toml": r"attack\.robots: 2 attackers but consensus\.F = 1",
    "f_too_large.toml": r"consensus\.F: F = 2 is too large for a team of team\.n = 4: .*"
    r"n >= 2F \+ 1 = 5",
    "subarea_too_small.toml": r"planning\.subareas: no subarea of area 0 can hold team\.n = 7 "
    r"robots \(the largest has 6 free cells\)",
    "bad_syntax.toml": r"bad_syntax\.toml: invalid TOML syntax: .*line \d+",
    "unknown_backend.toml": r"motion\.backend: expected one of 'physics', 'kinematic', "
    r"got 'bullet'",
    "unknown_rule.toml": r"consensus\.rule: expected one of 'wmsr', 'linear', got 'msr' "
    r"\(did you mean 'wmsr'\?\)",
    "attack_index_out_of_range.toml": r"attack\.robots\[0\]: robot index 4 is out of range for "
    r"team\.n = 4",
    "areas_exceed_columns.toml": r"planning\.areas: 6 areas cannot be cut from 5 cell columns",
    "size_not_whole_cells.toml": r"world\.size: width 12\.5 m is not a whole number",
    "disconnected.toml": r"world\.obstacles: the obstacles cut the free space into pieces",
    "obstacle_missing_extents.toml": r"world\.obstacles\[0\]\.half_extents: missing",
    "negative_budget.toml": r"planning\.budget: expected a length >= 0 in metres",
    "name_is_a_path.toml": r"name: expected a file-name-safe name .*got '\.\./\.\./escape'",
    "empty.toml": r"empty\.toml: the file sets nothing \(it is empty or only comments\)",
    "array_too_long.toml": r"team\.starts: an array of 1001 entries; at most 1000 are allowed",
}

#: What the multi-error file must report, every one of them.
MULTIPLE_ERRORS = [
    r"name: expected a string, got integer 3",
    r"seed: expected an integer >= 0, got -1",
    r"team\.speeed: unknown key; did you mean 'team\.speed'\?",
    r"radio\.shadowing_std: expected a number >= 0, got -4\.0",
    r"motion\.backend: expected one of 'physics', 'kinematic', got 'teleport'",
    r"motion\.wheel_slip: expected a number in \[0, 1\), got 2",
    r"attack\.robots\[2\]: robot index 7 is out of range for team\.n = 5",
    r"attack\.robots: 3 attackers but consensus\.F = 1",
]


# ------------------------------------------------------------------------- shipped files


def test_scenario_directory_matches_registry():
    assert {p.stem for p in list_scenarios(SCENARIOS)} == SHIPPED


def test_list_scenarios_sorted_and_only_toml(tmp_path):
    for name in ("b.toml", "a.toml", "notes.txt"):
        (tmp_path / name).write_text("")
    (tmp_path / "dir.toml").mkdir()
    assert list_scenarios(tmp_path) == [tmp_path / "a.toml", tmp_path / "b.toml"]
    with pytest.raises(ValueError, match="does not exist"):
        list_scenarios(tmp_path / "missing")


@pytest.mark.parametrize("path", sorted(SCENARIOS.glob("*.toml")), ids=lambda p: p.stem)
def test_shipped_scenario_loads_and_round_trips(path):
    scenario = load_scenario(path)
    assert scenario.name == path.stem
    assert scenario.description
    again = parse_scenario(scenario_to_dict(scenario), source="round trip")
    assert again == scenario
    assert scenario_to_dict(again) == scenario_to_dict(scenario)
    # Starts and goals resolved, one per robot, in distinct free cells of a connected grid.
    grid = scenario.grid()
    starts = grid.index_of(np.asarray(scenario.team.start_positions))
    if scenario.team.robust_goals:  # chosen by a mission (tests/sim/mission/test_goals.py)
        assert scenario.team.goal_positions == ()
        return
    goals = grid.index_of(np.asarray(scenario.team.goal_positions))
    assert len(set(starts.tolist())) == len(set(goals.tolist())) == scenario.team.n
    assert grid.free[starts].all()
    assert grid.free[goals].all()
    assert grid.reachable(starts[:1])[goals].all()
    assert len(scenario.attack.robots) <= scenario.consensus.F
    assert scenario.team.n >= 2 * scenario.consensus.F + 1


@pytest.mark.parametrize("path", sorted(SCENARIOS.glob("paper_*.toml")), ids=lambda p: p.stem)
def test_paper_scenarios_match_section_v(path):
    n, f = map(int, re.fullmatch(r"paper_n(\d)_f(\d)", path.stem).groups())
    s = load_scenario(path)
    assert (s.team.n, s.consensus.F, len(s.attack.robots)) == (n, f, f)
    assert s.world.grid_size == (25, 25)
    assert s.world.cell_size == 1.0
    assert (s.planning.areas, s.planning.subareas) == (3, 10)
    # One environment for all five team sizes: same world, radio and survey.
    reference = load_scenario(SCENARIOS / "paper_n4_f1.toml")
    assert (s.world, s.radio, s.survey) == (reference.world, reference.radio, reference.survey)
    assert s.robustness == (f + 1, f + 1)
    assert s.attack.behaviour == "paper"
    assert s.consensus.rule == "wmsr"


def test_quickstart_is_small():
    s = load_scenario(SCENARIOS / "quickstart.toml")
    nx, ny = s.world.grid_size
    assert nx * ny <= 200
    assert s.planning.areas == 2
    assert s.planning.subareas <= 4
    assert s.recording.enabled
    assert s.motion.backend == "physics"


def test_walls_block_lines_between_starts_and_goals():
    s = load_scenario(SCENARIOS / "walls.toml")
    assert len(s.world.obstacles) >= 4
    blocked = s.blocked()
    # Every long wall blocks a whole column except its doors.
    for column in (8, 16):
        assert 18 <= blocked[:, column].sum() < s.world.grid_size[1]


def test_noisy_motion_is_noisier_than_the_paper():
    base = load_scenario(SCENARIOS / "paper_n4_f1.toml")
    noisy = load_scenario(SCENARIOS / "noisy_motion.toml")
    assert noisy.motion.noise_scale > base.motion.noise_scale
    assert noisy.motion.wheel_slip > base.motion.wheel_slip
    assert noisy.localization.fix_rate < base.localization.fix_rate


# ------------------------------------------------------------------------- defaults


def test_empty_mapping_gives_the_documented_defaults():
    s = parse_scenario({})
    assert s == Scenario(
        team=dataclasses.replace(
            s.team, start_positions=s.team.start_positions, goal_positions=s.team.goal_positions
        )
    )
    assert s.world.size == (25.0, 25.0)
    assert s.world.grid_size == (25, 25)
    assert (s.team.n, s.consensus.F, s.attack.robots) == (4, 1, (0,))
    assert (s.planning.areas, s.planning.subareas, s.planning.budget) == (3, 10, math.inf)
    assert s.consensus.rule == "wmsr"
    assert s.motion.backend == "physics"
    assert s.name == "scenario"
    assert s.seed == 0


def test_default_name_is_the_file_stem(tmp_path):
    path = tmp_path / "my_mission.toml"
    path.write_text("[team]\nn = 3\n")
    assert load_scenario(path).name == "my_mission"


def test_left_and_right_spread_over_free_edge_cells():
    s = parse_scenario(
        {
            "world": {
                "size": [10, 10],
                "obstacles": [{"centre": [0.5, 5.0], "half_extents": [0.5, 1.0]}],
                "clearance": 0.3,
            },
            "team": {"n": 4},
            "planning": {"areas": 2, "subareas": 2},
        }
    )
    starts = np.asarray(s.team.start_positions)
    goals = np.asarray(s.team.goal_positions)
    assert np.all(starts[:, 0] == 0.5)
    assert np.all(goals[:, 0] == 9.5)
    assert np.all(np.diff(starts[:, 1]) > 0)
    assert np.all(np.diff(goals[:, 1]) > 0)
    blocked = s.blocked()
    rows = (starts[:, 1] - 0.5).astype(int)
    assert not blocked[rows, 0].any()
    # The box spans y in [4, 6]: rows 4 and 5 of column 0; rows 3 and 6 are 0.5 m > clearance.
    assert blocked[4:6, 0].all()
    assert not blocked[[3, 6], 0].any()


def test_explicit_positions_are_kept():
    starts = [[0.5, 0.5], [0.5, 3.5], [1.5, 6.5]]
    s = parse_scenario(
        {
            "world": {"size": [8, 8]},
            "team": {"n": 3, "starts": starts},
            "planning": {"areas": 2, "subareas": 2},
        }
    )
    assert s.team.starts == tuple(tuple(p) for p in starts) == s.team.start_positions


def test_field_ranges_and_draw():
    s = parse_scenario({"field": {"signal": 1.3, "length": [2, 4]}})
    assert s.field.signal == (1.3, 1.3)
    assert s.field.length == (2.0, 4.0)
    assert scenario_to_dict(s)["field"]["signal"] == 1.3
    draws = np.array([s.field.draw(np.random.default_rng(k)) for k in range(200)])
    assert np.all(draws[:, 0] == 1.3)
    assert draws[:, 1].min() >= 2.0
    assert draws[:, 1].max() <= 4.0
    assert draws[:, 1].std() > 0.3  # uniform on [2, 4] has std 0.577
    same = [s.field.draw(np.random.default_rng(5)) for _ in range(2)]
    assert same[0] == same[1]


@pytest.mark.parametrize(("raw", "expected"), [(0, math.inf), (math.inf, math.inf), (120, 120.0)])
def test_budget_zero_and_inf_mean_unlimited(raw, expected):
    s = parse_scenario({"planning": {"budget": raw}})
    assert s.planning.budget == expected
    assert parse_scenario(scenario_to_dict(s)) == s


def test_scenarios_hash_and_compare_by_value():
    a, b = parse_scenario({}), parse_scenario({"name": "scenario"}, source="elsewhere.toml")
    assert a == b  # the source is not compared
    assert hash(a) == hash(b)
    assert len({a, b, with_overrides(a, {"seed": 1})}) == 2


def test_scenario_is_frozen():
    s = parse_scenario({})
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.seed = 3  # type: ignore[misc]
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.motion.noise_scale = 3.0  # type: ignore[misc]


# ------------------------------------------------------------------------- occupancy oracle


def _segment_distance(p, a, b):
    ab, ap = b - a, p - a
    t = np.clip(np.dot(ap, ab) / np.dot(ab, ab), 0.0, 1.0)
    return float(np.linalg.norm(ap - t * ab))


def _inside_convex(p, corners):
    signs = []
    for k in range(4):
        (ex, ey), (px, py) = corners[(k + 1) % 4] - corners[k], p - corners[k]
        signs.append(ex * py - ey * px)
    return all(s >= 0 for s in signs) or all(s <= 0 for s in signs)


def _naive_margin(point, box: Obstacle, clearance):
    """Distance from a point to a rotated rectangle minus the clearance (-1 inside).

    Built from the corners: a convex-polygon inside test and point-segment distances.
    """
    c, s = math.cos(box.yaw), math.sin(box.yaw)
    hx, hy = box.half_extents
    local = [(hx, hy), (-hx, hy), (-hx, -hy), (hx, -hy)]
    corners = np.array(
        [[box.centre[0] + c * u - s * v, box.centre[1] + s * u + c * v] for u, v in local]
    )
    if _inside_convex(point, corners):
        return -1.0
    d = min(_segment_distance(point, corners[k], corners[(k + 1) % 4]) for k in range(4))
    return d - clearance


@settings(max_examples=25, deadline=None)
@given(
    cx=st.floats(1.0, 9.0),
    cy=st.floats(1.0, 9.0),
    hx=st.floats(0.1, 2.0),
    hy=st.floats(0.1, 2.0),
    yaw=st.floats(-math.pi, math.pi),
    clearance=st.floats(0.0, 0.8),
)
def test_blocked_cells_match_a_naive_geometric_oracle(cx, cy, hx, hy, yaw, clearance):
    box = Obstacle((cx, cy), (hx, hy), 1.0, yaw)
    world = WorldConfig(size=(10.0, 10.0), clearance=clearance, obstacles=(box,))
    blocked = Scenario(world=world).blocked()
    assert blocked.shape == (10, 10)
    for j in range(10):
        for i in range(10):
            margin = _naive_margin(np.array([i + 0.5, j + 0.5]), box, clearance)
            if abs(margin) < 1e-9:
                continue  # on the boundary: either answer is acceptable
            assert blocked[j, i] == (margin < 0), (i, j)


# ------------------------------------------------------------------------- malformed files


def test_enough_malformed_fixtures():
    files = {p.name for p in MALFORMED.glob("*.toml")}
    assert set(MALFORMED_CASES) | {"multiple_errors.toml"} == files
    assert len(MALFORMED_CASES) >= 12


@pytest.mark.parametrize(("name", "fragment"), sorted(MALFORMED_CASES.items()))
def test_malformed_file_is_rejected_with_a_clear_message(name, fragment):
    path = MALFORMED / name
    with pytest.raises(ScenarioError, match=fragment) as info:
        load_scenario(path)
    assert str(path) in str(info.value)  # names the file
    assert info.value.problems
    assert info.value.source == str(path)


def test_every_problem_of_a_file_is_reported():
    with pytest.raises(ScenarioError) as info:
        load_scenario(MALFORMED / "multiple_errors.toml")
    message = str(info.value)
    for fragment in MULTIPLE_ERRORS:
        assert re.search(fragment, message), fragment
    assert len(info.value.problems) == len(MULTIPLE_ERRORS)
    assert f"{len(MULTIPLE_ERRORS)} problems" in message


def test_scenario_error_is_a_value_error():
    assert issubclass(ScenarioError, ValueError)
    with pytest.raises(ValueError, match="expected a table of settings"):
        parse_scenario([1, 2])  # type: ignore[arg-type]


def test_missing_file_is_file_not_found(tmp_path):
    with pytest.raises(FileNotFoundError):
        load_scenario(tmp_path / "absent.toml")


@pytest.mark.parametrize(
    ("raw", "fragment"),
    [
        ({"world": []}, r"world: expected a table \[world\], got array"),
        ({"world": {"size": [10]}}, r"world\.size: expected an array of 2 lengths > 0"),
        (
            {"world": {"obstacles": [{"centre": [1, 1], "half_extents": [1, 1], "colour": 1}]}},
            r"world\.obstacles\[0\]\.colour: unknown key",
        ),
        (
            {"world": {"obstacles": [{"centre": [40, 40], "half_extents": [1, 1]}]}},
            r"world\.obstacles\[0\]: lies entirely outside",
        ),
        ({"team": {"starts": "top"}}, r"team\.starts: expected one of 'left', got 'top'"),
        (
            {"team": {"n": 3, "starts": [[0.5, 0.5], [0.7, 0.7], [0.5, 9.5]]}},
            r"team\.starts\[1\]: position shares a grid cell with team\.starts\[0\]",
        ),
        ({"attack": {"robots": [0, 0]}}, r"attack\.robots: expected distinct robot indices"),
        ({"attack": {"robots": [True]}}, r"attack\.robots\[0\]: expected a robot index"),
        (
            {"motion": {"odometry_alpha": [0.1, 0.1, -0.1, 0.1]}},
            r"motion\.odometry_alpha\[2\]: expected a number >= 0",
        ),
        ({"motion": {"control_rate": 500}}, r"motion\.control_rate: control period"),
        ({"radio": {"sensitivity": -20}}, r"radio\.sensitivity: no link can form"),
        (
            {"knowledge": {"pilot_measurements": 1000}},
            r"knowledge\.pilot_measurements: 1000 measurements .* only 625",
        ),
        ({"field": {"noise": math.nan}}, r"field\.noise: expected a number >= 0, got nan"),
        ({"survey": {"cache": 1}}, r"survey\.cache: expected true or false, got integer 1"),
        ({"team": {"start_positions": [[0.5, 0.5]]}}, r"team\.start_positions: unknown key"),
        ({"source": "elsewhere"}, r"source: unknown key"),
        ({"planning": {"probability_method": "mc"}}, r"planning\.probability_method"),
        (
            {"world": {"obstacles": [{"centre": [12.5, 12.5], "half_extents": [20, 20]}]}},
            r"world\.obstacles: every cell is blocked",
        ),
    ],
)
def test_inline_mistakes(raw, fragment):
    with pytest.raises(ScenarioError, match=fragment):
        parse_scenario(raw)


# ------------------------------------------------------------------------- overrides

BASE = parse_scenario({})

#: Numeric keys independent of the others, with a strategy of valid and of invalid values.
VALID_OVERRIDES = {
    "motion.noise_scale": st.floats(0.0, 10.0),
    "motion.wheel_slip": st.floats(0.0, 0.99),
    "motion.lookahead": st.floats(0.01, 5.0),
    "radio.shadowing_std": st.floats(0.0, 20.0),
    "radio.exponent": st.floats(0.1, 6.0),
    "field.noise": st.floats(0.0, 1.0),
    "planning.alpha": st.floats(1.0, 10.0),
    "consensus.tolerance": st.floats(1e-9, 1.0),
    "knowledge.prior_length": st.floats(0.01, 50.0),
    "localization.fix_rate": st.floats(0.0, 50.0),
    "planning.meeting_samples": st.integers(1, 1000),
    "consensus.max_rounds": st.integers(1, 1000),
    "seed": st.integers(0, 2**63),
}
INVALID_OVERRIDES = {
    "motion.noise_scale": st.floats(max_value=-1e-6) | st.just(math.inf) | st.booleans(),
    "motion.wheel_slip": st.floats(1.0, 1e6) | st.floats(max_value=-1e-6),
    "radio.shadowing_std": st.floats(max_value=-1e-9) | st.text(max_size=3),
    "field.noise": st.floats(max_value=-1e-9) | st.just(math.nan),
    "planning.alpha": st.floats(-1e6, 0.999),
    "consensus.tolerance": st.floats(-1e6, 0.0),
    "planning.meeting_samples": st.integers(max_value=0) | st.floats(1.0, 10.0),
    "consensus.max_rounds": st.integers(max_value=0) | st.booleans(),
    "seed": st.integers(max_value=-1) | st.floats(0.0, 10.0),
}


@settings(max_examples=60, deadline=None)
@given(data=st.data(), key=st.sampled_from(sorted(VALID_OVERRIDES)))
def test_with_overrides_applies_valid_values(data, key):
    value = data.draw(VALID_OVERRIDES[key])
    result = with_overrides(BASE, {key: value})
    if "." in key:
        table, leaf = key.split(".")
        assert scenario_to_dict(result)[table][leaf] == value
        assert getattr(getattr(result, table), leaf) == value
    else:
        assert getattr(result, key) == value
    # Nothing else changed.
    expected = scenario_to_dict(BASE)
    if "." in key:
        expected[table][leaf] = value
    else:
        expected[key] = value
    assert scenario_to_dict(result) == expected
    assert result.source == BASE.source


@settings(max_examples=60, deadline=None)
@given(data=st.data(), key=st.sampled_from(sorted(INVALID_OVERRIDES)))
def test_with_overrides_rejects_invalid_values(data, key):
    value = data.draw(INVALID_OVERRIDES[key])
    with pytest.raises(ScenarioError, match=re.escape(key) + ": expected"):
        with_overrides(BASE, {key: value})


def test_with_overrides_cross_checks_again():
    with pytest.raises(ScenarioError, match=r"consensus\.F: F = 2 is too large"):
        with_overrides(BASE, {"consensus.F": 2})
    s = with_overrides(BASE, {"consensus.F": 2, "team.n": 5, "attack.robots": (0, 3)})
    assert s.robustness == (3, 3)
    assert len(s.team.start_positions) == 5


def test_with_overrides_suggests_keys():
    with pytest.raises(ScenarioError, match=r"did you mean 'motion\.noise_scale'\?"):
        with_overrides(BASE, {"motion.noise_scal": 1.0})
    with pytest.raises(ScenarioError, match=r"mot\.noise_scale: unknown key"):
        with_overrides(BASE, {"mot.noise_scale": 1.0})


def _numeric_fields():
    """(dotted key, (lower bound, open)) of every number key with a lower bound, read from the
    schema's annotated types."""
    import typing

    from annotated_types import Ge, Gt

    from rmipp.sim.mission.scenario.schema import TABLES
    from rmipp.sim.mission.scenario.values import file_keys

    for table, cls in TABLES.items():
        hints = typing.get_type_hints(cls, include_extras=True)
        for key in file_keys(cls):
            if getattr(hints[key], "__origin__", None) not in (int, float):
                continue
            for m in hints[key].__metadata__:
                if isinstance(m, Ge | Gt):
                    yield f"{table}.{key}", (m.gt, True) if isinstance(m, Gt) else (m.ge, False)


@pytest.mark.parametrize(("key", "bound"), list(_numeric_fields()), ids=lambda v: str(v))
def test_every_lower_bound_is_enforced(key, bound):
    lo, open_low = bound
    for bad in [lo - 1, lo] if open_low else [lo - 1]:
        with pytest.raises(ScenarioError, match=re.escape(key)):
            with_overrides(BASE, {key: bad})
    with pytest.raises(ScenarioError, match=re.escape(key) + ": expected .* got boolean"):
        with_overrides(BASE, {key: True})


def test_radio_defaults_match_the_radio_model():
    from rmipp.sim.physics.comms import RadioModel

    r, model = parse_scenario({}).radio, RadioModel()
    assert (r.tx_power, r.sensitivity, r.path_loss_d0, r.d0) == (
        model.tx_power_dbm,
        model.sensitivity_dbm,
        model.reference_loss_db,
        model.reference_distance,
    )
    assert (r.exponent, r.wall_loss, r.shadowing_std) == (
        model.path_loss_exponent,
        model.wall_loss_db,
        model.shadowing_std_db,
    )


def test_obstacles_convert_to_world_boxes():
    from rmipp.sim.physics.world import Box

    s = load_scenario(SCENARIOS / "walls.toml")
    boxes = s.world.boxes()
    assert all(isinstance(b, Box) for b in boxes)
    assert [(b.centre, b.half_extents, b.height, b.yaw) for b in boxes] == [
        (o.centre, o.half_extents, o.height, o.yaw) for o in s.world.obstacles
    ]
