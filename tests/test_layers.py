"""The import direction cannot rot: commands -> experiments -> mission -> physics -> planning ->
resilience, and nothing imports upward.

Every ``import`` and ``from ... import`` in the three packages is parsed with :mod:`ast`
(function-level imports included) and checked against the layer order below. The old top-level
names (``sim``, ``planning``, ``resilience`` without ``rmipp.``) are refused too: they would load
a second copy of a module.
"""

from __future__ import annotations

import ast
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

#: Package prefix -> layer; a module may import its own layer and the ones below it.
LAYERS: dict[str, int] = {
    "rmipp.resilience": 0,
    "rmipp.planning": 1,
    "rmipp.sim.physics": 2,
    "rmipp.sim.mission": 3,
    "rmipp.sim.experiments": 4,
    "rmipp.sim.commands": 5,
    "rmipp.__main__": 6,  # ``python -m rmipp``: the command line's entry point, above it
}
#: Importable from every layer: they import nothing of the project's.
NEUTRAL = ("rmipp.sim.threads", "rmipp.sim.files", "rmipp.sim.fingerprint", "rmipp.sim.progress",
           "rmipp.scenarios")
#: Repository folder -> import package, as pyproject's ``[tool.setuptools.package-dir]`` maps them.
FOLDERS = {
    folder: package for package, folder in tomllib.loads(
        (ROOT / "pyproject.toml").read_text(encoding="utf-8"))["tool"]["setuptools"]["package-dir"]
    .items()
}
OLD_NAMES = ("sim", "planning", "resilience")


def _module_name(path: Path) -> str:
    rel = path.relative_to(ROOT).with_suffix("")
    top, *rest = rel.parts
    parts = [*FOLDERS[top].split("."), *rest]
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def layer_of(module: str) -> int | None:
    """The layer of ``module``: the longest matching prefix of :data:`LAYERS`."""
    best = None
    for prefix, layer in LAYERS.items():
        if (module == prefix or module.startswith(prefix + ".")) and (
            best is None or len(prefix) > len(best[0])
        ):
            best = (prefix, layer)
    return None if best is None else best[1]


def imported_modules(source: str, module: str) -> list[tuple[int, str]]:
    """(line, absolute module name) of every import in ``source``."""
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:  # relative: resolve against the importing module's package
                base = module.split(".")[: -node.level]
                name = ".".join([*base, node.module] if node.module else base)
            else:
                name = node.module or ""
            found.append((node.lineno, name))
    return found


def violations(source: str, module: str, shown: str = "<source>") -> list[str]:
    """One line per import of ``source`` (the text of ``module``) that breaks the layering."""
    own = layer_of(module)
    problems = []
    for line, name in imported_modules(source, module):
        where = f"{shown}:{line}"
        if name.split(".")[0] in OLD_NAMES:
            problems.append(f"{where}: imports {name!r}; use 'rmipp.{name}'")
            continue
        if not name.startswith("rmipp.") or name.startswith(NEUTRAL):
            continue
        target = layer_of(name)
        if own is None and name.startswith("rmipp.sim") and target is not None:
            problems.append(f"{where}: {module} (outside the layers) imports {name}")
        elif own is not None and target is not None and target > own:
            problems.append(f"{where}: {module} (layer {own}) imports {name} (layer {target})")
    return problems


SOURCES = sorted(p for folder in FOLDERS for p in (ROOT / folder).rglob("*.py"))


def test_every_source_module_is_checked():
    names = {_module_name(p) for p in SOURCES}
    assert {"rmipp.resilience.robustness", "rmipp.planning.gp", "rmipp.sim.physics.world",
            "rmipp.sim.commands.cli"} <= names
    unlayered = sorted(n for n in names if layer_of(n) is None and n not in NEUTRAL)
    assert unlayered == ["rmipp", "rmipp.sim"], unlayered


def test_the_folders_are_pyprojects():
    assert {"resilience", "planning", "sim", "scenarios"} <= FOLDERS.keys()
    assert FOLDERS["sim"] == "rmipp.sim"


@pytest.mark.parametrize("path", SOURCES, ids=lambda p: str(p.relative_to(ROOT)))
def test_imports_run_one_way(path):
    shown = str(path.relative_to(ROOT))
    assert violations(path.read_text(), _module_name(path), shown) == []


def test_checker_catches_what_it_must():
    upward = "from rmipp.sim.mission.loop import run_mission\n"
    assert len(violations(upward, "rmipp.planning.paths")) == 1
    relative = "from ..mission import loop\n"
    assert imported_modules(relative, "rmipp.sim.physics.world") == [(1, "rmipp.sim.mission")]
    assert len(violations(relative, "rmipp.sim.physics.world")) == 1
    lazy = "def f():\n    import sim.world\n"
    assert violations(lazy, "rmipp.sim.physics.robot") == [
        "<source>:2: imports 'sim.world'; use 'rmipp.sim.world'"
    ]
    downward = "import numpy\nfrom rmipp.resilience.robustness import is_rs_robust\n"
    assert violations(downward, "rmipp.sim.commands.robustness") == []
