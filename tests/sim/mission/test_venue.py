"""Meeting venue, placement and attacker draws (sim/mission/venue.py), and their scenario keys."""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import numpy as np
import pytest

from rmipp.planning.meetings import AreaMeeting, SubareaScore
from rmipp.resilience.consensus import StubbornAttacker, run_consensus
from rmipp.sim.mission.scenario import ScenarioError, load_scenario, with_overrides
from rmipp.sim.mission.venue import attacker_indices, meeting_cells

ROOT = Path(__file__).resolve().parents[3]


def _score(subarea: int, placements: list[list[int]], probabilities: list[float]):
    k = len(placements)
    return SubareaScore(
        area=0, subarea=subarea, cells=np.unique(np.array(placements)), feasible=True,
        reason="", placements=np.array(placements), probabilities=np.array(probabilities),
        probability_stderr=np.zeros(k), methods=("exact",) * k, rounds=np.ones(k),
        rounds_stderr=np.zeros(k), rounds_truncated=np.zeros(k, bool),
    )


@pytest.fixture
def choice() -> AreaMeeting:
    a = _score(0, [[1, 2], [3, 4], [5, 6]], [0.2, 0.9, 0.5])
    b = _score(1, [[7, 8], [9, 10]], [0.7, 0.1])
    return AreaMeeting(area=0, chosen=0, scores=(a, b), random_subarea=1)


def test_planned_best_is_the_best_placement_of_sb_star(choice) -> None:
    score, cells = meeting_cells(choice, 1, meeting="planned", placement="best",
                                 rng=np.random.default_rng(0))
    assert score.subarea == 0
    assert cells.tolist() == [3, 4]
    assert cells.tolist() == choice.placement.tolist()


def test_random_subarea_and_random_placement(choice) -> None:
    score, cells = meeting_cells(choice, 1, meeting="random", placement="best",
                                 rng=np.random.default_rng(0))
    assert (score.subarea, cells.tolist()) == (1, [7, 8])
    rng = np.random.default_rng(1)
    drawn = Counter(
        tuple(meeting_cells(choice, 1, meeting="planned", placement="random", rng=rng)[1])
        for _ in range(3000)
    )
    assert set(drawn) == {(1, 2), (3, 4), (5, 6)}
    assert all(abs(c / 3000 - 1 / 3) < 0.04 for c in drawn.values())  # about 5 sigma
    with pytest.raises(ValueError, match="meeting must be"):
        meeting_cells(choice, 1, meeting="sb*", placement="best", rng=rng)


def test_attackers_drawn_per_seed_are_deterministic_and_cover_the_team() -> None:
    base = load_scenario(ROOT / "scenarios" / "paper_n6_f2.toml")
    sc = with_overrides(base, {"attack.count": 2})
    draws = [attacker_indices(sc, seed) for seed in range(400)]
    assert draws[:5] == [attacker_indices(sc, seed) for seed in range(5)]
    assert all(len(d) == 2 and len(set(d)) == 2 and d == tuple(sorted(d)) for d in draws)
    counts = Counter(i for d in draws for i in d)
    assert set(counts) == set(range(6))
    # Every robot is an attacker with probability 2/6: 800 draws, each count about 133 +/- 11.
    assert all(abs(c - 800 / 6) < 50 for c in counts.values())
    assert attacker_indices(base, 3) == base.attack.robots


def test_beyond_tolerance_is_an_explicit_opt_in() -> None:
    base = load_scenario(ROOT / "scenarios" / "paper_n4_f1.toml")
    with pytest.raises(ScenarioError, match="beyond_tolerance"):
        with_overrides(base, {"attack.robots": [0, 1]})
    with pytest.raises(ScenarioError, match="beyond_tolerance"):
        with_overrides(base, {"attack.count": 2})
    with pytest.raises(ScenarioError, match=r"attack\.count"):
        with_overrides(base, {"attack.count": 5, "attack.beyond_tolerance": True})
    ok = with_overrides(base, {"attack.count": 2, "attack.beyond_tolerance": True})
    assert ok.attack.count == 2
    planned = with_overrides(base, {"planning.meeting": "random", "planning.placement": "random"})
    assert (planned.planning.meeting, planned.planning.placement) == ("random", "random")
    with pytest.raises(ScenarioError, match=r"planning\.meeting"):
        with_overrides(base, {"planning.meeting": "best"})


def test_consensus_beyond_tolerance_runs_and_breaks() -> None:
    # Complete graph on 4 robots, F = 1, two stubborn attackers at 10: W-MSR trims one value
    # each side, so the normal robots are pulled out of their initial hull [1, 2].
    initial = np.array([[0.0], [0.0], [1.0], [2.0]])
    graph = ~np.eye(4, dtype=bool)
    attackers = {0: StubbornAttacker(np.array([10.0])), 1: StubbornAttacker(np.array([10.0]))}
    with pytest.raises(ValueError, match="exceed F=1"):
        run_consensus(initial, graph, F=1, attackers=attackers)
    result = run_consensus(initial, graph, F=1, attackers=attackers, beyond_tolerance=True,
                           max_rounds=200)
    assert result.final[2:, 0].min() > 2.0  # outside the normal robots' hull: the guarantee fails
