"""The driving stage and a whole kinematic mission, this tree against a baseline commit, in one run.

Usage: ``OPENBLAS_NUM_THREADS=1 python benchmarks/bench_driver.py [--baseline REF] [--rounds 3]``

The baseline (default ``0293f36``, the last commit before the compiled kernel) is extracted with
``git archive`` into a temporary folder whose ``rmipp`` package maps the repository's folders as
pyproject.toml does, and every measurement runs in a fresh subprocess, baseline and this tree
alternating, so both see the same load. Reported: CPU seconds (best of the rounds) of

- ``drive``: one mission-like area, 7 kinematic robots along 30-cell paths of a 1 m grid with the
  mission's noise, fixes and pursuit parameters (:func:`_area_team`), driven once to warm up
  (the kernel's compile or cache load) and then timed;
- ``mission``: paper_n7_f2 kinematic, seed 1 then seed 2 timed after a warm-up mission of seed 1
  (offline products cached in the process).

and the ratio baseline / this tree.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FOLDERS = {"resilience": "resilience", "planning": "planning", "sim": "sim",
           "scenarios": "scenarios"}

CHILD = r'''
import json, os, sys, time
if os.environ.get("RMIPP_BASELINE"):  # the baseline's tree, not this one's editable install
    sys.meta_path[:] = [f for f in sys.meta_path
                        if not type(f).__module__.startswith("__editable__")]
    sys.path.insert(0, os.environ["RMIPP_BASELINE"])
import numpy as np
from rmipp.sim.physics.control import PursuitParams, drive
from rmipp.sim.physics.localization import PoseEstimator
from rmipp.sim.physics.robot import OdometryNoise, make_robot
from rmipp.sim.physics.world import World

MOVES = ((1, 0), (0, 1), (-1, 0), (0, -1), (1, 1), (1, -1), (-1, 1), (-1, -1))

def area(seed):
    rng = np.random.default_rng(seed)
    streams = np.random.SeedSequence(seed).spawn(14)
    world = World((), size=(25.0, 25.0), time_step=1.0 / 240.0)
    robots, ests, paths = [], [], []
    for i in range(7):
        path = [np.array([0.5, 2.5 + 3.0 * i])]
        while len(path) < 30:
            step = np.array(MOVES[rng.integers(0, 8)], dtype=float)
            if np.all((path[-1] + step > 0) & (path[-1] + step < 25)):
                path.append(path[-1] + step)
        pose = (path[0][0], path[0][1], 0.0)
        robots.append(make_robot("kinematic", world, pose,
                                 odometry_noise=OdometryNoise(0.02, 0.005, 0.02, 0.005),
                                 rng=np.random.default_rng(streams[2 * i])))
        ests.append(PoseEstimator(pose, 1e-4,
                                  odometry_noise=OdometryNoise(0.0201, 0.0051, 0.0201, 0.0051,
                                                               wheel_slip=0.01),
                                  fix_rate=1.0, fix_std=0.2,
                                  rng=np.random.default_rng(streams[2 * i + 1])))
        paths.append(np.array(path))
    return world, robots, ests, paths

def drive_area(seed):
    world, robots, ests, paths = area(seed)
    c0 = time.process_time()
    drive(world, robots, ests, paths, params=PursuitParams(lookahead=0.6, arrival_tolerance=0.25),
          on_waypoint=lambda *a: None, on_tick=lambda *a: None, tick_every=0.2)
    c = time.process_time() - c0
    world.close()
    return c

def missions():
    from rmipp.sim.mission.loop import run_mission
    from rmipp.sim.mission.scenario import load_scenario, with_overrides
    from rmipp.scenarios import path as scenario_path
    sc = load_scenario(scenario_path("paper_n7_f2"))
    sc = with_overrides(sc, {"motion.backend": "kinematic"})
    run_mission(sc, seed=1)
    out = []
    for seed in (1, 2):
        c0 = time.process_time()
        r = run_mission(sc, seed=seed)
        out.append((time.process_time() - c0, r.timings.get("driving", float("nan"))))
    return out

what = sys.argv[1]
import rmipp.sim.physics.control as _control
print(_control.__file__, file=sys.stderr)
if what == "drive":
    drive_area(5)
    print(json.dumps({"drive": min(drive_area(5) for _ in range(3))}))
else:
    print(json.dumps({"mission": missions()}))
'''


def _baseline_tree(ref: str, where: Path) -> Path:
    """``git archive ref`` into ``where/src`` and an importable ``where/pkg/rmipp``."""
    src = where / "src"
    src.mkdir()
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", ref], check=True,
                             capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", str(src)], input=archive, check=True)
    pkg = where / "pkg" / "rmipp"
    pkg.mkdir(parents=True)
    (pkg / "__init__.py").symlink_to(src / "rmipp" / "__init__.py")
    for name, folder in FOLDERS.items():
        (pkg / name).symlink_to(src / folder)
    return where / "pkg"


def _child(what: str, pythonpath: Path | None) -> dict:
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", RMIPP_CACHE=tempfile.mkdtemp())
    if pythonpath is not None:
        env["RMIPP_BASELINE"] = str(pythonpath)
    out = subprocess.run([sys.executable, "-c", CHILD, what], env=env, check=True,
                         capture_output=True, text=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline", default="0293f36")
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        base = _baseline_tree(args.baseline, Path(tmp))
        res: dict[str, dict[str, list]] = {"baseline": {}, "this tree": {}}
        for _ in range(args.rounds):
            for label, path in (("baseline", base), ("this tree", None)):
                for what in ("drive", "mission"):
                    for k, v in _child(what, path).items():
                        res[label].setdefault(k, []).append(v)
    best = {label: {"drive": min(r["drive"]),
                    "mission": min(sum(c for c, _ in m) / len(m) for m in r["mission"]),
                    "mission_driving": min(sum(d for _, d in m) / len(m) for m in r["mission"])}
            for label, r in res.items()}
    b, t = best["baseline"], best["this tree"]
    print(json.dumps(best, indent=1))
    print(f"drive one area (7 robots): {b['drive']:.3f} s -> {t['drive']:.3f} s CPU, "
          f"{b['drive'] / t['drive']:.1f}x")
    bd, td = b["mission_driving"], t["mission_driving"]
    print(f"paper_n7_f2 kinematic mission: {b['mission']:.3f} s -> {t['mission']:.3f} s CPU, "
          f"{b['mission'] / t['mission']:.2f}x (its driving stage {bd:.3f} s -> {td:.3f} s "
          f"wall, {bd / td:.1f}x)")


if __name__ == "__main__":
    main()
