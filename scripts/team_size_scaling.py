"""Team-size scaling curve: meeting-plan time and whole-mission time for n = 4 .. 20 robots.

The world is paper_n7_f2's (25 x 25 m, six blocks, 3 areas); only the team changes: ``team.n``,
the tolerated ``consensus.F`` (:data:`TOLERANCE`), F attackers spread over the team and, from
16 robots on, 5 subareas per area instead of 10 (few blocks of a tenth of an area hold 16 or
more free cells). For each size the script

* runs one kinematic mission (``motion.backend = "kinematic"``, ``planning.meeting_search =
  "adaptive"``) with an empty meeting-plan cache, so the mission builds its plan: the row
  holds the mission's wall time, its CPU time and the wall time of its meeting plan
  (``timings["meetings"]``);
* with ``--plan-cpu``, builds the adaptive plan alone first and records its CPU seconds
  (``time.process_time``; the mission then reuses it, its columns still include it);
* times the exhaustive plan (the paper's procedure) where ``n <= --exhaustive-max``
  (CPU and wall seconds of :func:`rmipp.planning.meetings.select_meetings`).

Rows are appended to ``docs/scaling/team_size.csv`` as they are done and a rerun skips the sizes
already there (resumable); the figure ``docs/scaling/team_size.png`` is drawn from the CSV.
Run (one BLAS thread, as the CLI):

    nice -n 10 .venv/bin/python scripts/team_size_scaling.py --sizes 4 6 8 12 16 20
"""

from __future__ import annotations

import argparse
import csv
import logging
import os
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "docs" / "scaling"
FIELDS = [
    "n", "F", "subareas", "plan_adaptive_wall_s", "mission_wall_s", "mission_cpu_s",
    "plan_exhaustive_cpu_s", "plan_exhaustive_wall_s", "sb_adaptive", "sb_exhaustive",
    "plan_adaptive_cpu_s", "commit",
]
#: F tolerated by a team of n robots (W-MSR needs n >= 2F + 1); 12 -> 3 and 20 -> 4 are the
#: targets of the scaling issue.
TOLERANCE = {4: 1, 5: 1, 6: 1, 7: 2, 8: 2, 10: 2, 12: 3, 14: 3, 16: 3, 18: 4, 20: 4}

#: Team sizes of the curve (the x axis shows them all, measured or not).
TOLERANCE_SHOWN = (4, 6, 8, 12, 16, 20)

logger = logging.getLogger("team_size_scaling")


def clustered_goals(base, n: int) -> list[list[float]]:
    """The n free cells nearest the centre of the paper's goals (ties by cell index).

    paper_n7_f2 puts its seven goals in a 2 x 4 block at the middle of the right edge, where
    the final meeting's links are strong. ``team.goals = "right"`` would spread n goals over the
    whole 25 m of the right column instead: at n = 12, F = 3 the final meeting's graph is then
    never (4, 4)-robust and its 30 rounds took a quarter of the mission. The team keeps the
    paper's layout, grown around the same centre.
    """
    import numpy as np

    grid = base.grid()
    free = grid.free_indices
    centre = np.mean(np.asarray(base.team.goal_positions, dtype=float), axis=0)
    d2 = ((grid.centres[free] - centre) ** 2).sum(axis=1)
    chosen = free[np.lexsort((free, d2))[:n]]
    return grid.centres[np.sort(chosen)].tolist()


def team_scenario(n: int, goals: str = "clustered"):
    """paper_n7_f2 with a team of ``n`` robots (kinematic, adaptive meeting search); goals
    ``"clustered"`` (:func:`clustered_goals`, the default) or ``"right"`` (the schema's)."""
    from rmipp.sim.mission.scenario import load_scenario, with_overrides

    f_tol = TOLERANCE[n]
    base = load_scenario(ROOT / "scenarios" / "paper_n7_f2.toml")
    return with_overrides(
        base,
        {
            "team.n": n,
            "team.goals": clustered_goals(base, n) if goals == "clustered" else goals,
            "consensus.F": f_tol,
            # F attackers spread over the team (robots 0, n / F, 2 n / F, ...)
            "attack.robots": [k * n // f_tol for k in range(f_tol)],
            "planning.subareas": 10 if n <= 12 else 5,
            "planning.meeting_search": "adaptive",
            "motion.backend": "kinematic",
        },
    )


def _grid_and_comm(sc):
    from rmipp.sim.mission import setup
    from rmipp.sim.mission.cache import offline, world_key
    from rmipp.sim.physics.world import World

    grid = offline("grid", world_key(sc, "world"), sc.grid)
    with World([o.to_box() for o in sc.world.obstacles], size=tuple(sc.world.size),
               time_step=sc.motion.time_step) as world:
        comm, _ = setup.comm_map(sc, grid, world, setup.radio_model(sc))
    return grid, comm


def adaptive_plan(sc) -> tuple[float, float]:
    """CPU and wall seconds of the mission's adaptive plan of ``sc``, built alone.

    Built through :func:`rmipp.sim.mission.setup.meeting_plan`, so the mission that follows
    finds it in the offline cache and its own time excludes the plan.
    """
    from rmipp.sim.mission import setup

    grid, comm = _grid_and_comm(sc)
    t0, w0 = time.process_time(), time.perf_counter()
    setup.meeting_plan(sc, grid, comm, sc.team.n, sc.consensus.F)
    return time.process_time() - t0, time.perf_counter() - w0


def exhaustive_plan(sc) -> tuple[float, float, list[int]]:
    """CPU and wall seconds of the exhaustive plan of ``sc`` and its sb*."""
    from rmipp.planning.meetings import select_meetings
    from rmipp.sim.mission import setup

    grid, comm = _grid_and_comm(sc)
    arguments = setup.meeting_arguments(sc, sc.team.n, sc.consensus.F)
    arguments["search"] = "exhaustive"
    t0, w0 = time.process_time(), time.perf_counter()
    plan = select_meetings(grid, comm.link_probability, **arguments)
    return time.process_time() - t0, time.perf_counter() - w0, [m.chosen for m in plan.meetings]


def _commit() -> str:
    import subprocess

    out = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"],
                         capture_output=True, text=True, check=False)
    return out.stdout.strip()


def measure(n: int, exhaustive: bool, plan_first: bool = False) -> dict[str, object]:
    """One row of the table (see the module notes).

    With ``plan_first`` the adaptive plan is built (and timed in CPU seconds) alone before
    the mission, which then reuses it; the mission columns include the plan either way.
    """
    from rmipp.sim.mission import cache
    from rmipp.sim.mission.loop import run_mission

    sc = team_scenario(n)
    with tempfile.TemporaryDirectory() as scratch:
        # An empty disk cache, so that the mission builds its plan (the communication map of
        # the world stays in this process's memory from one size to the next).
        cache.clear()
        os.environ["RMIPP_CACHE"] = scratch
        plan_cpu = plan_wall = None
        if plan_first:
            plan_cpu, plan_wall = adaptive_plan(sc)
            logger.info("n=%d: adaptive plan %.1f s CPU, %.1f s wall", n, plan_cpu, plan_wall)
        t0, w0 = time.process_time(), time.perf_counter()
        result = run_mission(sc, progress=lambda text: logger.info("n=%d: %s", n, text))
        cpu, wall = time.process_time() - t0, time.perf_counter() - w0
        if plan_first:  # the mission's figures then exclude the plan: add it back
            cpu += plan_cpu
            wall += plan_wall
    row: dict[str, object] = {
        "n": n,
        "F": sc.consensus.F,
        "subareas": sc.planning.subareas,
        "plan_adaptive_wall_s": round(
            plan_wall if plan_first else result.timings.get("meetings", float("nan")), 2
        ),
        "plan_adaptive_cpu_s": "" if plan_cpu is None else round(plan_cpu, 2),
        "commit": _commit(),
        "mission_wall_s": round(wall, 2),
        "mission_cpu_s": round(cpu, 2),
        "plan_exhaustive_cpu_s": "",
        "plan_exhaustive_wall_s": "",
        "sb_adaptive": "",
        "sb_exhaustive": "",
    }
    plan = next(iter(cache.entries(("meetings",)).values()), None)
    if plan is not None:
        row["sb_adaptive"] = " ".join(str(m.chosen) for m in plan.meetings)
    if exhaustive:
        ecpu, ewall, sb = exhaustive_plan(sc)
        row["plan_exhaustive_cpu_s"] = round(ecpu, 2)
        row["plan_exhaustive_wall_s"] = round(ewall, 2)
        row["sb_exhaustive"] = " ".join(map(str, sb))
    return row


def read_rows(path: Path) -> list[dict[str, str]]:
    if not path.exists():
        return []
    with path.open(newline="") as fh:
        return list(csv.DictReader(fh))


def figure(rows: list[dict[str, str]], path: Path) -> None:
    """Times against team size, log scale: plans (adaptive, exhaustive) and whole missions."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = sorted(rows, key=lambda r: int(r["n"]))

    def series(name: str) -> tuple[list[int], list[float]]:
        pts = [(int(r["n"]), float(r[name])) for r in rows if r.get(name) not in ("", None)]
        return [p[0] for p in pts], [p[1] for p in pts]

    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    for name, label, style, colour in (
        ("mission_wall_s", "whole mission, kinematic, wall (adaptive plan included)", "o-", "C0"),
        ("mission_cpu_s", "whole mission, kinematic, CPU", "o:", "C0"),
        ("plan_adaptive_wall_s", "meeting plan, adaptive, wall", "s-", "C1"),
        ("plan_adaptive_cpu_s", "meeting plan, adaptive, CPU", "s:", "C1"),
        ("plan_exhaustive_wall_s", "meeting plan, exhaustive, wall", "^-", "C2"),
        ("plan_exhaustive_cpu_s", "meeting plan, exhaustive, CPU", "^:", "C2"),
    ):
        x, y = series(name)
        if x:
            ax.plot(x, y, style, color=colour, label=label)
    targets = ((120.0, 12, "target n = 12: 2 min"), (600.0, 20, "target n = 20: 10 min"))
    for limit, n, text in targets:
        ax.plot([n], [limit], "r*", markersize=10)
        ax.annotate(text, (n, limit), textcoords="offset points", xytext=(-110, 6), fontsize=8)
    ax.set_yscale("log")
    ax.set_xlabel("team size n (F: 4->1, 6->1, 8->2, 12->3, 16->3, 20->4)")
    ax.set_ylabel("seconds (shared 2-core machine, load about 3)")
    ax.set_title("paper_n7_f2 world: time against team size")
    ax.set_xticks(sorted(TOLERANCE_SHOWN))
    ax.set_xlim(3, 21)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[4, 6, 8, 12, 16, 20])
    parser.add_argument("--exhaustive-max", type=int, default=8,
                        help="time the exhaustive plan up to this team size")
    parser.add_argument("--out", type=Path, default=OUT / "team_size.csv")
    parser.add_argument("--figure-only", action="store_true")
    parser.add_argument("--plan-cpu", action="store_true",
                        help="build and time the adaptive plan alone (CPU seconds) first")
    args = parser.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s")
    from rmipp.sim.threads import limit_loaded_blas, set_single_thread_environment

    set_single_thread_environment()
    limit_loaded_blas()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    if not args.figure_only:
        for n in args.sizes:
            if n not in TOLERANCE:
                raise ValueError(f"team size {n}: expected one of {sorted(TOLERANCE)}")
            if any(int(r["n"]) == n for r in read_rows(args.out)):
                continue
            row = measure(n, n <= args.exhaustive_max, args.plan_cpu)
            rows = [*read_rows(args.out), row]
            with args.out.open("w", newline="") as fh:
                writer = csv.DictWriter(fh, fieldnames=FIELDS, restval="")
                writer.writeheader()
                writer.writerows(rows)
            logger.info("n=%d done: %s", n, row)
    figure(read_rows(args.out), args.out.with_suffix(".png"))


if __name__ == "__main__":
    main()
