"""Throughput of Monte Carlo experiments.

* Missions per second per core, physics and kinematic backends, on quickstart and paper_n4_f1
  (warm: the communication map and the offline meeting plan are cached after the first run).
* The estimated wall-clock time of ``rmipp reproduce`` at the paper's 1000 runs per
  configuration on this machine (kinematic backend, both rules, all five configurations, on the
  number of cores given by ``CORES``), from one warm R and NR mission per configuration.
  Target: under one hour on 2 cores.
* The speed-up of a Dask cluster from 1 to 2 workers on the same experiment.

Figures are printed and stored in each benchmark's ``extra_info``.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import pytest

from rmipp.sim.experiments.runner import run_experiment
from rmipp.sim.mission.loop import run_mission
from rmipp.sim.mission.scenario import load_scenario, with_overrides

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "scenarios"
PAPER = ["paper_n4_f1", "paper_n5_f1", "paper_n6_f1", "paper_n6_f2", "paper_n7_f2"]
PAPER_RUNS = 1000
CORES = 2
SEEDS = (101, 102)


def _scenario(name: str, backend: str):
    sc = load_scenario(SCENARIOS / f"{name}.toml")
    return with_overrides(sc, {"motion.backend": backend, "recording.maps_every_area": False})


def _mission_seconds(sc, seeds=SEEDS, rules=("wmsr", "linear")) -> tuple[float, dict]:
    """Mean CPU seconds per mission (after a warm-up run) and the summed stage timings."""
    run_mission(sc, seed=0, rule="wmsr")  # warm the comm-map and meeting-plan caches
    stages: dict[str, float] = {}
    cpu = []
    for seed in seeds:
        for rule in rules:
            c0 = time.process_time()
            result = run_mission(sc, seed=seed, rule=rule)
            cpu.append(time.process_time() - c0)
            for k, v in result.timings.items():
                stages[k] = stages.get(k, 0.0) + v
    return sum(cpu) / len(cpu), stages


@pytest.mark.parametrize("backend", ["kinematic", "physics"])
@pytest.mark.parametrize("name", ["quickstart", "paper_n4_f1"])
def test_missions_per_second_per_core(benchmark, name, backend):
    sc = _scenario(name, backend)
    run_mission(sc, seed=0, rule="wmsr")  # warm caches
    seeds = iter(range(1000, 2000))
    benchmark.pedantic(
        lambda: run_mission(sc, seed=next(seeds), rule="wmsr"), rounds=3, iterations=1
    )
    rate = 1.0 / benchmark.stats.stats.mean
    benchmark.extra_info["missions_per_second_per_core"] = rate
    print(f"\n{name} {backend}: {rate:.3f} missions/s per core")


def test_estimated_reproduce_time_at_paper_scale(benchmark):
    per_config: dict[str, float] = {}
    stages: dict[str, float] = {}

    def measure() -> None:
        for name in PAPER:
            seconds, st = _mission_seconds(_scenario(name, "kinematic"))
            per_config[name] = seconds
            for k, v in st.items():
                stages[k] = stages.get(k, 0.0) + v

    benchmark.pedantic(measure, rounds=1, iterations=1)
    total = sum(per_config.values()) * PAPER_RUNS * 2 / CORES
    benchmark.extra_info["seconds_per_mission"] = per_config
    benchmark.extra_info["estimated_hours"] = total / 3600.0
    share = {k: v / sum(stages.values()) for k, v in stages.items()}
    benchmark.extra_info["stage_share"] = share
    print("\nCPU seconds per kinematic mission:", {k: round(v, 2) for k, v in per_config.items()})
    print(
        f"estimated reproduce at {PAPER_RUNS} runs x 2 rules on {CORES} cores: "
        f"{total / 3600:.2f} h (target < 1 h)"
    )
    print("time by stage:", {k: f"{100 * v:.0f}%" for k, v in sorted(share.items())})


def test_dask_speedup_from_one_to_two_workers(benchmark, tmp_path):
    distributed = pytest.importorskip("distributed")
    sc = _scenario("paper_n4_f1", "kinematic")
    runs = 6
    wall: dict[int, float] = {}

    def measure() -> None:
        for workers in (1, 2):
            with distributed.LocalCluster(
                n_workers=workers, processes=True, threads_per_worker=1, dashboard_address=None
            ) as cluster:
                address = cluster.scheduler_address
                run_experiment(  # warm every worker (imports, caches)
                    sc,
                    runs=workers,
                    out=tmp_path / f"warm{workers}",
                    scheduler=address,
                    progress=False,
                    rules=("wmsr",),
                    seed_start=500,
                )
                t0 = time.perf_counter()
                run_experiment(
                    sc, runs=runs, out=tmp_path / f"w{workers}", scheduler=address, progress=False
                )
                wall[workers] = time.perf_counter() - t0

    benchmark.pedantic(measure, rounds=1, iterations=1)
    speedup = wall[1] / wall[2]
    benchmark.extra_info["wall_seconds"] = wall
    benchmark.extra_info["speedup_1_to_2"] = speedup
    print(
        f"\nDask, {2 * runs} missions: 1 worker {wall[1]:.1f} s, 2 workers {wall[2]:.1f} s, "
        f"speed-up {speedup:.2f}x (cores: {os.cpu_count()})"
    )


def test_first_area_fork_against_runs_from_the_start(benchmark):
    """CPU seconds of a seed's R and NR missions, the NR run resumed from the R run's first
    area (sim.mission.fork) against both from the start; alternated so that load hits both."""
    from rmipp.sim.mission import fork

    sc = _scenario("paper_n7_f2", "kinematic")
    run_mission(sc, seed=0, rule="wmsr")  # warm the offline caches
    seconds = {"fork": 0.0, "alone": 0.0}

    def measure() -> None:
        for seed in (201, 202, 203):
            for mode in ("alone", "fork"):
                fork.clear()
                c0 = time.process_time()
                for rule in ("wmsr", "linear"):
                    if mode == "alone":
                        fork.clear()
                    run_mission(sc, seed=seed, rule=rule)
                seconds[mode] += time.process_time() - c0
        fork.clear()

    benchmark.pedantic(measure, rounds=1, iterations=1)
    ratio = seconds["alone"] / seconds["fork"]
    benchmark.extra_info.update(seconds=seconds, ratio=ratio)
    print(f"\npaper_n7_f2, 3 seeds x (R, NR): from the start {seconds['alone']:.1f} s CPU, "
          f"with the fork {seconds['fork']:.1f} s: {ratio:.2f}x")
