"""Measure the parts of a mission that the work model predicts, and print model against measured.

Run: ``python benchmarks/calibrate_work.py [--large]``. One BLAS thread, as ``rmipp`` runs.
Parts: the communication map over open square grids, the information gains (one call and its
kernel), one robustness check per team size, and the offline meeting plan of shipped scenarios.
The constants of :mod:`rmipp.sim.mission.scenario.workload` are fitted to the stages of every
shipped scenario that ``benchmarks/measure_work.py`` measures; this script checks single parts.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from rmipp.sim.threads import set_single_thread_environment

set_single_thread_environment()

import numpy as np  # noqa: E402

from rmipp import scenarios as shipped  # noqa: E402
from rmipp.sim.mission.scenario import load_scenario, with_overrides  # noqa: E402
from rmipp.sim.mission.scenario import workload as wl  # noqa: E402


def _clock(call) -> float:
    started = time.perf_counter()
    call()
    return time.perf_counter() - started


def comm_map(side: int, pilot: int = 40) -> tuple[float, float]:
    from rmipp.sim.physics.comms import CommunicationMap, RadioModel, clear_memory_cache
    from rmipp.sim.physics.world import World

    xs = np.arange(side) + 0.5
    centres = np.array([(x, y) for y in xs for x in xs])
    clear_memory_cache()
    with World([], size=(float(side), float(side))) as world:
        seconds = _clock(lambda: CommunicationMap.build(
            centres, RadioModel(), world.count_obstacles, pilot_samples=pilot, pings=8, seed=0))
    return seconds, wl.comm_map_seconds(side * side, pilot)


def information(side: int) -> tuple[float, float]:
    from rmipp.planning.gp import se_kernel_from_sqdist, squared_distances
    from rmipp.planning.information import information_gains

    xs = np.arange(side) + 0.5
    centres = np.array([(x, y) for y in xs for x in xs])
    n = len(centres)
    d2 = squared_distances(centres)

    def one() -> None:
        k = se_kernel_from_sqdist(d2, 1.0, 2.0)
        k[np.diag_indices_from(k)] += 0.01
        information_gains(k, candidates=np.arange(n // 3), sensed=np.arange(0, n, 37))

    return _clock(one), wl.information_seconds(n, 1, 1)


def check(n: int, graphs: int) -> tuple[float, float]:
    from rmipp.resilience.robustness import is_rs_robust

    rng = np.random.default_rng(0)
    p = rng.uniform(0.5, 1.0, (n, n))
    stack = rng.random((graphs, n, n)) < p
    return _clock(lambda: is_rs_robust(stack, 2, 2)) / graphs, wl.check_cost(n)


def meeting_plan(name: str) -> tuple[float, float]:
    from rmipp.sim.mission import setup
    from rmipp.sim.physics.world import World

    sc = with_overrides(load_scenario(shipped.resolve(Path(name))), {"survey.cache": False})
    grid = sc.grid()
    with World([o.to_box() for o in sc.world.obstacles], size=tuple(sc.world.size)) as world:
        comm, _ = setup.comm_map(sc, grid, world, setup.radio_model(sc))
        seconds = _clock(lambda: setup.meeting_plan(sc, grid, comm, sc.team.n, sc.consensus.F))
    return seconds, wl.estimate_work(sc).meeting_plan


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--large", action="store_true", help="also 4,900 cells and paper_n4_f1")
    args = parser.parse_args()
    sides = (25, 50, 70) if args.large else (25, 50)
    rows = [(f"comm map {s * s} cells", *comm_map(s)) for s in sides]
    rows += [(f"information gains {s * s} cells", *information(s)) for s in sides]
    rows += [(f"robustness check n = {n}", *check(n, g))
             for n, g in ((4, 20000), (6, 20000), (8, 2000), (10, 500), (14, 20))]
    plans = ("quickstart", "paper_n4_f1") if args.large else ("quickstart",)
    rows += [(f"meeting plan {name}", *meeting_plan(name)) for name in plans]
    print(f"{'part':<34}{'measured s':>14}{'model s':>14}{'model/meas':>12}")
    for label, measured, model in rows:
        print(f"{label:<34}{measured:>14.4g}{model:>14.4g}{model / measured:>12.2f}")


if __name__ == "__main__":
    main()
