"""Why robots got stuck: ``python scripts/stuck_robots.py DIR [DIR ...] [--out CSV]``.

DIR is an experiment directory (``manifest.json`` and ``results.jsonl`` or the compressed
``results.jsonl.gz``) or a directory of them (``rmipp reproduce`` output). Every run whose record
has a stuck robot is replayed (same scenario, seed, rule and backend) with an observer that keeps
the plans, the poses and the readings; for each robot that did not arrive in an area it reports
the next waypoint it did not pass, the estimate's and the true distance to it over the last
``stuck_time`` seconds before the robot gave up, and how far the robot truly moved in them:

- ``livelock``: the estimate came within ``LIVELOCK_REACH`` of the waypoint: the robot hovers
  (creeps, turns in place) at a sharp waypoint, whose tolerance ``waypoint_tolerance`` is below
  the localisation error, while the position fixes move its estimate; what
  ``PursuitParams.stuck_reach`` now prevents (docs/reproduction/physics/README.md);
- ``pinned``: the robot moved less than ``PINNED_MOTION`` and is farther than ``LIVELOCK_REACH``
  from the waypoint: it is held (under physics, against an obstacle);
- ``other``: neither.

A replay reproduces its record's stuck robots on the machine that wrote it; elsewhere the last
bits of the GP fits may differ (README, Determinism), and a replay whose stuck robots differ from
the record's is reported as such.
"""

from __future__ import annotations

import argparse
import itertools
import json
import logging
import re
from pathlib import Path
from typing import Any

import numpy as np

from rmipp.sim.experiments.runner import MANIFEST, read_results
from rmipp.sim.experiments.tables import write_csv
from rmipp.sim.mission.loop import run_mission
from rmipp.sim.mission.observer import NullObserver
from rmipp.sim.mission.scenario import parse_scenario, with_overrides
from rmipp.sim.physics.pursuit import PursuitParams

log = logging.getLogger("stuck_robots")
LIVELOCK_REACH = 0.2
PINNED_MOTION = 0.15
_EVENT = re.compile(
    r"^(?P<name>\S+) (?P<status>stuck|timeout) in area (?P<area>\d+) after (?P<time>[\d.]+) s"
)
COLUMNS = ["experiment", "seed", "rule", "backend", "area", "robot", "status", "waypoint",
           "waypoints", "est_distance_min", "est_distance_final", "true_distance_min",
           "true_motion", "kind"]


class _Replay(NullObserver):
    """Keeps what the classification needs: plans, poses, readings per area, drive events."""

    def __init__(self) -> None:
        self.names: list[str] = []
        self.paths: dict[tuple[int, int], np.ndarray] = {}
        self.readings: dict[tuple[int, int], int] = {}
        self.poses: list[tuple[float, np.ndarray, np.ndarray]] = []
        self.events: list[tuple[float, str, str, int]] = []
        self._area = -1
        self._drive_start = 0.0

    def on_setup(self, **kw: Any) -> None:
        self.names = list(kw["robot_names"])

    def on_plan(self, *, t: float, area: int, robot: int, path: np.ndarray, q: np.ndarray,
                gain: float) -> None:
        if area != self._area:
            self._area, self._drive_start = area, t
        self.paths[(area, robot)] = np.asarray(path, dtype=float)

    def on_poses(self, *, t: float, true_poses: np.ndarray, est_poses: np.ndarray) -> None:
        self.poses.append((t, np.array(true_poses, dtype=float), np.array(est_poses, dtype=float)))

    def on_measurements(self, *, t: float, robot: int, positions: np.ndarray, **kw: Any) -> None:
        key = (self._area, robot)
        self.readings[key] = self.readings.get(key, 0) + len(positions)

    def on_event(self, *, t: float, text: str, level: str = "INFO") -> None:
        m = _EVENT.match(text)
        if m:
            # the time the robot gave up: the area's drive start plus its own driving time
            self.events.append((self._drive_start + float(m["time"]), m["name"], m["status"],
                                int(m["area"])))


def classify(est_min: float, true_motion: float) -> str:
    """``livelock``, ``pinned`` or ``other`` (module docstring)."""
    if est_min <= LIVELOCK_REACH:
        return "livelock"
    if true_motion < PINNED_MOTION:
        return "pinned"
    return "other"


def replay(scenario: dict[str, Any], seed: int, rule: str, backend: str) -> list[dict[str, Any]]:
    """Replay one run; one row per robot that did not arrive in an area."""
    sc = parse_scenario(scenario, source=f"<experiment {scenario.get('name', '?')}>")
    sc = with_overrides(sc, {"motion.backend": backend, "recording.maps_every_area": False})
    obs = _Replay()
    run_mission(sc, seed=seed, rule=rule, observer=obs)
    window = PursuitParams().stuck_time
    rows = []
    for t_end, name, status, area in obs.events:
        k = obs.names.index(name)
        path = obs.paths[(area, k)]
        nxt = min(obs.readings.get((area, k), 0), len(path) - 1)
        wp = path[nxt]
        last = [(tp[k, :2], ep[k, :2]) for t, tp, ep in obs.poses if t_end - window <= t <= t_end]
        est = [float(np.hypot(*(e - wp))) for _, e in last]
        true = [float(np.hypot(*(p - wp))) for p, _ in last]
        motion = float(sum(np.hypot(*(b[0] - a[0])) for a, b in itertools.pairwise(last)))
        rows.append({
            "seed": seed, "rule": rule, "backend": backend, "area": area, "robot": name,
            "status": status, "waypoint": nxt, "waypoints": len(path),
            "est_distance_min": round(min(est), 3), "est_distance_final": round(est[-1], 3),
            "true_distance_min": round(min(true), 3), "true_motion": round(motion, 3),
            "kind": classify(min(est), motion),
        })
    return rows


def _scenario_of(manifest: Path) -> Any:
    """The manifest's scenario, with the infinities that ``runner.jsonable`` wrote as text."""
    def back(obj: Any) -> Any:
        if obj in ("inf", "-inf"):
            return float(obj)
        if isinstance(obj, dict):
            return {k: back(v) for k, v in obj.items()}
        if isinstance(obj, list):
            return [back(v) for v in obj]
        return obj
    return back(json.loads(manifest.read_text())["scenario"])


def experiments(root: Path) -> list[Path]:
    """``root`` if it is an experiment directory, else its experiment sub-directories."""
    if (root / MANIFEST).exists():
        return [root]
    return sorted(p for p in root.iterdir() if (p / MANIFEST).exists())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("dirs", nargs="+", type=Path)
    parser.add_argument("--out", type=Path, help="write the rows as CSV here")
    args = parser.parse_args()
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    rows: list[dict[str, Any]] = []
    for root in args.dirs:
        for exp in experiments(root):
            scenario = _scenario_of(exp / MANIFEST)
            plain, packed = exp / "results.jsonl", exp / "results.jsonl.gz"
            for line in read_results(plain if plain.exists() else packed):
                rec = line.get("record")
                if line["status"] != "ok" or not any(r["stuck"] for r in rec["robots"]):
                    continue
                got = replay(scenario, line["seed"], line["rule"], rec["backend"])
                want = sorted(r["name"] for r in rec["robots"] if r["stuck"])
                if sorted({r["robot"] for r in got}) != want:
                    log.warning("%s seed %d %s: the replay's stuck robots %s, the record's %s",
                                exp.name, line["seed"], line["rule"],
                                sorted({r["robot"] for r in got}), want)
                for r in got:
                    rows.append({"experiment": exp.name, **r})
                    print(" ".join(f"{rows[-1][c]}" for c in COLUMNS), flush=True)
    kinds = {k: sum(r["kind"] == k for r in rows) for k in ("livelock", "pinned", "other")}
    print(f"{len(rows)} robot-areas: " + ", ".join(f"{v} {k}" for k, v in kinds.items()))
    if args.out:
        write_csv(args.out, rows)


if __name__ == "__main__":
    main()
