"""Tests of the mutation runner's mutant generation (scripts/mutate.py)."""

from __future__ import annotations

import ast
import importlib.util
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def mutate():
    spec = importlib.util.spec_from_file_location("_mutate_script", ROOT / "scripts" / "mutate.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["_mutate_script"] = module
    spec.loader.exec_module(module)
    yield module
    del sys.modules["_mutate_script"]


SOURCE = '''"""Module docstring: not mutated."""
import logging

log = logging.getLogger(__name__)
LIMIT = 3


def f(a: int, b: float = 2.0) -> float:
    """Docstring: not mutated."""
    log.debug("not mutated %s", f"{a + 1}")
    c = a * (b - 1)
    if c <= LIMIT and not a:
        return -c
    return c
'''


def test_every_mutant_is_one_local_change(mutate):
    mutants = mutate.find_mutants(SOURCE)
    after = {(m.kind, mutate.diff_line(SOURCE, m)[1]) for m in mutants}
    expected = {
        ("stmt", "pass"),  # c = ...
        ("op", "c = (a / (b - 1))"),
        ("op", "c = a * ((b + 1))"),
        ("const", "c = a * (b - (2))"),
        ("cmp", "if (c < LIMIT) and not a:"),
        ("bool", "if (c <= LIMIT or not a):"),
        ("not", "if c <= LIMIT and (a):"),
        ("not", "return (c)"),
    }
    assert after == expected
    original = ast.dump(ast.parse(SOURCE))
    for m in mutants:
        mutated = m.apply(SOURCE)
        assert ast.dump(ast.parse(mutated)) != original
        # exactly one contiguous change, inside the function body
        assert mutated[: m.start] == SOURCE[: m.start]
        assert mutated[m.start + len(m.text) :] == SOURCE[m.end :]
        assert m.line >= SOURCE.splitlines().index("    c = a * (b - 1)") + 1


def test_parentheses_keep_the_mutated_precedence(mutate):
    src = "def g(c, a, b):\n    return c - a * b\n"
    by_text = {mutate.diff_line(src, m)[1] for m in mutate.find_mutants(src)}
    assert "return c - (a / b)" in by_text
    ns: dict = {}
    exec(next(m for m in mutate.find_mutants(src) if "a / b" in m.text).apply(src), ns)
    assert ns["g"](10, 4, 2) == 8


def test_module_names_and_test_files_follow_the_layout(mutate):
    assert mutate.module_name(ROOT / "resilience" / "robustness.py") == (
        "rmipp.resilience.robustness"
    )
    assert mutate.module_name(ROOT / "sim" / "mission" / "loop.py") == "rmipp.sim.mission.loop"
    assert mutate.test_files(ROOT / "planning" / "gp.py") == ["tests/planning/test_gp.py"]
    assert "tests/sim/mission/test_couplings.py" in mutate.test_files(
        ROOT / "sim" / "mission" / "loop.py"
    )
    with pytest.raises(ValueError, match="expected a module under"):
        mutate.module_name(ROOT / "tests" / "conftest.py")
    # the folders are pyproject's package-dir, not a copy of it
    assert mutate.module_name(ROOT / "scenarios" / "__init__.py") == "rmipp.scenarios"
    assert set(mutate.PACKAGE_DIRS.values()) >= {"rmipp", "rmipp.sim", "rmipp.scenarios"}
