"""Measure the three stages the work model predicts on every shipped scenario, as data.

Run: ``python benchmarks/measure_work.py [NAME ...] [--out FILE]``. Each scenario runs one
kinematic mission (no recording, no cache: ``survey.cache = false``) in a fresh process, with one
BLAS thread as ``rmipp`` runs, and the mission's own stage timers give the communication map
(``comm_map``), the offline meeting plan (``meetings``) and the online planning with its
information gains (``planning``), in wall and in CPU seconds. The CPU seconds are what the model
is held to: on a shared machine the wall time grows with the load, the CPU time much less.

The file (default ``benchmarks/data/work_stages.json``; a new run replaces the entries it
measures and keeps the others) records for every run the date, the commit and the machine's
load average before and after; ``tests/sim/mission/test_scenario_workload.py`` holds the model
of :mod:`rmipp.sim.mission.scenario.workload` to a factor of 3 of it. ``--big-maps`` adds the
communication map alone of big open worlds (``"comm_map_alone"``), where the on-demand map's
cost is superlinear.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_OUT = ROOT / "benchmarks" / "data" / "work_stages.json"
STAGES = {"comm_map": "comm_map", "meetings": "meeting_plan", "planning": "information"}

_CHILD = r"""
import json, sys, time
from contextlib import contextmanager
from rmipp.sim.threads import set_single_thread_environment
set_single_thread_environment()
from rmipp import scenarios as shipped
from rmipp.sim.mission import metrics
from rmipp.sim.mission.loop import run_mission
from rmipp.sim.mission.observer import NullObserver
from rmipp.sim.mission.scenario import load_scenario, with_overrides

cpu = {}
wall_call = metrics.Timer.__call__

@contextmanager
def timed(self, stage):
    start = time.process_time()
    try:
        with wall_call(self, stage):
            yield
    finally:
        cpu[stage] = cpu.get(stage, 0.0) + time.process_time() - start

metrics.Timer.__call__ = timed
overrides = {"survey.cache": False, "motion.backend": "kinematic", "recording.enabled": False}
sc = with_overrides(load_scenario(shipped.path(sys.argv[1])), {**overrides,
                                                               **json.loads(sys.argv[2])})
if sys.argv[3] == "comm_map":  # the communication map alone, as the mission builds it
    from rmipp.sim.mission import setup
    from rmipp.sim.physics.world import World

    grid = sc.grid()
    with World([o.to_box() for o in sc.world.obstacles], size=tuple(sc.world.size)) as world:
        timer = metrics.Timer()
        with timer("comm_map"):
            setup.comm_map(sc, grid, world, setup.radio_model(sc))
    print(json.dumps({"wall": timer.seconds, "cpu": cpu}))
else:
    result = run_mission(sc, observer=NullObserver())
    print(json.dumps({"wall": result.timings, "cpu": cpu}))
"""


def measure(
    name: str, overrides: dict | None = None, what: str = "mission"
) -> dict[str, dict[str, float]]:
    """Wall and CPU seconds of the three stages of one mission of ``name`` (with
    ``overrides``), or of its communication map alone (``what = "comm_map"``)."""
    out = subprocess.run([sys.executable, "-c", _CHILD, name, json.dumps(overrides or {}), what],
                         capture_output=True, text=True, check=True)
    times = json.loads(out.stdout.strip().splitlines()[-1])
    return {model: {"wall": times["wall"][stage], "cpu": times["cpu"][stage]}
            for stage, model in STAGES.items() if stage in times["wall"]}


def _commit() -> str:
    head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, text=True,
                          capture_output=True).stdout.strip()
    dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=ROOT,
                           text=True, capture_output=True).stdout.strip()
    return head + ("+changes" if dirty else "")


def main() -> None:
    from rmipp import scenarios as shipped

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("names", nargs="*", help="shipped scenarios (default: all; 'none': no "
                        "mission, only --big-maps)")
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT)
    parser.add_argument("--big-maps", type=int, nargs="*", default=[], metavar="SIDE",
                        help="also the communication map alone of a SIDE x SIDE m quickstart "
                        "with 1 m cells (an on-demand map of SIDE^2 cells)")
    args = parser.parse_args()
    names = [] if args.names == ["none"] else args.names or shipped.names()
    data = json.loads(args.out.read_text()) if args.out.exists() else {
        "note": "CPU and wall seconds of one kinematic mission per scenario (no cache, one BLAS "
                "thread); 'run' indexes 'runs', where they were measured",
        "runs": [], "stages": {}, "comm_map_alone": {}}
    run = len(data["runs"])
    load = os.getloadavg()
    for name in names:
        data["stages"][name] = {**measure(name), "run": run}
        print(name, json.dumps(data["stages"][name]), flush=True)
    for side in args.big_maps:
        entry = {**measure("quickstart", {"world.size": [side, side]}, "comm_map"), "run": run}
        data["comm_map_alone"][str(side * side)] = entry
        print(f"comm map {side * side} cells", json.dumps(entry), flush=True)
    data["runs"].append({
        "date": datetime.date.today().isoformat(),
        "commit": _commit(),
        "machine": f"{platform.machine()}, {os.cpu_count()} cores, shared",
        "load_average_before": [round(x, 2) for x in load],
        "load_average_after": [round(x, 2) for x in os.getloadavg()],
    })
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(data, indent=1) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
