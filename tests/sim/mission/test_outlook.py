"""The meetings' outlook of ``rmipp validate`` (sim.mission.outlook) and its warning lines."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from rmipp import scenarios as shipped
from rmipp.resilience.degree_bound import degree_bound
from rmipp.resilience.probability import probability_rs_robust
from rmipp.sim.commands import cli
from rmipp.sim.mission import setup
from rmipp.sim.mission.outlook import WARN_BELOW, link_stack, meeting_outlook
from rmipp.sim.mission.scenario import load_scenario
from rmipp.sim.mission.scenario.loading import with_overrides

HEAVIER = ("pybullet", "networkx", "scipy", "numba")


@pytest.fixture
def walls_right(tmp_path):
    """walls as it was before its goals were chosen by P_r: the right column."""
    text = shipped.path("walls").read_text().replace('goals = "robust"', 'goals = "right"')
    path = tmp_path / "walls_right.toml"
    path.write_text(text)
    return path


def test_links_are_the_radio_models_with_the_worlds_wall_count():
    sc = load_scenario(shipped.path("walls"))
    grid = sc.grid()
    rng = np.random.default_rng(0)
    cells = np.stack([rng.choice(grid.free_indices, 5, replace=False) for _ in range(30)])
    # off the cell centres, so that no link is tangent to a wall (tests/sim/physics/
    # test_crossings.py: those Bullet decides by its numerics)
    pos = grid.centres[cells] + rng.uniform(-0.2, 0.2, (*cells.shape, 2))
    got = link_stack(sc, pos)
    radio = setup.radio_model(sc)
    n = cells.shape[1]
    with setup.new_world(sc) as world:
        for k in range(len(cells)):
            a, b = np.repeat(pos[k], n, axis=0), np.tile(pos[k], (n, 1))
            p = radio.link_probability(a, b, world.count_obstacles(a, b)).reshape(n, n)
            np.fill_diagonal(p, 0.0)
            np.testing.assert_allclose(got[k], p, rtol=1e-12, atol=1e-15)


def test_walls_at_the_right_column_cannot_be_robust(walls_right):
    sc = load_scenario(walls_right)
    final = meeting_outlook(sc)[-1]
    assert final.final
    assert final.placements == 1
    pos = np.asarray(sc.team.goal_positions)[None]
    p = link_stack(sc, pos)[0]
    assert final.bound == pytest.approx(degree_bound(p, 2))
    exact = probability_rs_robust(p, 2, 2, method="exact").value
    assert exact <= final.bound < WARN_BELOW  # the bound holds and is small here


def test_validate_warns_for_walls_at_the_right_column_only(walls_right, capsys):
    paper = shipped.path("paper_n4_f1")
    assert cli.main(["validate", str(walls_right), str(paper), "walls"]) == 0
    out, err = capsys.readouterr()
    warnings = [line for line in out.splitlines() if line.startswith("warning ")]
    assert err == ""
    assert len(warnings) == 1
    assert warnings[0].startswith(f"warning {walls_right}: meeting 2 (final, at the goals): ")
    assert "(2, 2)-robust" in warnings[0]
    assert "at most 0.000224 (below 0.05)" in warnings[0]


def test_a_planned_meeting_that_cannot_be_robust_is_named(tmp_path):
    # walls with a radio too weak for anything but neighbours: every meeting warns
    sc = with_overrides(load_scenario(shipped.path("walls")), {"radio.tx_power": -30.0})
    lines = [o for o in meeting_outlook(sc) if o.bound < WARN_BELOW]
    assert [o.meeting for o in lines] == [0, 1, 2]
    assert lines[0].placements == 60  # 6 subareas x 10 placements, as the plan samples
    assert "best P_r" in lines[0].describe(2, 2)
    assert "end of area 0" in lines[0].describe(2, 2)


def test_validating_a_warned_file_loads_no_heavy_library(walls_right):
    probe = (
        "import json, sys\n"
        "from rmipp.sim.commands.cli import main\n"
        f"assert main(['validate', {str(walls_right)!r}]) == 0\n"
        f"print(json.dumps([m for m in {HEAVIER!r} if m in sys.modules]))"
    )
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                         check=True)
    lines = out.stdout.strip().splitlines()
    assert any(line.startswith("warning ") for line in lines)
    assert json.loads(lines[-1]) == []
