"""Record a shipped scenario (kinematic backend) and screenshot every tab of its default layout.

Usage::

    .venv/bin/python scripts/render_docs.py quickstart --out docs/img/quickstart
    .venv/bin/python scripts/render_docs.py paper_n6_f2 --out docs/img/paper_n6_f2 --seed 3

writes ``<out>-<tab>.png`` for every tab of :data:`rmipp.sim.mission.recording.blueprint.TABS`
(``--tabs`` picks some; a 128-colour palette, small files for the docs) and keeps the
recording as ``<out>.rrd`` with ``--keep``. The viewer
loads the recording once (``render_recording.render_tabs``); each tab is a blueprint sent to
it. Needs Debian's ``chromium`` (``apt-get install -y chromium``).
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib.util
import logging
import shutil
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _renderer():
    spec = importlib.util.spec_from_file_location("render_recording",
                                                  ROOT / "scripts" / "render_recording.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def slug(tab: str) -> str:
    return tab.lower().replace(" ", "_").replace("-", "")


def shrink(path: Path, colours: int) -> None:
    """Rewrite the PNG at ``path`` with a palette of ``colours`` (a third of the size)."""
    from PIL import Image

    with Image.open(path) as image:
        small = image.convert("RGB").quantize(colors=colours, method=Image.Quantize.MEDIANCUT)
    small.save(path, optimize=True)


def main(argv: list[str] | None = None) -> int:
    from rmipp import scenarios as shipped
    from rmipp.sim.mission.loop import run_mission
    from rmipp.sim.mission.recording import RerunRecorder
    from rmipp.sim.mission.recording.blueprint import TABS, default_blueprint
    from rmipp.sim.mission.scenario import load_scenario, with_overrides

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("scenario", help="a shipped scenario's name or a TOML file")
    parser.add_argument("--out", type=Path, required=True, help="path stem of the PNGs")
    parser.add_argument("--seed", type=int, default=None)
    parser.add_argument("--tabs", default=",".join(TABS), help="comma-separated tab names")
    parser.add_argument("--wait", type=float, default=50.0)
    parser.add_argument("--keep", action="store_true", help="keep the recording as <out>.rrd")
    parser.add_argument("--colours", type=int, default=128,
                        help="palette size of the written PNGs (0: keep full colour)")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    tabs = [t.strip() for t in args.tabs.split(",") if t.strip()]
    unknown = [t for t in tabs if t not in TABS]
    if unknown:
        print(f"error: unknown tabs {unknown}; expected some of {', '.join(TABS)}",
              file=sys.stderr)
        return 2
    scenario = with_overrides(load_scenario(shipped.resolve(Path(args.scenario))),
                              {"motion.backend": "kinematic"})
    with tempfile.TemporaryDirectory(prefix="render-docs-") as tmp:
        rrd = Path(tmp) / f"{scenario.name}.rrd"
        recorder = RerunRecorder(rrd, name=scenario.name)
        with recorder:
            run_mission(scenario, seed=args.seed, observer=recorder)
        layout = recorder.layout()
        shots = {args.out.with_name(f"{args.out.name}-{slug(t)}.png"):
                 default_blueprint(dataclasses.replace(layout, active_tab=t)) for t in tabs}
        args.out.parent.mkdir(parents=True, exist_ok=True)
        _renderer().render_tabs(rrd, shots, wait=args.wait)
        if args.colours:
            for path in shots:
                shrink(path, args.colours)
        if args.keep:
            shutil.copy(rrd, args.out.with_suffix(".rrd"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
