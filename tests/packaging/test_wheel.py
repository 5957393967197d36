"""The installed wheel works outside the repository.

Builds the wheel, installs it into a fresh virtual environment and runs the README's commands by
scenario name from an empty directory, where nothing of the checkout can be imported. Marked
``wheel`` (it installs the dependencies and runs the five paper configurations once); ``.ci/run``
runs it as its own step: ``python -m pytest -q -m wheel tests/packaging``.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import venv
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

pytestmark = pytest.mark.wheel


def _run(cmd: list[str], cwd: Path, env: dict[str, str], timeout: float) -> str:
    res = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True,
                         timeout=timeout, check=False)
    tail = f"{res.stdout[-3000:]}\n{res.stderr[-3000:]}"
    assert res.returncode == 0, f"{cmd} -> {res.returncode}\n{tail}"
    return res.stdout


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """(bin directory, environment) of a fresh venv holding only the built wheel and its deps."""
    base = tmp_path_factory.mktemp("wheel")
    dist = base / "dist"
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    _run([sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps", "-w", str(dist),
          str(ROOT)], cwd=base, env=env, timeout=600)
    (wheel,) = dist.glob("rmipp-*.whl")
    target = base / "venv"
    venv.EnvBuilder(with_pip=True).create(target)
    bindir = target / "bin"
    _run([str(bindir / "python"), "-m", "pip", "install", "--quiet", str(wheel)], cwd=base,
         env=env, timeout=900)
    env = {**env, "RMIPP_CACHE": str(base / "cache"), "CI": "1", "MPLBACKEND": "Agg",
           "HOME": str(base / "home")}
    return wheel, bindir, env


def test_wheel_installs_one_namespace(installed):
    wheel, _, _ = installed
    tops = {name.split("/")[0] for name in zipfile.ZipFile(wheel).namelist()}
    assert {t for t in tops if not t.endswith((".dist-info", ".data"))} == {"rmipp"}
    names = set(zipfile.ZipFile(wheel).namelist())
    assert "rmipp/scenarios/quickstart.toml" in names
    assert "rmipp/sim/physics/assets/diff_drive.urdf" in names
    assert "rmipp/sim/experiments/data/paper_values.json" in names


def test_commands_by_name_from_an_empty_directory(installed, tmp_path):
    _, bindir, env = installed
    rmipp = str(bindir / "rmipp")
    listing = _run([rmipp, "scenarios"], cwd=tmp_path, env=env, timeout=60)
    assert {"quickstart", "paper_n4_f1", "walls"} <= {line.split()[0] for line in
                                                      listing.splitlines()}
    shown = _run([rmipp, "scenarios", "show", "quickstart"], cwd=tmp_path, env=env, timeout=60)
    assert 'name = "quickstart"' in shown
    _run([rmipp, "validate", "quickstart", "paper_n7_f2"], cwd=tmp_path, env=env, timeout=120)
    _run([rmipp, "run", "quickstart", "--backend", "kinematic", "--json", "q.json"],
         cwd=tmp_path, env=env, timeout=600)
    assert (tmp_path / "runs" / "quickstart-1.rrd").stat().st_size > 0
    assert json.loads((tmp_path / "q.json").read_text())["scenario"] == "quickstart"
    _run([rmipp, "reproduce", "--runs", "1", "--no-figures", "--workers", "2", "--out", "rep"],
         cwd=tmp_path, env=env, timeout=1800)
    assert "paper_n7_f2" in (tmp_path / "rep" / "tables.md").read_text()
