"""Tests of the work (computing time) estimates and of the per-area time and travel checks."""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
import pytest

from rmipp import scenarios as shipped
from rmipp.sim.commands import cli
from rmipp.sim.mission.scenario import ScenarioError, load_scenario, parse_scenario
from rmipp.sim.mission.scenario import workload as wl

#: The models are held to this factor against measured times on small cases (shared machine).
FACTOR = 5.0
#: The stages of every shipped scenario, measured by benchmarks/measure_work.py.
MEASURED = Path(__file__).resolve().parents[3] / "benchmarks" / "data" / "work_stages.json"


@pytest.fixture(autouse=True, scope="module")
def _warm():
    parse_scenario({"planning": {"areas": 1}})  # imports and first-use costs are not the check's


def _problems(mapping):
    started = time.perf_counter()
    with pytest.raises(ScenarioError) as info:
        parse_scenario(mapping)
    assert time.perf_counter() - started < 1.0  # decided in well under a second
    return info.value.problems


# --------------------------------------------------------------------------- refusals
SLOW_PLAN = {"team": {"n": 10}, "consensus": {"F": 1},
             "planning": {"probability_method": "monte_carlo", "probability_samples": 10_000_000}}


def test_a_long_mission_is_valid_and_refused_only_under_a_limit():
    sc = parse_scenario(SLOW_PLAN)  # hours of work: valid all the same
    assert wl.estimate_work(sc).total > 2 * 3600
    assert wl.check_work(sc) is None  # no limit asked for
    assert wl.check_work(sc, max_hours=1e4) is None


def test_a_meeting_plan_beyond_the_work_limit_names_the_samples_and_the_figures():
    line = wl.check_work(parse_scenario(SLOW_PLAN), max_hours=2)
    assert line.startswith("planning.probability_samples: the mission would take about ")
    assert "above the work limit 2 h" in line
    for part in ("meeting plan", "comm map", "information gains"):
        assert part in line
    assert "meeting_search" not in line  # the default search is already the adaptive one
    assert "--max-hours" in line
    predicted = wl.meeting_plan_seconds(10, 3, 10, 10, 10_000_000, "monte_carlo", "adaptive")
    assert f"{predicted / 3600:.3g} h" in line


def test_exact_diagrams_beyond_the_limit_name_the_probability_method():
    sc = parse_scenario({"team": {"n": 6}, "planning": {"probability_method": "exact"}})
    line = wl.check_work(sc, max_hours=0.1)  # 360 s; n = 6 exact: 200 x 12 s
    assert line.startswith("planning.probability_method: the mission would take about")
    assert "above the work limit 6 min" in line


def test_a_large_grid_beyond_the_work_limit_names_the_cell_size():
    # 10,000 cells with the exact gains: within 8 GiB, but 12 information-gain calls of O(N^3)
    sc = parse_scenario({"world": {"size": [100.0, 100.0]},
                         "planning": {"gain_approximation": "exact"}})
    line = wl.check_work(sc, max_hours=0.05)
    assert line.startswith("world.cell_size: the mission would take about")
    assert "raise world.cell_size" in line


def test_the_work_limit_follows_the_flag_then_the_environment(monkeypatch):
    sc = parse_scenario({})
    assert wl.work_limit() is None
    assert wl.work_limit(2) == 7200.0
    monkeypatch.setenv("RMIPP_WORK_LIMIT_HOURS", "1e-6")
    assert "above the work limit" in wl.check_work(sc)
    assert wl.check_work(sc, max_hours=10) is None  # the flag wins
    monkeypatch.setenv("RMIPP_WORK_LIMIT_HOURS", "soon")
    with pytest.raises(ValueError, match="RMIPP_WORK_LIMIT_HOURS must be a number > 0"):
        wl.work_limit()
    with pytest.raises(ValueError, match="--max-hours must be a number > 0"):
        wl.work_limit(-1.0)


def test_run_refuses_work_before_any_work_when_asked(tmp_path, capsys):
    path = tmp_path / "slow.toml"
    path.write_text('name = "slow"\n[team]\nn = 10\n[planning]\nprobability_method = '
                    '"monte_carlo"\nprobability_samples = 10000000\n')
    out = tmp_path / "never.rrd"
    started = time.perf_counter()
    assert cli.main(["run", str(path), "--out", str(out), "--max-hours", "2"]) == 2
    assert time.perf_counter() - started < 30.0  # imports only; the plan would take hours
    assert "above the work limit 2 h" in capsys.readouterr().err
    assert not out.exists()


def test_validate_reports_a_long_file_and_refuses_it_only_under_a_limit(tmp_path, capsys,
                                                                        monkeypatch):
    path = tmp_path / "slow.toml"
    path.write_text('name = "slow"\n[team]\nn = 10\n[planning]\nprobability_method = '
                    '"monte_carlo"\nprobability_samples = 10000000\n')
    assert cli.main(["validate", str(path)]) == 0
    out = capsys.readouterr().out
    assert "predicted work: " in out
    assert " h, " in out  # hours of meeting plan, reported
    assert cli.main(["validate", str(path), "--max-hours", "2"]) == 2
    err = capsys.readouterr().err
    assert f"{path}: planning.probability_samples: the mission would take about" in err
    monkeypatch.setenv("RMIPP_WORK_LIMIT_HOURS", "2")
    assert cli.main(["validate", str(path)]) == 2
    assert cli.main(["validate", str(path), "--max-hours", "1e6"]) == 0
    capsys.readouterr()
    assert cli.main(["validate", str(path), "--max-hours", "0"]) == 2
    assert "--max-hours must be a number > 0" in capsys.readouterr().err


@pytest.mark.parametrize("name", shipped.names())
def test_every_shipped_scenario_is_within_the_work_limit(name):
    scenario = load_scenario(shipped.path(name))
    est = wl.estimate_work(scenario)
    assert 0 < est.total < 3600.0
    assert all(np.isfinite(v) and v >= 0 for v in est.parts().values())


def test_validate_prints_the_estimates(capsys):
    assert cli.main(["validate", "quickstart"]) == 0
    out = capsys.readouterr().out
    assert "predicted work: comm map " in out
    assert "meeting plan " in out
    assert "information gains " in out
    assert "predicted memory: " in out
    assert " MiB" in out


# --------------------------------------------------------------------------- time per area
def test_an_area_time_no_robot_can_meet_names_max_area_time():
    problems = _problems({"motion": {"max_area_time": 2.0}, "team": {"speed": 0.5}})
    assert len(problems) == 1
    assert problems[0].startswith("motion.max_area_time: 2 s per area is too short: robot ")
    assert "at team.speed = 0.5 m/s" in problems[0]


def test_an_area_time_just_long_enough_is_accepted():
    from rmipp.sim.mission.scenario.feasibility import area_distances

    sc = parse_scenario({"planning": {"areas": 1}, "team": {"speed": 1.0}})
    starts = np.asarray(sc.team.start_positions)
    goals = np.asarray(sc.team.goal_positions)
    (d,) = area_distances(sc.grid(), starts, goals, 1, 10)
    np.testing.assert_allclose(d, np.linalg.norm(starts - goals, axis=1))
    need = float(d.max()) - sc.motion.arrival_tolerance
    parse_scenario({"planning": {"areas": 1}, "team": {"speed": 1.0},
                    "motion": {"max_area_time": need + 0.01}})
    assert "max_area_time" in _problems({"planning": {"areas": 1}, "team": {"speed": 1.0},
                                         "motion": {"max_area_time": need - 0.01}})[0]


def test_a_budget_below_the_straight_lines_names_planning_budget():
    problems = _problems({"planning": {"budget": 5.0}})
    assert len(problems) == 1
    assert problems[0].startswith("planning.budget: 5 m per area is below ")


def test_a_refused_budget_would_have_failed_the_planner():
    """The oracle: the planner itself refuses the first area with that budget."""
    from rmipp.planning.meetings import assign_goals
    from rmipp.planning.paths import plan_team

    sc = parse_scenario({"planning": {"areas": 1}})
    grid = sc.grid()
    starts = grid.index_of(np.asarray(sc.team.start_positions))
    goals = grid.index_of(np.asarray(sc.team.goal_positions))
    straight = float(np.linalg.norm(grid.centres[starts] - grid.centres[goals], axis=1).sum())
    problems = _problems({"planning": {"areas": 1, "budget": straight - 1.0}})
    assert problems[0].startswith("planning.budget:")
    cov = np.eye(grid.n_cells)
    with pytest.raises(ValueError, match="budget"):
        plan_team(grid, starts=starts, goals=assign_goals(grid, starts, goals),
                  area_cells=grid.areas(1)[0], covariances=[cov] * len(starts), alpha=2.0,
                  budget=straight - 1.0)


# --------------------------------------------------------------------------- against the clock
def _clock(call) -> float:
    """CPU seconds of ``call`` (the model's unit; a shared machine's load inflates wall time)."""
    started = time.process_time()
    call()
    return time.process_time() - started


def _within(measured: float, model: float, below: float = FACTOR) -> None:
    assert model / below <= measured <= model * FACTOR, (measured, model)


@pytest.mark.slow
def test_the_comm_map_model_against_the_clock():
    from rmipp.sim.physics.comms import CommunicationMap, RadioModel, clear_memory_cache
    from rmipp.sim.physics.world import World

    for side in (25, 40):
        xs = np.arange(side) + 0.5
        centres = np.array([(x, y) for y in xs for x in xs])
        clear_memory_cache()
        with World([], size=(float(side), float(side))) as world:
            seconds = _clock(lambda c=centres, w=world: CommunicationMap.build(
                c, RadioModel(), w.count_obstacles, pilot_samples=40, pings=8, seed=0))
        _within(seconds, wl.comm_map_seconds(side * side, 40))


@pytest.mark.slow
def test_the_information_model_against_the_clock():
    from rmipp.planning.gp import se_kernel_from_sqdist, squared_distances
    from rmipp.planning.information import information_gains

    for side in (30, 45):
        xs = np.arange(side) + 0.5
        centres = np.array([(x, y) for y in xs for x in xs])
        d2 = squared_distances(centres)
        n = len(centres)

        def one(d2=d2, n=n) -> None:
            k = se_kernel_from_sqdist(d2, 1.0, 2.0)
            k[np.diag_indices_from(k)] += 0.01
            information_gains(k, candidates=np.arange(n // 3), sensed=np.arange(0, n, 37))

        _within(_clock(one), wl.information_seconds(n, 1, 1))


@pytest.mark.slow
@pytest.mark.parametrize("n", [4, 6, 9, 12])
def test_the_check_model_against_the_clock(n):
    from rmipp.resilience.robustness import is_rs_robust

    graphs = {4: 20000, 6: 20000, 9: 1000, 12: 100}[n]
    rng = np.random.default_rng(0)
    stack = rng.random((graphs, n, n)) < rng.uniform(0.5, 1.0, (n, n))
    _within(_clock(lambda: is_rs_robust(stack, 2, 2)) / graphs, wl.check_cost(n))


@pytest.mark.slow
@pytest.mark.parametrize(("name", "below"), [("quickstart", 20.0), ("paper_n4_f1", FACTOR)])
def test_the_meeting_plan_model_against_the_clock(name, below):
    """Within the factor on the paper's world, where the 4-robot cost a placement was
    measured; in the open quickstart most placements settle at once, so the plan may take
    twenty times less there."""
    from rmipp.sim.mission import setup
    from rmipp.sim.mission.scenario import with_overrides
    from rmipp.sim.physics.world import World

    sc = with_overrides(load_scenario(shipped.path(name)), {
        "survey.cache": False, "planning.probability_method": "monte_carlo",
        "planning.probability_samples": 1000, "planning.meeting_samples": 1})
    grid = sc.grid()
    with World([o.to_box() for o in sc.world.obstacles], size=tuple(sc.world.size)) as world:
        comm, _ = setup.comm_map(sc, grid, world, setup.radio_model(sc))
        seconds = _clock(lambda: setup.meeting_plan(sc, grid, comm, sc.team.n, sc.consensus.F))
    _within(seconds, wl.estimate_work(sc).meeting_plan, below)

def test_minimum_area_time_is_the_boundary_of_the_check():
    from rmipp.sim.mission.scenario import with_overrides
    from rmipp.sim.mission.scenario.feasibility import minimum_area_time

    sc = load_scenario(shipped.path("walls"))
    least = minimum_area_time(sc)
    assert least > 0
    assert with_overrides(sc, {"motion.max_area_time": least + 0.01}).motion.max_area_time
    with pytest.raises(ScenarioError, match=r"motion\.max_area_time"):
        with_overrides(sc, {"motion.max_area_time": least - 0.01})


def test_the_on_demand_threshold_mirrors_the_communication_map():
    from rmipp.sim.physics.comms import DENSE_MAX_CELLS

    assert wl.ON_DEMAND_ABOVE_CELLS == DENSE_MAX_CELLS


def test_big_worlds_are_modelled_without_dense_matrices():
    # past the dense thresholds the comm map (on demand) keeps no N x N matrix: no N^3 term,
    # but it draws N^2 random keys for the pilot targets; the local gains are linear in N
    ratio = wl.comm_map_seconds(40_000, 40) / wl.comm_map_seconds(10_000, 40)
    assert 4.0 < ratio < 16.0, ratio
    assert wl.comm_map_seconds(1024, 40) > wl.comm_map_seconds(1025, 40)  # the N^3 term ends
    local = wl.information_seconds(10_000, 7, 3, local=True)
    assert local / wl.information_seconds(2_500, 7, 3, local=True) == pytest.approx(4.0)
    assert local < 0.01 * wl.information_seconds(10_000, 7, 3)
    # every obstacle makes each pilot ray dearer
    assert wl.comm_map_seconds(625, 40, 6) - wl.comm_map_seconds(625, 40, 0) == pytest.approx(
        6 * 625 * 40 * wl.COMM_PER_RAY_OBSTACLE)


def test_the_shipped_big_worlds_are_predicted_with_their_approximations():
    est = wl.estimate_work(load_scenario(shipped.resolve("world_100m")))
    assert est.information < 60.0  # local gains
    assert est.comm_map < 30.0  # on demand
    exhaustive = wl.meeting_plan_seconds(7, 4, 6, 5, 4000, "monte_carlo", "exhaustive")
    adaptive = wl.meeting_plan_seconds(7, 4, 6, 5, 4000, "monte_carlo", "adaptive")
    assert adaptive == pytest.approx(90 * wl.ADAPTIVE_PLACEMENT_SECONDS[7])
    assert adaptive < exhaustive


def _measured() -> dict:
    return json.loads(MEASURED.read_text())


def test_every_shipped_scenario_has_measured_stages():
    data = _measured()
    assert set(data["stages"]) == set(shipped.names())
    for run in data["runs"]:  # where and when: the claim names its commit, date and load
        assert run["date"]
        assert run["commit"]
        assert len(run["load_average_before"]) == 3
    for stages in data["stages"].values():
        assert {"comm_map", "meeting_plan", "information"} <= stages.keys()
        assert all(stages[k]["cpu"] > 0 for k in ("comm_map", "meeting_plan", "information"))


@pytest.mark.parametrize("name", shipped.names())
def test_the_estimates_are_within_3x_of_the_measured_stages(name):
    """Oracle: the CPU seconds of the three stages of one mission of every shipped scenario
    (benchmarks/measure_work.py, committed with date, commit and load)."""
    measured = _measured()["stages"][name]
    est = wl.estimate_work(load_scenario(shipped.path(name)))
    for stage, model in (("comm_map", est.comm_map), ("meeting_plan", est.meeting_plan),
                         ("information", est.information)):
        cpu = measured[stage]["cpu"]
        assert cpu / 3 <= model <= 3 * cpu, (stage, model, cpu)


@pytest.mark.parametrize("cells", ["10000", "40000"])
def test_the_big_comm_maps_are_within_3x_of_the_measured(cells):
    """The on-demand map of big open worlds (the quickstart at 100 x 100 and 200 x 200 m; on
    main the model gave 29 s for 40,000 cells where the map took 165 s)."""
    entry = _measured()["comm_map_alone"][cells]
    model = wl.comm_map_seconds(int(cells), 40, 1)
    assert entry["comm_map"]["cpu"] / 3 <= model <= 3 * entry["comm_map"]["cpu"]


def test_the_certificate_threshold_mirrors_the_robustness_checks():
    from rmipp.resilience import robustness

    assert wl.CERTIFICATE_MIN_NODES == robustness.CERTIFICATE_MIN_NODES


def test_the_adaptive_plan_uses_the_measured_cost_a_placement():
    # the calibration points themselves, per placement: (m - 1) f K placements
    for n, seconds in wl.ADAPTIVE_PLACEMENT_SECONDS.items():
        assert wl.meeting_plan_seconds(n, 3, 5, 10, 4000, "monte_carlo", "adaptive") == (
            pytest.approx(100 * seconds))
    sizes = range(5, 25)
    per = [wl.adaptive_placement_seconds(n, 4000) for n in sizes]
    assert (np.diff(per) > 0).all()  # from 5 robots on, grows with the team, beyond the points
    assert wl.adaptive_placement_seconds(20, 8000) == pytest.approx(2 * per[20 - 5])
    assert wl.adaptive_placement_seconds(2, 4000) == pytest.approx(wl.ADAPTIVE_PLACEMENT_SECONDS[4])
    # a 16-robot plan is minutes, not the hours of the exhaustive formula
    adaptive = wl.meeting_plan_seconds(16, 3, 5, 10, 4000, "monte_carlo", "adaptive")
    assert adaptive < 3600
    assert wl.meeting_plan_seconds(16, 3, 5, 10, 4000, "monte_carlo", "exhaustive") > 10 * adaptive


def test_a_twenty_robot_team_is_accepted():
    sc = parse_scenario({
        "team": {"n": 20}, "consensus": {"F": 4}, "attack": {"robots": [0, 5, 10, 15]},
        "planning": {"subareas": 5}})  # refused before: the exhaustive formula gave days
    plan = wl.estimate_work(sc).meeting_plan
    assert 60.0 < plan < 2 * 3600.0
