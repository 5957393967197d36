"""``rmipp run SCENARIO``: run one mission headless, record it, summarise what the team learned."""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

__all__ = ["HELP", "NAME", "add_arguments", "format_summary", "run"]

NAME = "run"
HELP = "run a scenario headless: rerun recording, result JSON, per-robot summary"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "scenario", type=Path, help="a scenario TOML file, or a shipped scenario's name"
    )
    parser.add_argument("--seed", type=int, default=None, help="override the scenario's seed")
    parser.add_argument(
        "--rule",
        choices=("wmsr", "linear"),
        default=None,
        help="consensus rule: wmsr (resilient) or linear (non-resilient); default: scenario's",
    )
    parser.add_argument(
        "--backend",
        choices=("physics", "kinematic"),
        default=None,
        help="motion backend; default: the scenario's",
    )
    parser.add_argument(
        "--out",
        type=Path,
        default=None,
        help="recording path (.rrd); default runs/<scenario>-<seed>.rrd",
    )
    parser.add_argument("--no-record", action="store_true", help="do not write a recording")
    parser.add_argument("--json", type=Path, default=None, help="write the result as JSON here")
    parser.add_argument(
        "--no-progress", action="store_true", help="no progress bar or stage lines on stderr"
    )
    from rmipp.sim.commands.validate import add_work_limit

    add_work_limit(parser)


def _fmt(x: float | None) -> str:
    return "-" if x is None or math.isnan(x) else f"{x:.4f}"


def format_summary(result) -> str:
    """A readable table: one line per robot, then the team averages and the meetings."""
    lines = [
        f"scenario {result.scenario}  seed {result.seed}  rule {result.rule}  "
        f"backend {result.backend}  n={result.n} F={result.F}",
        f"true field: s_k = {result.true_signal:.4f}, l_k = {result.true_length:.4f}",
        "",
        f"{'robot':<9}{'role':<10}{'s_k':>9}{'l_k':>9}{'err(s_k)':>10}{'err(l_k)':>10}"
        f"{'err(y)':>9}{'rmse':>9}{'path m':>9}{'track m':>9}{'loc m':>8}",
    ]
    for r in result.robots:
        role = "ATTACKED" if r.attacked else "normal"
        lines.append(
            f"{r.name:<9}{role:<10}{r.signal:>9.3f}{r.length:>9.3f}{r.err_signal:>10.4f}"
            f"{r.err_length:>10.4f}{r.err_field:>9.4f}{r.rmse:>9.4f}{r.path_length:>9.1f}"
            f"{r.tracking_error:>9.3f}{r.localization_error:>8.3f}"
        )
    s = result.summary
    lines += [
        "",
        f"well-behaving robots: err(s_k) {_fmt(s['err_signal'])}  err(l_k) "
        f"{_fmt(s['err_length'])}  err(y) {_fmt(s['err_field'])}",
        "",
        f"{'meeting':<9}{'subarea':>8}{'P_r plan':>10}{'#t plan':>9}{'P_r rand':>10}"
        f"{'#t rand':>9}{'P_r real':>10}{'rounds':>8}{'robust':>8}{'converged':>11}",
    ]
    for m in result.meetings:
        sub = "goal" if m.subarea is None else str(m.subarea)
        lines.append(
            f"{m.area:<9}{sub:>8}{_fmt(m.planned_probability):>10}{_fmt(m.planned_rounds):>9}"
            f"{_fmt(m.random_probability):>10}{_fmt(m.random_rounds):>9}"
            f"{_fmt(m.probability):>10}{m.rounds:>8}{m.robust!s:>8}{m.consensus_converged!s:>11}"
        )
    t = result.timings
    if t:
        lines += ["", "wall time: " + ", ".join(f"{k} {v:.2f}s" for k, v in t.items())]
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    from rmipp import scenarios as shipped
    from rmipp.sim.mission.scenario import load_scenario, with_overrides

    # before the heavy imports: bad files fail fast
    scenario = load_scenario(shipped.resolve(args.scenario))
    from rmipp.sim.commands.validate import refuse_work

    refuse_work(scenario, args.max_hours)  # only with --max-hours or RMIPP_WORK_LIMIT_HOURS
    from rmipp.sim.commands.outputs import (
        check_directory,
        check_writable,
        remove_stale_parts,
    )
    from rmipp.sim.mission.loop import cache_directory, run_mission
    from rmipp.sim.mission.observer import NullObserver
    from rmipp.sim.mission.results import write_json

    if args.backend is not None:
        scenario = with_overrides(scenario, {"motion.backend": args.backend})
    seed = scenario.seed if args.seed is None else args.seed
    if seed < 0:
        raise ValueError(f"--seed must be a non-negative integer, got {seed}")
    if args.no_record and args.out is not None:
        raise ValueError(f"--out {args.out} and --no-record contradict each other; drop one")
    if args.out is not None and not scenario.recording.enabled:
        raise ValueError(
            f"--out {args.out}: the scenario disables the recording (recording.enabled = "
            f"false); drop --out or enable the recording"
        )
    record = not args.no_record and scenario.recording.enabled
    out = args.out or Path("runs") / f"{scenario.name}-{seed}.rrd"
    if record and out.suffix != ".rrd":
        raise ValueError(f"--out must name a .rrd file, got {out}")
    if args.json is not None and args.json.suffix != ".json":
        raise ValueError(f"--json must name a .json file, got {args.json}")
    if record:
        check_writable(out, "--out")
    if args.json is not None:
        check_writable(args.json, "--json")
    if scenario.survey.cache:
        check_directory(cache_directory(), "the survey cache (RMIPP_CACHE)")

    started = time.perf_counter()
    bar = None
    if not args.no_progress and sys.stderr.isatty():
        from tqdm import tqdm

        bar = tqdm(total=1, file=sys.stderr, unit="step", ncols=100, leave=False)

    def progress(text: str) -> None:
        line = f"[{time.perf_counter() - started:7.1f}s] {text}"
        if bar is not None:
            bar.write(line, file=sys.stderr)
        elif not args.no_progress:
            print(line, file=sys.stderr, flush=True)

    def on_step(done: int, total: int, text: str) -> None:
        if bar is not None:
            bar.total = total
            bar.set_description_str(text[:40], refresh=False)
            bar.update(done - bar.n)

    observer = NullObserver()
    try:
        if record:
            from rmipp.sim.mission.recording import RerunRecorder

            out.parent.mkdir(parents=True, exist_ok=True)
            remove_stale_parts(out)
            observer = RerunRecorder(
                out, recording_id=f"{scenario.name}-{seed}-{args.rule or ''}"
            )
        result = run_mission(
            scenario, seed=seed, rule=args.rule, observer=observer, progress=progress,
            on_step=on_step,
        )
    except BaseException:
        abort = getattr(observer, "abort", None)
        if abort is not None:
            abort()  # a failed run leaves no recording that looks complete
        elif record:  # interrupted while the recorder was being made
            remove_stale_parts(out)
        raise
    finally:
        if bar is not None:
            bar.close()
    observer.close()
    print(format_summary(result))
    if record:
        print(f"\nrecording: {out}  (view: rmipp view {out})")
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        write_json(result, args.json)
        print(f"result: {args.json}")
    return 0
