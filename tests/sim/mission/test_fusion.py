"""Map fusion in the mission (sim.mission.fusion): the [fusion] table, the record, the fused
maps against the centralised honest GP, the recording of fused maps."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from rmipp.sim.mission.loop import run_mission
from rmipp.sim.mission.observer import ComposedObserver, FusedMapObserver, NullObserver
from rmipp.sim.mission.recording import RerunRecorder
from rmipp.sim.mission.results import MissionResult
from rmipp.sim.mission.scenario import (
    ScenarioError,
    load_scenario,
    parse_scenario,
    scenario_to_dict,
    with_overrides,
)
from tests.sim.mission.test_recording import NAMES, NX, NY, _read, drive

ROOT = Path(__file__).resolve().parents[3]
FUSED = ("mae_fused", "rmse_fused", "smse_fused", "nlpd_fused")


def _quick(**overrides):
    sc = load_scenario(ROOT / "scenarios" / "quickstart.toml")
    return with_overrides(sc, {"motion.backend": "kinematic", **overrides})


# ------------------------------------------------------------------------------ the table
def test_fusion_table_defaults_and_round_trip():
    sc = parse_scenario({})
    assert sc.fusion.method == "none"
    assert sc.fusion.threshold == 5.0
    assert scenario_to_dict(sc)["fusion"]["method"] == "none"
    sc = parse_scenario({"fusion": {"method": "resilient", "threshold": 4.0}})
    assert parse_scenario(scenario_to_dict(sc)) == sc


@pytest.mark.parametrize(("table", "match"), [
    ({"method": "resilent"}, "did you mean 'resilient'"),
    ({"threshold": 0}, "fusion.threshold"),
    ({"noise_factor": 0.5}, "fusion.noise_factor"),
    ({"atack": "sleeper"}, "did you mean 'fusion.attack'"),
    ({"attack": "fram"}, "did you mean 'frame'"),
    ({"plan_tolerance": 0}, "fusion.plan_tolerance"),
    ({"conviction": -1}, "fusion.conviction"),
])
def test_fusion_table_rejects_bad_values(table, match):
    with pytest.raises(ScenarioError, match=match):
        parse_scenario({"fusion": table})


def test_suite_attacks_and_redundancy_keys_parse():
    for attack in ("readings", "subthreshold", "sleeper", "frame", "equivocate", "smooth",
                   "exclusive"):
        assert parse_scenario({"fusion": {"attack": attack}}).fusion.attack == attack
    sc = parse_scenario({"planning": {"redundancy": 2}})
    assert sc.planning.redundancy == 2
    assert parse_scenario({}).planning.redundancy == 1
    assert parse_scenario(scenario_to_dict(sc)) == sc


@pytest.mark.parametrize(("tables", "match"), [
    ({"planning": {"redundancy": 0}}, "planning.redundancy"),
    ({"planning": {"redundancy": 5}, "team": {"n": 4}}, "redundancy = 5 .* team.n = 4"),
    ({"planning": {"redundancy": 2, "budget": 40.0}}, "unlimited planning.budget"),
])
def test_redundancy_is_checked_against_the_team_and_the_budget(tables, match):
    with pytest.raises(ScenarioError, match=match):
        parse_scenario(tables)


# ------------------------------------------------------------------------------ missions
def _calm(F: int):
    """Quickstart with nobody attacking and resilient fusion."""
    sc = _quick(**{"fusion.method": "resilient", "consensus.F": F, "attack.robots": []})
    return run_mission(sc, seed=1)


@pytest.fixture(scope="module")
def calm():
    return _calm(0)


@pytest.fixture(scope="module")
def attacked():
    """Quickstart with the paper's attacker (robot 0) and resilient fusion."""
    return run_mission(_quick(**{"fusion.method": "resilient"}), seed=1)


def test_fused_maps_equal_the_centralised_gp_when_no_attacker_is_possible(calm):
    """F = 0: nothing to trim, every block reaches everyone, so every fused map is the
    centralised honest GP (same data, same fit)."""
    data = calm.to_dict()
    rec = data["fusion"]
    assert all(h == rec["meetings"][-1]["blocks_held"][0] for h in rec["meetings"][-1]
               ["blocks_held"])
    for robot, screening in zip(data["robots"], rec["robots"], strict=True):
        assert screening["removed"] == []
        assert screening["convicted"] == []
        assert screening["budget"] == 0
        assert screening["clipped"] == 0
        assert robot["rmse_fused"] == pytest.approx(data["baselines"]["centralised_rmse"],
                                                    rel=1e-6)
        assert robot["nlpd_fused"] == pytest.approx(data["baselines"]["centralised_nlpd"],
                                                    rel=1e-5, abs=1e-6)
        assert robot["rmse_fused"] < robot["rmse"]  # and better than the robot's own map


def test_nobody_attacking_but_F_possible_costs_no_harm():
    """F = 1 and nobody attacks: nobody can be convicted, so the hull trims what only one
    robot sensed; the fused map lies between the own map and the centralised GP's quality."""
    data = _calm(1).to_dict()
    central = data["baselines"]["centralised_rmse"]
    for robot, screening in zip(data["robots"], data["fusion"]["robots"], strict=True):
        assert screening["budget"] == 1
        assert screening["clipped"] > 0
        assert central - 1e-9 <= robot["rmse_fused"] <= 1.05 * robot["rmse"]


def test_resilient_fusion_convicts_the_papers_attacker(attacked):
    data = attacked.to_dict()
    base = data["baselines"]
    for robot, screening in zip(data["robots"], data["fusion"]["robots"], strict=True):
        if robot["attacked"]:
            assert screening is None
            assert "rmse_fused" not in robot
            continue
        assert screening["convicted"] == [0]
        assert screening["budget"] == 0
        assert robot["rmse_fused"] <= 1.2 * base["centralised_rmse"]
        assert robot["rmse_fused"] < 0.7 * base["naive_rmse"]


def test_record_has_bytes_per_link_and_round_trips(attacked, tmp_path):
    data = attacked.to_dict()
    n = attacked.n
    for meeting in data["fusion"]["meetings"]:
        link = np.array(meeting["link_bytes"])
        assert link.shape == (n, n)
        assert np.all(np.diag(link) == 0)
        assert meeting["total_bytes"] == link.sum() > 0
    assert set(FUSED) <= set(data["robots"][1])
    assert {"centralised_rmse", "centralised_smse", "centralised_nlpd", "naive_rmse",
            "pointwise_wmsr_rmse"} <= set(data["baselines"])
    assert data["fusion"]["information"] > 0
    again = MissionResult.from_dict(json.loads(json.dumps(data)))
    assert again.to_dict() == json.loads(json.dumps(data))


def test_default_record_has_no_fusion_fields():
    sc = _quick(**{"planning.areas": 1})
    data = run_mission(sc, seed=2).to_dict()
    assert "baselines" not in data
    assert "fusion" not in data
    assert not set(FUSED) & set(data["robots"][0])


def _held_fusion(sc, seed):
    """Run a mission and keep its TeamFusion (the loop drops it after scoring)."""
    from rmipp.sim.mission import fusion as fusion_module

    kept = {}
    finish = fusion_module.TeamFusion.finish

    def keep(self, robots, observer=None, t=0.0, attacked=None):
        kept["fusion"] = self
        return finish(self, robots, observer, t, attacked)

    fusion_module.TeamFusion.finish = keep
    try:
        result = run_mission(sc, seed=seed)
    finally:
        fusion_module.TeamFusion.finish = finish
    return result, kept["fusion"]


def test_honest_readings_lie_near_their_announced_plans():
    """The soundness of plan convictions: every honest reading of a mission is tagged within
    the tolerance of its robot's announced plan for that area (with motion noise on)."""
    sc = _quick(**{"fusion.method": "resilient", "motion.noise_scale": 2.0})
    _, fusion = _held_fusion(sc, seed=3)
    from rmipp.planning.fusion.admissibility import plan_distance

    worst = max(float(plan_distance(x, fusion.plans[b]).max())
                for b, (x, _) in fusion.blocks.items())
    assert worst < sc.fusion.plan_tolerance
    assert {b for b in fusion.blocks} <= set(fusion.plans)


@pytest.mark.parametrize("attack", ["subthreshold", "frame", "equivocate", "smooth",
                                    "exclusive", "sleeper"])
def test_suite_attacks_do_no_harm_in_a_mission(attack):
    """Each attack of the suite on quickstart (seed 1): the attack ran as designed (scaled ones
    pooled by everybody, the equivocator convicted, the framer fabricating) and no honest
    robot's fused map is worse than 1.05 x its own map (measured on this seed; the guarantee is
    the hull's, tests/planning/test_fusion_hull.py)."""
    sc = _quick(**{"fusion.method": "resilient", "fusion.attack": attack})
    data = run_mission(sc, seed=1).to_dict()
    adv = data["fusion"]["adversary"]
    honest = [r for r in data["fusion"]["robots"] if r is not None]
    if attack == "equivocate":
        assert all(0 in r["convicted"] for r in honest)
    elif attack == "frame":
        assert adv["targets"] == {"0": 1}
    else:
        assert adv["scale"] != 0
        assert all(0 in r["accepted"] for r in honest)
    for robot in data["robots"]:
        if not robot["attacked"]:
            assert robot["rmse_fused"] <= 1.05 * robot["rmse"]


def test_redundancy_makes_squads_share_their_paths():
    sc = _quick(**{"fusion.method": "resilient", "planning.redundancy": 2})
    result, fusion = _held_fusion(sc, seed=1)
    one = run_mission(_quick(**{"fusion.method": "resilient"}), seed=1).to_dict()
    for area in range(sc.planning.areas):
        for leader, member in ((0, 1), (2, 3)):
            lead = {tuple(p) for p in fusion.plans[(leader, area)]}
            assert lead <= {tuple(p) for p in fusion.plans[(member, area)]}
    assert result.to_dict()["fusion"]["information"] < one["fusion"]["information"]


# ------------------------------------------------------------------------------ recording
def test_fused_map_is_optional_and_recorded(tmp_path):
    assert isinstance(NullObserver(), FusedMapObserver)
    path = tmp_path / "fused.rrd"
    recorder = RerunRecorder(path)

    class Old:  # an observer written before fusion existed
        def __getattr__(self, name):
            if name == "on_fused_map":
                raise AttributeError(name)
            return lambda **kw: None

    both = ComposedObserver(recorder, NullObserver(), Old())
    drive(both)
    mean = np.linspace(-1, 1, NX * NY)
    both.on_fused_map(t=3.0, robot=1, mean=mean, variance=np.full(NX * NY, 0.2))
    recorder.close()
    entities = {e.lstrip("/"): v for e, v in _read(path).items()}
    assert f"maps/fused/{NAMES[1]}" in entities
    assert f"maps/fused/{NAMES[1]}/variance" in entities
    assert not any(e.startswith(f"maps/fused/{NAMES[0]}") for e in entities)
