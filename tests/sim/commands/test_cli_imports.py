"""The command line starts fast: building the parser loads none of the heavy libraries.

matplotlib, rerun, scipy.stats and scipy.optimize take about a second each to import on the
development machine; `rmipp validate` needs none of them, so they load only in the commands (and
functions) that use them.
"""

from __future__ import annotations

import json
import subprocess
import sys

HEAVY = ("matplotlib", "rerun", "scipy.stats", "scipy.optimize")
#: Validation still loads pybullet (sim.physics.world, for the obstacle mask); nothing else here.
HEAVIER = (*HEAVY, "pybullet")


def _loaded_after(code: str, heavy: tuple[str, ...] = HEAVY) -> list[str]:
    probe = (
        "import json, sys\n"
        f"{code}\n"
        f"print(json.dumps([m for m in {heavy!r} if m in sys.modules]))"
    )
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                         check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_building_the_parser_loads_no_heavy_library():
    assert _loaded_after("from rmipp.sim.commands.cli import build_parser; build_parser()",
                         HEAVIER) == []


def test_validating_a_scenario_loads_no_heavy_library():
    code = (
        "from rmipp.sim.commands.cli import main\n"
        "assert main(['validate', 'quickstart']) == 0"
    )
    assert _loaded_after(code) == []


def test_the_probe_sees_a_heavy_import():
    # the test above could not fail if the probe never reported anything
    assert "scipy.stats" in _loaded_after("import scipy.stats")


def test_importing_the_command_line_loads_no_heavy_library():
    assert _loaded_after("import rmipp.sim.commands.cli", HEAVIER) == []
    code = ("from rmipp.sim.commands.cli import main\n"
            "try:\n    main(['--help'])\nexcept SystemExit:\n    pass")
    assert _loaded_after(code, HEAVIER) == []
