"""The size limits of the house rules cannot regress: no module of the library over 500 lines, no
function over 100.

The library is every ``.py`` file of the repository outside ``tests/``, the virtual environment,
build and output folders (``benchmarks/`` and ``scripts/`` included). A module's size is its
number of lines; a function's (methods and nested functions included) runs from its ``def`` line
to its last line, with its docstring and without its decorators, as :mod:`ast` reports them.
"""

from __future__ import annotations

import ast
import textwrap
from collections.abc import Iterator
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MAX_MODULE_LINES = 500
MAX_FUNCTION_LINES = 100
#: Top-level folders that are not the library (tests, environments, build and run outputs).
NOT_LIBRARY = frozenset({"tests", "build", "dist", "runs", "results"})


def library_files(root: Path = ROOT) -> Iterator[Path]:
    """Every ``.py`` file of the library below ``root`` (hidden folders such as ``.venv``
    skipped)."""
    for path in sorted(root.rglob("*.py")):
        parts = path.relative_to(root).parts
        if parts[0] in NOT_LIBRARY or any(p.startswith(".") for p in parts):
            continue
        yield path


def function_sizes(source: str) -> list[tuple[str, int]]:
    """(qualified name, lines) of every function and method of ``source``."""
    found: list[tuple[str, int]] = []

    def visit(node: ast.AST, prefix: str) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef):
                name = f"{prefix}{child.name}"
                found.append((name, child.end_lineno - child.lineno + 1))
                visit(child, name + ".")
            elif isinstance(child, ast.ClassDef):
                visit(child, f"{prefix}{child.name}.")
            else:
                visit(child, prefix)

    visit(ast.parse(source), "")
    return found


def test_the_measure_counts_from_def_to_the_last_line() -> None:
    body = "\n".join(f"        x{i} = {i}" for i in range(98))  # in the method
    source = textwrap.dedent('''
        import functools


        class A:
            @functools.cache
            def method(self):
                """Doc."""
        ''') + body + "\n\n\ndef short():\n    def inner():\n        return 1\n    return inner\n"
    sizes = dict(function_sizes(source))
    assert sizes == {"A.method": 100, "short": 4, "short.inner": 2}
    # one line more is over the limit
    longer = source.replace("x0 = 0", "x0 = 0\n        y = 0")
    assert dict(function_sizes(longer))["A.method"] == 101


def test_the_library_is_found() -> None:
    files = {p.relative_to(ROOT).as_posix() for p in library_files()}
    assert {"sim/physics/kernel/team.py", "planning/gp.py", "benchmarks/mission_cpu_ab.py"} <= files
    assert not any(f.startswith(("tests/", ".venv/")) for f in files)


def test_no_module_over_500_lines_and_no_function_over_100() -> None:
    too_long = []
    for path in library_files():
        text = path.read_text(encoding="utf-8")
        rel = path.relative_to(ROOT).as_posix()
        lines = len(text.splitlines())
        if lines > MAX_MODULE_LINES:
            too_long.append(f"{rel}: {lines} lines (module limit {MAX_MODULE_LINES})")
        too_long += [
            f"{rel}: {name} {size} lines (function limit {MAX_FUNCTION_LINES})"
            for name, size in function_sizes(text)
            if size > MAX_FUNCTION_LINES
        ]
    assert not too_long, "split by concept:\n" + "\n".join(too_long)
