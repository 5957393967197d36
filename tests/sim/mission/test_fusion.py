"""Map fusion in the mission (sim.mission.fusion): the [fusion] table, the record, the fused
maps against the centralised honest GP, the recording of fused maps."""

from __future__ import annotations

import dataclasses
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
@pytest.fixture(scope="module")
def calm(tmp_path_factory):
    """Quickstart with nobody attacking and resilient fusion."""
    sc = _quick(**{"fusion.method": "resilient"})
    sc = dataclasses.replace(sc, attack=dataclasses.replace(sc.attack, robots=()))
    return run_mission(sc, seed=1)


@pytest.fixture(scope="module")
def attacked():
    """Quickstart with the paper's attacker (robot 0) and resilient fusion."""
    return run_mission(_quick(**{"fusion.method": "resilient"}), seed=1)


def test_fused_maps_equal_the_centralised_gp_when_nobody_attacks(calm):
    data = calm.to_dict()
    rec = data["fusion"]
    # every block reached every robot ...
    assert all(h == rec["meetings"][-1]["blocks_held"][0] for h in rec["meetings"][-1]
               ["blocks_held"])
    # ... nobody was removed, and each fused map is the centralised honest GP
    for robot, screening in zip(data["robots"], rec["robots"], strict=True):
        assert screening["removed"] == []
        assert robot["rmse_fused"] == pytest.approx(data["baselines"]["centralised_rmse"],
                                                    rel=1e-6)
        assert robot["nlpd_fused"] == pytest.approx(data["baselines"]["centralised_nlpd"],
                                                    rel=1e-5, abs=1e-6)
        assert robot["rmse_fused"] < robot["rmse"]  # and better than the robot's own map


def test_resilient_fusion_removes_the_papers_attacker(attacked):
    data = attacked.to_dict()
    base = data["baselines"]
    for robot, screening in zip(data["robots"], data["fusion"]["robots"], strict=True):
        if robot["attacked"]:
            assert screening is None
            assert "rmse_fused" not in robot
            continue
        assert 0 in screening["removed"]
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
    again = MissionResult.from_dict(json.loads(json.dumps(data)))
    assert again.to_dict() == json.loads(json.dumps(data))


def test_default_record_has_no_fusion_fields():
    sc = _quick(**{"planning.areas": 1})
    data = run_mission(sc, seed=2).to_dict()
    assert "baselines" not in data
    assert "fusion" not in data
    assert not set(FUSED) & set(data["robots"][0])


@pytest.mark.slow
def test_designed_adversary_is_accepted_and_bounded():
    sc = _quick(**{"fusion.method": "resilient", "fusion.attack": "subthreshold"})
    data = run_mission(sc, seed=1).to_dict()
    adv = data["fusion"]["adversary"]
    assert adv["scale"] != 0
    assert adv["shift_rms"] > 0
    assert adv["bound_ratio_max"] <= 1.0 + 1e-9  # the proved bound of docs/fusion.md
    assert all(0 in s["accepted"] for s in data["fusion"]["robots"] if s is not None)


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
