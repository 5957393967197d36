"""The quickstart recording as a reader sees it: rendered in the rerun web viewer in headless
Chromium (``scripts/render_recording.py``), the world view is not blank.

Skipped when Chromium is not installed (``apt-get install -y chromium``). About 1-2 minutes:
the viewer loads its WebAssembly bundle and the recording with software rendering.
"""

from __future__ import annotations

import importlib.util
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from rmipp.sim.mission.loop import run_mission
from rmipp.sim.mission.recording import RerunRecorder
from rmipp.sim.mission.scenario import load_scenario, with_overrides

ROOT = Path(__file__).resolve().parents[2]
SIZE = (1600, 1000)

pytestmark = [
    pytest.mark.browser,
    pytest.mark.slow,
    pytest.mark.skipif(shutil.which("chromium") is None, reason="chromium is not installed"),
]


def _script():
    spec = importlib.util.spec_from_file_location(
        "render_recording", ROOT / "scripts" / "render_recording.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _region_stats(img: np.ndarray, box: tuple[float, float, float, float]) -> tuple[float, int]:
    """Pixel standard deviation and number of distinct colours in a box given as fractions."""
    h, w = img.shape[:2]
    x0, y0, x1, y1 = box
    part = img[int(y0 * h):int(y1 * h), int(x0 * w):int(x1 * w), :3].reshape(-1, 3)
    return float(part.std()), len(np.unique(part, axis=0))


def test_quickstart_world_view_is_not_blank(tmp_path, monkeypatch):
    from PIL import Image

    monkeypatch.setenv("RMIPP_CACHE", str(tmp_path / "cache"))
    scenario = with_overrides(load_scenario(ROOT / "scenarios" / "quickstart.toml"),
                              {"motion.backend": "kinematic"})
    rrd = tmp_path / "quickstart.rrd"
    with RerunRecorder(rrd, name="quickstart") as recorder:
        run_mission(scenario, observer=recorder)
    png = tmp_path / "quickstart.png"
    # As a user runs it: a fresh process (in this one, after a mission, Chromium's page dies).
    res = subprocess.run([sys.executable, str(ROOT / "scripts" / "render_recording.py"), str(rrd),
                          "--out", str(png), "--wait", "60", "--size", f"{SIZE[0]}x{SIZE[1]}"],
                         capture_output=True, text=True, timeout=900, check=False)
    assert res.returncode == 0, res.stderr[-2000:]
    img = np.asarray(Image.open(png).convert("RGB"))
    assert img.shape[:2] == (SIZE[1], SIZE[0])
    # The world view: left three fifths of the window, below the top bar, above the log.
    std, colours = _region_stats(img, (0.02, 0.08, 0.58, 0.6))
    assert std > 20.0, f"world view looks blank (pixel std {std:.1f})"
    assert colours > 200, f"world view looks blank ({colours} colours)"
    # The maps panel on the right holds the colour-mapped fields.
    std, colours = _region_stats(img, (0.62, 0.1, 0.98, 0.35))
    assert colours > 100, f"maps look blank ({colours} colours)"


def test_render_refuses_bad_input(tmp_path):
    render = _script().render
    with pytest.raises(ValueError, match=r"not an existing \.rrd"):
        render(tmp_path / "missing.rrd", tmp_path / "x.png")
    (tmp_path / "r.rrd").write_bytes(b"")
    with pytest.raises(ValueError, match=r"must end in '\.png'"):
        render(tmp_path / "r.rrd", tmp_path / "x.jpg")
