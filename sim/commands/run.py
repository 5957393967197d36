"""``rmipp run SCENARIO``: run one mission headless, record it, summarise what the team learned."""

from __future__ import annotations

import argparse
import hashlib
import logging
import math
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

__all__ = [
    "HELP",
    "NAME",
    "add_arguments",
    "default_recording",
    "format_summary",
    "robot_roles",
    "run",
]

NAME = "run"
HELP = "run a scenario headless: rerun recording, result JSON, per-robot summary"

#: The loggers whose progress records (``subarea k/N``, ``area k/N raced``) the meeting plan's
#: progress shows.
PLAN_LOGGERS = ("rmipp.planning.meetings", "rmipp.planning.meeting_search")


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
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a scenario key (as sweep --param, one value), e.g. motion.noise_scale=2; "
        "repeatable",
    )
    parser.add_argument(
        "--out",
        type=Path,
        default=None,
        help="recording path (.rrd); default runs/<scenario file's stem>-<seed>.rrd",
    )
    parser.add_argument(
        "--force", action="store_true",
        help="replace the default recording even if another scenario file wrote it",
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


def robot_roles(result: Any) -> list[str]:
    """Per robot: ``ATTACKED`` or ``normal``, then ``failed at T s`` or ``stuck in K area(s)``
    from the record's fault log and stuck counts, and the areas in which it parked short of its
    goal."""
    failed = {int(e["robot"]): float(e["t"]) for e in getattr(result, "faults", [])
              if e.get("kind") == "failure"}
    roles = []
    for j, r in enumerate(result.robots):
        parts = ["ATTACKED" if r.attacked else "normal"]
        if j in failed:
            parts.append(f"failed {failed[j]:.0f}s")
        elif r.stuck:
            parts.append(f"stuck x{r.stuck}")
        if r.parked:
            parts.append(f"parked x{r.parked}")
        roles.append(", ".join(parts))
    return roles


def format_summary(result: Any) -> str:
    """A readable table: one line per robot, then the team averages and the meetings."""
    drawn = getattr(result, "reference_hyperparameters", "drawn") == "drawn"
    reference = "true field" if drawn else "reference (raster: full-field fit)"
    roles = robot_roles(result)
    width = max(10, *(len(r) + 2 for r in roles))
    lines = [
        f"scenario {result.scenario}  seed {result.seed}  rule {result.rule}  "
        f"backend {result.backend}  n={result.n} F={result.F}",
        f"{reference}: s_k = {result.true_signal:.4f}, l_k = {result.true_length:.4f}",
        "",
        f"{'robot':<9}{'role':<{width}}{'s_k':>9}{'l_k':>9}{'err(s_k)':>10}{'err(l_k)':>10}"
        f"{'err(y)':>9}{'rmse':>9}{'path m':>9}{'track m':>9}{'loc m':>8}",
    ]
    for r, role in zip(result.robots, roles, strict=True):
        stopped = "failed" in role  # it stood still after its failure: no tracking to report
        track = f"{'-':>9}{'-':>8}" if stopped else (
            f"{r.tracking_error:>9.3f}{r.localization_error:>8.3f}")
        lines.append(
            f"{r.name:<9}{role:<{width}}{r.signal:>9.3f}{r.length:>9.3f}{r.err_signal:>10.4f}"
            f"{r.err_length:>10.4f}{r.err_field:>9.4f}{r.rmse:>9.4f}{r.path_length:>9.1f}{track}"
        )
    if any("failed" in role for role in roles):
        lines.append("(failed: stopped and radio silent from that time; its tracking and "
                     "localisation errors are not shown)")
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


def default_recording(source: Path, seed: int) -> tuple[Path, str]:
    """The default recording path ``runs/<stem>-<seed>.rrd`` of the scenario file ``source``
    and the recording-id prefix that names the file it came from (stem, seed, a digest of the
    file's absolute path)."""
    stem = source.stem
    digest = hashlib.sha1(str(source.resolve()).encode()).hexdigest()[:8]
    return Path("runs") / f"{stem}-{seed}.rrd", f"{stem}-{seed}-{digest}-"


def _check_default_target(out: Path, prefix: str, legacy: set[str]) -> None:
    """Refuse to replace ``out`` when a recording of another scenario file is there."""
    if not out.exists():
        return
    try:
        from rerun.chunk import RrdReader

        ids = [s.recording_id for s in RrdReader(out).recordings()]
    except Exception:  # unreadable, truncated or foreign: not ours to replace silently
        ids = []
    if ids and all(i.startswith(prefix) or i in legacy for i in ids):
        return
    raise ValueError(
        f"{out} holds the recording of another scenario file (or one rmipp cannot read); "
        "pass --out FILE.rrd to write elsewhere, or --force to replace it"
    )


class _PlanProgress(logging.Handler):
    """Turns the meeting plan's progress records into ``show(done, total)`` calls."""

    def __init__(self, show: Any) -> None:
        super().__init__(logging.INFO)
        self.show = show

    def emit(self, record: logging.LogRecord) -> None:
        msg, args = str(record.msg), record.args
        if (msg.startswith(("subarea %d/%d", "area %d/%d raced")) and isinstance(args, tuple)
                and len(args) >= 2):
            self.show(int(args[0]), int(args[1]))


@contextmanager
def _plan_progress(show: Any, verbose: bool) -> Iterator[None]:
    """While the block runs, the meeting plan's progress goes to ``show`` (and, unless
    ``verbose``, its INFO records no further)."""
    handler = _PlanProgress(show)
    saved = []
    for name in PLAN_LOGGERS:
        logger = logging.getLogger(name)
        saved.append((logger, logger.level, logger.propagate))
        logger.addHandler(handler)
        if logger.getEffectiveLevel() > logging.INFO:
            logger.setLevel(logging.INFO)
            logger.propagate = verbose
    try:
        yield
    finally:
        for logger, level, propagate in saved:
            logger.removeHandler(handler)
            logger.setLevel(level)
            logger.propagate = propagate


class _Once(logging.Filter):
    """Drops the mission's WARNING log records that the progress lines print anyway, and
    remembers them so that those lines say WARNING: every message is printed once."""

    def __init__(self) -> None:
        super().__init__()
        self.warned: set[str] = set()

    def filter(self, record: logging.LogRecord) -> bool:
        if record.levelno >= logging.WARNING:
            self.warned.add(record.getMessage())
            return False
        return True


def _scenario(args: argparse.Namespace) -> tuple[Any, Path]:
    """The scenario with ``--backend`` and ``--set`` applied, and its file."""
    from rmipp import scenarios as shipped
    from rmipp.sim.commands.params import parse_setting
    from rmipp.sim.mission.scenario import ScenarioError, load_scenario, with_overrides

    source = shipped.resolve(args.scenario)
    # before the heavy imports: bad files fail fast
    scenario = load_scenario(source)
    overrides = dict(parse_setting(text) for text in args.set)
    if len(overrides) != len(args.set):
        raise ValueError(f"--set: a key is given twice ({', '.join(args.set)})")
    if args.backend is not None:
        overrides["motion.backend"] = args.backend
    if overrides:
        try:
            scenario = with_overrides(scenario, overrides)
        except ScenarioError as exc:
            shown = ", ".join(args.set) or f"--backend {args.backend}"
            raise ValueError(f"--set {shown}: {exc}") from None
    return scenario, source


def _check_targets(
    args: argparse.Namespace, scenario: Any, source: Path, seed: int
) -> tuple[bool, Path, str]:
    """Whether to record, the recording's path and its id's prefix, after checking the seed and
    the output options against the scenario and every target's writability (ValueError naming
    the offending option otherwise)."""
    from rmipp.sim.commands.outputs import check_directory, check_writable
    from rmipp.sim.mission.loop import cache_directory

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
    default, prefix = default_recording(source, seed)
    out = args.out or default
    if record and out.suffix != ".rrd":
        raise ValueError(f"--out must name a .rrd file, got {out}")
    if args.json is not None and args.json.suffix != ".json":
        raise ValueError(f"--json must name a .json file, got {args.json}")
    if record:
        if args.out is None and not args.force:
            legacy = {f"{scenario.name}-{seed}-{r}" for r in ("", "wmsr", "linear")}
            _check_default_target(out, prefix, legacy if source.stem == scenario.name else set())
        check_writable(out, "--out")
    if args.json is not None:
        check_writable(args.json, "--json")
    if scenario.survey.cache:
        check_directory(cache_directory(), "the survey cache (RMIPP_CACHE)")
    return record, out, prefix


def run(args: argparse.Namespace) -> int:
    scenario, source = _scenario(args)
    from rmipp.sim.commands.validate import refuse_work

    refuse_work(scenario, args.max_hours)  # only with --max-hours or RMIPP_WORK_LIMIT_HOURS
    from rmipp.sim.commands.outputs import remove_stale_parts
    from rmipp.sim.mission.loop import run_mission
    from rmipp.sim.mission.observer import NullObserver
    from rmipp.sim.mission.results import write_json

    seed = scenario.seed if args.seed is None else args.seed
    record, out, prefix = _check_targets(args, scenario, source, seed)
    rule = args.rule or scenario.consensus.rule

    started = time.perf_counter()
    bar = None
    if not args.no_progress and sys.stderr.isatty():
        from tqdm import tqdm

        bar = tqdm(total=1, file=sys.stderr, unit="step", ncols=100, leave=False)
    once = _Once()

    def progress(text: str) -> None:
        level = "WARNING " if text in once.warned else ""
        line = f"[{time.perf_counter() - started:7.1f}s] {level}{text}"
        if bar is not None:
            bar.write(line, file=sys.stderr)
        elif not args.no_progress:
            print(line, file=sys.stderr, flush=True)

    def on_step(done: int, total: int, text: str) -> None:
        if bar is not None:
            bar.total = total
            bar.set_description_str(text[:40], refresh=False)
            bar.set_postfix_str("", refresh=False)
            bar.update(done - bar.n)

    def plan_step(done: int, total: int) -> None:
        if bar is not None:
            bar.set_postfix_str(f"subarea {done}/{total}" if total else "")

    observer = NullObserver()
    mission_log = logging.getLogger("rmipp.sim.mission.loop")
    if not args.no_progress:
        mission_log.addFilter(once)
    try:
        if record:
            from rmipp.sim.mission.recording import RerunRecorder

            out.parent.mkdir(parents=True, exist_ok=True)
            remove_stale_parts(out)
            observer = RerunRecorder(out, recording_id=f"{prefix}{rule}",
                                     name=f"{scenario.name} (seed {seed}, {rule})")
        with _plan_progress(plan_step, verbose=bool(args.verbose or args.debug)):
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
        mission_log.removeFilter(once)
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
