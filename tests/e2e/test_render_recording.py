"""The quickstart recording as a reader sees it: rendered in the rerun web viewer in headless
Chromium (``scripts/render_recording.py``), the world view and every tab checked show what they
should (not blank; the maps coloured; W-MSR's trimmed values as red crosses; the links as
green arrows; the final errors as bars in the robots' colours).

Skipped when Chromium is not installed (``apt-get install -y chromium``). A few minutes: the
viewer loads its WebAssembly bundle and the recording with software rendering, once; each tab
is a blueprint sent to it.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from rmipp.sim.mission.loop import run_mission
from rmipp.sim.mission.recording import RerunRecorder
from rmipp.sim.mission.recording.blueprint import default_blueprint
from rmipp.sim.mission.recording.style import PALETTE, RED
from rmipp.sim.mission.scenario import load_scenario, with_overrides

ROOT = Path(__file__).resolve().parents[2]
SIZE = (1600, 1000)
RIGHT = (0.52, 0.1, 0.98, 0.95)  # the tabs: right half, below the tab bar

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


def _region(img: np.ndarray, box: tuple[float, float, float, float]) -> np.ndarray:
    h, w = img.shape[:2]
    x0, y0, x1, y1 = box
    return img[int(y0 * h):int(y1 * h), int(x0 * w):int(x1 * w), :3].reshape(-1, 3)


def _stats(img: np.ndarray, box: tuple[float, float, float, float]) -> tuple[float, int]:
    """Pixel standard deviation and number of distinct colours in a box given as fractions."""
    part = _region(img, box)
    return float(part.std()), len(np.unique(part, axis=0))


def _near(img: np.ndarray, box: tuple[float, float, float, float], colour,
          tol: int = 30) -> int:
    """Pixels of the box within ``tol`` of ``colour`` in every channel."""
    part = _region(img, box).astype(int)
    return int((np.abs(part - np.asarray(colour, dtype=int)) <= tol).all(axis=1).sum())


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("render")
    mp = pytest.MonkeyPatch()
    mp.setenv("RMIPP_CACHE", str(tmp / "cache"))
    try:
        scenario = with_overrides(load_scenario(ROOT / "scenarios" / "quickstart.toml"),
                                  {"motion.backend": "kinematic"})
        rrd = tmp / "quickstart.rrd"
        recorder = RerunRecorder(rrd, name="quickstart")
        with recorder:
            run_mission(scenario, observer=recorder)
    finally:
        mp.undo()
    return rrd, recorder.layout(), tmp


def test_quickstart_world_view_is_not_blank(recording):
    from PIL import Image

    rrd, _, tmp = recording
    png = tmp / "quickstart.png"
    # As a user runs it: a fresh process.
    res = subprocess.run([sys.executable, str(ROOT / "scripts" / "render_recording.py"), str(rrd),
                          "--out", str(png), "--wait", "60", "--size", f"{SIZE[0]}x{SIZE[1]}"],
                         capture_output=True, text=True, timeout=900, check=False)
    assert res.returncode == 0, res.stderr[-2000:]
    img = np.asarray(Image.open(png).convert("RGB"))
    assert img.shape[:2] == (SIZE[1], SIZE[0])
    # The world view: left half of the window, below the top bar, above the log.
    std, colours = _stats(img, (0.02, 0.08, 0.48, 0.6))
    assert std > 20.0, f"world view looks blank (pixel std {std:.1f})"
    assert colours > 200, f"world view looks blank ({colours} colours)"
    std, _ = _stats(img, RIGHT)  # the Summary: text on the panel
    assert std > 10.0, f"the Summary looks blank (pixel std {std:.1f})"


def test_every_tab_shows_what_it_should(recording):
    from PIL import Image

    rrd, layout, tmp = recording
    tabs = ("Maps", "W-MSR", "Communication", "Final errors", "Consensus")
    shots = {tmp / f"tab-{k}.png": default_blueprint(dataclasses.replace(layout, active_tab=t))
             for k, t in enumerate(tabs)}
    _script().render_tabs(rrd, shots, wait=60.0, size=SIZE)
    img = {t: np.asarray(Image.open(p).convert("RGB")) for t, p in zip(tabs, shots, strict=True)}
    _, colours = _stats(img["Maps"], RIGHT)
    assert colours > 100, f"maps look blank ({colours} colours)"
    assert _near(img["W-MSR"], RIGHT, RED) > 50, "no trimmed value is marked"
    assert _near(img["Communication"], RIGHT, (0, 104, 55), tol=40) > 500, "no link drawn"
    for j in range(4):  # a bar in every robot's colour
        assert _near(img["Final errors"], RIGHT, PALETTE[j], tol=25) > 100, f"no bar of {j}"
    for j in range(4):  # a step series in every robot's colour
        assert _near(img["Consensus"], RIGHT, PALETTE[j], tol=25) > 20, f"no series of {j}"


def test_render_refuses_bad_input(tmp_path):
    script = _script()
    with pytest.raises(ValueError, match=r"not an existing \.rrd"):
        script.render(tmp_path / "missing.rrd", tmp_path / "x.png")
    (tmp_path / "r.rrd").write_bytes(b"")
    with pytest.raises(ValueError, match=r"must end in '\.png'"):
        script.render(tmp_path / "r.rrd", tmp_path / "x.jpg")
    with pytest.raises(ValueError, match=r"'\.png' paths"):
        script.render_tabs(tmp_path / "r.rrd", {tmp_path / "x.jpg": None})
