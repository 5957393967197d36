"""Agreement of the adaptive meeting search with the exhaustive one over many worlds.

For each of ``--worlds`` worlds (scenario seeds 0, 1, ...: a new pilot survey of the radio, so new
communication GPs, and new placements) the meeting plan of the scenario is computed with
``search="exhaustive"`` and ``search="adaptive"``; the script reports the fraction of worlds
whose sb* agree in every area, and the CPU time of each search. The expected rounds do not take
part in the choice of sb*; ``--rounds`` includes them in the timing. Run:

    .venv/bin/python benchmarks/meeting_agreement.py scenarios/paper_n7_f2.toml --worlds 40
"""

from __future__ import annotations

import argparse
import json
import time

from rmipp.planning.meetings import select_meetings
from rmipp.sim.mission.scenario import load_scenario
from rmipp.sim.mission.setup import radio_model
from rmipp.sim.physics.comms import CommunicationMap
from rmipp.sim.physics.world import World


def plans(path: str, seed: int, rounds: bool) -> dict[str, tuple[list[int], float]]:
    sc = load_scenario(path)
    grid = sc.grid()
    world = World(
        [o.to_box() for o in sc.world.obstacles],
        size=tuple(sc.world.size),
        time_step=sc.motion.time_step,
    )
    comm = CommunicationMap.build(
        grid.centres,
        radio_model(sc),
        world.count_obstacles,
        free=grid.free,
        pilot_samples=sc.survey.pilot_samples,
        pings=sc.survey.pings,
        seed=seed,
        cache_dir=None,
    )
    out = {}
    for search in ("exhaustive", "adaptive"):
        t0 = time.process_time()
        plan = select_meetings(
            grid,
            comm.link_probability,
            n=sc.team.n,
            F=sc.consensus.F,
            m=sc.planning.areas,
            f=sc.planning.subareas,
            samples=sc.planning.meeting_samples,
            seed=seed,
            method=sc.planning.probability_method,
            rounds=rounds,
            probability_options={"samples": sc.planning.probability_samples},
            search=search,
        )
        out[search] = ([m.chosen for m in plan.meetings], time.process_time() - t0)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenario")
    parser.add_argument("--worlds", type=int, default=40)
    parser.add_argument("--start", type=int, default=0, help="first scenario seed")
    parser.add_argument("--rounds", action="store_true")
    args = parser.parse_args()
    agree = 0
    cpu = {"exhaustive": 0.0, "adaptive": 0.0}
    for seed in range(args.start, args.start + args.worlds):
        res = plans(args.scenario, seed, args.rounds)
        same = res["exhaustive"][0] == res["adaptive"][0]
        agree += same
        for k in cpu:
            cpu[k] += res[k][1]
        print(
            json.dumps(
                {
                    "world": seed,
                    "same": same,
                    **{k: v[0] for k, v in res.items()},
                    "cpu_s": {k: round(v[1], 2) for k, v in res.items()},
                }
            ),
            flush=True,
        )
    print(
        json.dumps(
            {
                "worlds": args.worlds,
                "agree": agree,
                "agreement": agree / args.worlds,
                "cpu_exhaustive_s": round(cpu["exhaustive"], 1),
                "cpu_adaptive_s": round(cpu["adaptive"], 1),
                "speedup_cpu": round(cpu["exhaustive"] / cpu["adaptive"], 2),
            }
        ),
        flush=True,
    )


if __name__ == "__main__":
    main()
