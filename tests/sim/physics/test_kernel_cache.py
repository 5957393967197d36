"""The kernel's on-disk cache cannot outlive an edit of any kernel module.

numba keys a cached function on its own source file only, and a caller's compiled code holds its
callees' code: a caller in one file keeps a callee's old code after an edit of the callee's file.
The toy package below shows it happen with plain ``cache=True`` (so the test could fail) and not
with :func:`rmipp.sim.physics.kernel.jit.package_jit`; the rest checks that every compiled
function of the physics layer is the kernel package's and cached in the directory keyed on all of
its modules.
"""

from __future__ import annotations

import importlib
import json
import os
import pkgutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
from numba.core.registry import CPUDispatcher

import rmipp.sim.physics
from rmipp.sim.fingerprint import source_fingerprint
from rmipp.sim.physics import kernel
from rmipp.sim.physics.kernel.jit import KERNEL_PACKAGE, cache_directory

CALLER = """
from toykernel.callee import value
from toykernel.jit import jit


@jit
def twice():
    return 2 * value()
"""
RUN = """
import json
from toykernel.caller import twice
print(json.dumps([twice(), twice.stats.cache_hits.most_common(1)[0][1] if twice.stats.cache_hits
                  else 0]))
"""


def _toy_package(root: Path, decorator: str) -> Path:
    package = root / "toykernel"
    package.mkdir()
    (package / "__init__.py").write_text("")
    (package / "jit.py").write_text(decorator)
    (package / "caller.py").write_text(CALLER)
    (package / "callee.py").write_text(_callee(1))
    return package


def _callee(result: int) -> str:
    return f"from toykernel.jit import jit\n\n\n@jit\ndef value():\n    return {result}\n"


def _run(root: Path, env: dict[str, str]) -> list[int]:
    out = subprocess.run(
        [sys.executable, "-c", RUN], cwd=root, env=env, capture_output=True, text=True,
        check=True, timeout=300,
    )
    return json.loads(out.stdout)


@pytest.mark.parametrize(
    ("decorator", "after_edit"),
    [
        # numba's own key: the caller's file did not change, its cached code is the old one
        ("from numba import njit\njit = njit(cache=True)\n", 2),
        ("from rmipp.sim.physics.kernel.jit import package_jit\njit = package_jit('toykernel')\n",
         4),
    ],
    ids=["plain_cache_is_stale", "package_jit_recompiles"],
)
def test_an_edit_of_a_callee_module_reaches_its_cached_caller(tmp_path, decorator, after_edit):
    package = _toy_package(tmp_path, decorator)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(tmp_path), *sys.path])}
    env.pop("NUMBA_CACHE_DIR", None)
    assert _run(tmp_path, env) == [2, 0]  # compiled
    assert _run(tmp_path, env) == [2, 1]  # from the cache: caching is on
    (package / "callee.py").write_text(_callee(2))
    assert _run(tmp_path, env)[0] == after_edit


def _physics_modules() -> list[str]:
    return [
        info.name
        for info in pkgutil.walk_packages(rmipp.sim.physics.__path__, "rmipp.sim.physics.")
    ]


def test_every_compiled_function_of_the_physics_layer_is_the_kernels() -> None:
    compiled = []
    for name in _physics_modules():
        module = importlib.import_module(name)
        for value in vars(module).values():
            if isinstance(value, CPUDispatcher) and value.py_func.__module__ == name:
                compiled.append((name, value))
    assert len(compiled) >= 30  # the kernel's functions were found
    directory = cache_directory(KERNEL_PACKAGE)
    assert directory is not None
    for name, dispatcher in compiled:
        assert name.startswith(KERNEL_PACKAGE + "."), name
        # numba's cache of this function lies in the directory keyed on the whole package
        assert Path(dispatcher._cache._cache_path).is_relative_to(directory), name


def test_the_cache_directory_is_keyed_on_every_kernel_module(tmp_path, monkeypatch) -> None:
    source = Path(kernel.__file__).parent
    modules = sorted(p.name for p in source.glob("*.py"))
    assert {"jit.py", "layout.py", "team.py", "orca.py"} <= set(modules)
    assert source_fingerprint((KERNEL_PACKAGE,))[:16] in cache_directory(KERNEL_PACKAGE).name
    # a copy of the package under another name: an edit of any one module changes the key
    copy = tmp_path / "kernelcopy"
    copy.mkdir()
    for name in modules:
        (copy / name).write_bytes((source / name).read_bytes())
    monkeypatch.syspath_prepend(str(tmp_path))
    keys = set()
    for name in modules:
        text = (copy / name).read_text()
        (copy / name).write_text(text + textwrap.dedent("\n# edited\n"))
        source_fingerprint.cache_clear()
        importlib.invalidate_caches()
        keys.add(source_fingerprint(("kernelcopy",)))
        (copy / name).write_text(text)
    source_fingerprint.cache_clear()
    keys.add(source_fingerprint(("kernelcopy",)))
    assert len(keys) == len(modules) + 1
