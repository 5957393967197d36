"""Wall time of whole missions and where it goes.

quickstart and paper_n7_f2, physics and kinematic, recording on and off. Every run prints the
mission's own per-stage timings (planning, physics, GP fits, consensus, ...) so the report says
where the time goes. The offline meeting plan is cached per process after the first run of a
world, so it is reported separately (``meetings`` in the first round) from the per-run cost.

Run: ``python -m pytest benchmarks/bench_mission.py --benchmark-enable -p no:cacheprovider -s``
"""

from __future__ import annotations

from pathlib import Path

import pytest

from rmipp.sim.mission.loop import run_mission
from rmipp.sim.mission.observer import NullObserver
from rmipp.sim.mission.recording import RerunRecorder
from rmipp.sim.mission.scenario import load_scenario, with_overrides

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"
CASES = [
    (name, backend, record)
    for name in ("quickstart", "paper_n7_f2")
    for backend in ("physics", "kinematic")
    for record in (False, True)
]


@pytest.mark.parametrize(("name", "backend", "record"), CASES)
def test_mission_wall_time(benchmark, tmp_path, name, backend, record):
    scenario = with_overrides(
        load_scenario(SCENARIOS / f"{name}.toml"), {"motion.backend": backend}
    )
    run_mission(scenario, observer=NullObserver())  # warm the offline caches (comm map, plan)
    timings: list[dict[str, float]] = []

    def once() -> None:
        observer = RerunRecorder(tmp_path / "run.rrd") if record else NullObserver()
        result = run_mission(scenario, observer=observer)
        observer.close()
        timings.append(result.timings)

    benchmark.pedantic(once, rounds=2, iterations=1)
    stages = {k: sum(t[k] for t in timings) / len(timings) for k in timings[0]}
    benchmark.extra_info.update({f"stage_{k}": round(v, 3) for k, v in stages.items()})
    print(
        f"\n{name} {backend} record={record}: "
        + ", ".join(f"{k} {v:.2f}s" for k, v in stages.items())
    )
