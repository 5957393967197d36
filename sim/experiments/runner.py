"""Monte Carlo experiments: many seeded missions, resilient and non-resilient, on any executor.

An experiment runs ``runs`` seeds ``seed_start, seed_start + 1, ...`` of one scenario; every seed
is a new random field, new initial knowledge and new injections (paper Section IV: "we generate
1000 random GPs ... run our resilient and non-resilient MIPP for each random GP"), and each seed is
run with every rule (``wmsr``: resilient R, ``linear``: non-resilient NR), so the two are paired.

Everything an experiment produces lives in one directory:

``manifest.json``
    The scenario (as :func:`sim.scenario.scenario_to_dict` gives it) and the settings. A resumed
    experiment must have the same scenario.
``results.jsonl``
    One JSON line per finished (seed, rule): ``key``, ``scenario``, ``seed``, ``rule``,
    ``status`` (``ok`` | ``error``) and the ``record`` (:meth:`MissionResult.numbers`) or the
    ``error`` text and ``traceback``. Lines are appended as runs finish (flushed and fsync'ed, so
    an interrupted experiment loses nothing) and, when every run is done, rewritten in canonical
    order (by seed, then rule) through an atomic rename. A line torn by a crash is dropped on
    resume. The file holds no wall-clock number: the same scenario and seeds give the same bytes,
    interrupted or not, on any executor.
``timings.jsonl``
    Wall-clock seconds per run and mission stage (append-only, not deterministic).

Executors: ``workers=1`` runs in this process; ``workers > 1`` uses a local process pool
(``spawn`` context: a PyBullet client must never be inherited through ``fork``); ``scheduler``
sends the same tasks to a Dask distributed cluster (the ``cluster`` extra)
(:mod:`rmipp.sim.experiments.executors`). A task is the picklable function :func:`execute` of
(task function, scenario dict, seed, rule) (:mod:`rmipp.sim.experiments.tasks`).
"""

from __future__ import annotations

import gzip
import json
import logging
import os
import time
from collections.abc import Iterable, Mapping, Sequence
from contextlib import closing, suppress
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

from rmipp.sim.experiments.executors import (
    by_seed,
    execute_seed,
    offline_of,
    prepare_offline,
    run_dask,
    run_inline,
    run_pool,
)
from rmipp.sim.experiments.processes import LOCK_NAME, DirectoryLock
from rmipp.sim.experiments.tasks import TaskFunction, execute, jsonable, line_key, parsed, run_task
from rmipp.sim.files import atomic_write_text
from rmipp.sim.mission.scenario import Scenario, scenario_to_dict
from rmipp.sim.progress import Progress

__all__ = [
    "MANIFEST",
    "RESULTS",
    "RULES",
    "TIMINGS",
    "ExperimentResult",
    "Progress",
    "TaskFunction",
    "by_seed",
    "execute",
    "execute_seed",
    "jsonable",
    "line_key",
    "parsed",
    "prepare_offline",
    "read_results",
    "run_experiment",
    "run_task",
]

log = logging.getLogger(__name__)

#: Consensus rules of an experiment: resilient (R) and non-resilient (NR) MIPP.
RULES: tuple[str, ...] = ("wmsr", "linear")

MANIFEST = "manifest.json"
RESULTS = "results.jsonl"
TIMINGS = "timings.jsonl"

#: Manifest format version.
FORMAT = 1

def _dumps(obj: Mapping[str, Any]) -> str:
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=False)


# ------------------------------------------------------------------------------ files
def read_results(path: str | Path, *, repair: bool = False) -> list[dict[str, Any]]:
    """The lines of a results file; a torn last line (crash mid-write) is dropped.

    With ``repair`` the file is also truncated after its last complete line so that appending
    can continue. A damaged line that is not the last raises ValueError. A path ending in
    ``.gz`` (the compressed archives of ``docs/reproduction/runs``) is read through gzip; it
    cannot be repaired.
    """
    path = Path(path)
    if not path.exists():
        return []
    compressed = path.suffix == ".gz"
    if compressed and repair:
        raise ValueError(f"{path}: a compressed results file cannot be repaired; gunzip it first")
    data = gzip.decompress(path.read_bytes()) if compressed else path.read_bytes()
    lines: list[dict[str, Any]] = []
    good_end = 0
    pos = 0
    while pos < len(data):
        nl = data.find(b"\n", pos)
        end = len(data) if nl < 0 else nl + 1
        chunk = data[pos:end]
        last = end >= len(data)
        try:
            if nl < 0:
                raise ValueError("no newline")
            obj = json.loads(chunk)
            if not isinstance(obj, dict) or "key" not in obj or "status" not in obj:
                raise ValueError("not a results line")
        except ValueError as exc:
            if not last:
                raise ValueError(
                    f"{path}: line {len(lines) + 1} is damaged ({exc}); expected one JSON "
                    "object per line"
                ) from None
            log.warning("%s: dropping a torn last line (%d bytes)", path, len(chunk))
            break
        lines.append(obj)
        good_end = end
        pos = end
    if repair and good_end < len(data):
        with path.open("r+b") as fh:
            fh.truncate(good_end)
            fh.flush()
            os.fsync(fh.fileno())
    return lines


def _append(fh: TextIO, obj: Mapping[str, Any]) -> None:
    fh.write(_dumps(obj) + "\n")
    fh.flush()
    os.fsync(fh.fileno())


def _canonical(lines: Iterable[Mapping[str, Any]]) -> list[Mapping[str, Any]]:
    """The last line of every key, sorted by seed then rule."""
    latest: dict[str, Mapping[str, Any]] = {}
    for line in lines:
        latest[line["key"]] = line
    return sorted(latest.values(), key=lambda d: (int(d["seed"]), str(d["rule"])))


def _manifest(scenario: Mapping[str, Any], settings: Mapping[str, Any]) -> dict[str, Any]:
    return {"format": FORMAT, "scenario": jsonable(scenario), "settings": jsonable(settings)}


def _check_manifest(path: Path, manifest: Mapping[str, Any]) -> None:
    try:
        old = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise ValueError(f"{path}: cannot read the experiment manifest ({exc})") from None
    if old.get("scenario") != manifest["scenario"]:
        diff = _differing_keys(old.get("scenario") or {}, manifest["scenario"])
        raise ValueError(
            f"--resume: {path.parent} holds an experiment of a different scenario "
            f"({(old.get('scenario') or {}).get('name')!r}; differing keys: {', '.join(diff)}); "
            "use a new --out directory"
        )


def _differing_keys(a: Mapping[str, Any], b: Mapping[str, Any], prefix: str = "") -> list[str]:
    out = []
    for key in sorted(set(a) | set(b)):
        x, y = a.get(key), b.get(key)
        if isinstance(x, Mapping) and isinstance(y, Mapping):
            out += _differing_keys(x, y, f"{prefix}{key}.")
        elif x != y:
            out.append(f"{prefix}{key}")
    return out


# ------------------------------------------------------------------------------ experiment
@dataclass(frozen=True)
class ExperimentResult:
    """What :func:`run_experiment` leaves behind."""

    directory: Path
    lines: list[dict[str, Any]]
    ran: int
    skipped: int
    complete: bool
    wall_seconds: float = 0.0
    failed_keys: list[str] = field(default_factory=list)

    @property
    def results_path(self) -> Path:
        return self.directory / RESULTS

    @property
    def ok(self) -> int:
        return sum(1 for line in self.lines if line["status"] == "ok")

    @property
    def failed(self) -> int:
        return sum(1 for line in self.lines if line["status"] != "ok")


def run_experiment(
    scenario: Scenario,
    *,
    runs: int,
    out: str | Path,
    workers: int | None = None,
    scheduler: str | None = None,
    resume: bool = False,
    seed_start: int = 0,
    rules: Sequence[str] = RULES,
    retry_failed: bool = False,
    task: TaskFunction = run_task,
    progress: bool = True,
    label: str = "",
    offline: Mapping[tuple[str, str], Any] | None = None,
) -> ExperimentResult:
    """Run a Monte Carlo experiment of ``scenario`` into the directory ``out``.

    Parameters
    ----------
    scenario : Scenario
        With any overrides (backend, ...) already applied.
    runs : int
        Number of seeds, ``seed_start .. seed_start + runs - 1``; each runs once per rule.
    out : path
        Experiment directory (created). Without ``resume`` it must not hold results yet.
    workers : int, optional
        Local processes (default: the number of CPUs); 1 runs in this process.
    scheduler : str, optional
        Address of a Dask distributed scheduler; overrides ``workers``.
    resume : bool
        Continue an experiment in ``out``: runs already recorded are skipped.
    rules : sequence of {"wmsr", "linear"}
    retry_failed : bool
        With ``resume``, run again the runs recorded as failed.
    task : callable
        ``(scenario dict, seed, rule) -> (numbers, timings)``; picklable for a pool or cluster.
    progress : bool
        Show a progress line on standard error.
    label : str
        What the progress line names (``"[1/5] paper_n4_f1"``).
    offline : mapping, optional
        Offline products from :func:`prepare_offline`. When omitted and the default task runs
        on a pool or cluster, this process builds them once (one BLAS thread, so the numbers
        are those of a worker) and every worker starts with them instead of building the
        meeting plan and communication maps itself.

    Returns
    -------
    ExperimentResult
        ``lines`` in canonical order (when ``complete``) or in file order.
    """
    rules, workers = _checked_settings(runs, seed_start, rules, workers)
    directory = Path(out)
    results = directory / RESULTS
    manifest_path = directory / MANIFEST
    scenario_dict = scenario_to_dict(scenario)
    settings = {"runs": runs, "seed_start": seed_start, "rules": list(rules)}
    manifest = _manifest(scenario_dict, settings)
    if directory.exists() and not directory.is_dir():
        raise ValueError(f"--out {directory}: exists and is not a directory")
    created = not directory.exists()
    directory.mkdir(parents=True, exist_ok=True)
    lock = DirectoryLock(directory)
    try:
        lock.__enter__()
    except BaseException:
        if created:
            _remove_fresh(directory, created=True)
        raise
    fresh = False
    try:
        if resume:
            if manifest_path.exists():
                _check_manifest(manifest_path, manifest)
            elif results.exists():
                raise ValueError(f"--resume: {directory} has results but no {MANIFEST}")
        elif results.exists() or manifest_path.exists():
            raise ValueError(
                f"--out {directory} already holds an experiment; pass --resume to continue it "
                "or choose a new directory"
            )
        fresh = not manifest_path.exists() and not results.exists()
        atomic_write_text(manifest_path, json.dumps(manifest, indent=2, sort_keys=True) + "\n")
        outcome = _run_experiment_locked(
            directory, scenario_dict, runs, seed_start, rules, retry_failed, task, progress,
            label, scheduler, workers, offline,
        )
    except BaseException:
        if fresh and not read_results(results):
            _remove_fresh(directory, created=created)  # a failed start leaves nothing behind
        lock.release(remove=created and not directory.exists())
        raise
    lock.release()
    return outcome


def _checked_settings(runs: int, seed_start: int, rules: Sequence[str],
                      workers: int | None) -> tuple[tuple[str, ...], int]:
    """The rules and the worker count of an experiment, or ValueError naming a bad setting."""
    if runs < 1:
        raise ValueError(f"--runs must be at least 1, got {runs}")
    if seed_start < 0:
        raise ValueError(f"--seed-start must be a non-negative integer, got {seed_start}")
    rules = tuple(rules)
    bad = [r for r in rules if r not in RULES]
    if bad or not rules:
        raise ValueError(
            f"rules must be among {', '.join(RULES)}, got {', '.join(rules) or 'none'}"
        )
    if len(set(rules)) != len(rules):
        raise ValueError(f"rules must not repeat, got {', '.join(rules)}")
    count = (os.cpu_count() or 1) if workers is None else int(workers)
    if count < 1:
        raise ValueError(f"--workers must be at least 1, got {count}")
    return rules, count


def _remove_fresh(directory: Path, *, created: bool) -> None:
    """Remove what a failed start of a new experiment wrote (and the folder if it made it)."""
    for name in (MANIFEST, RESULTS, TIMINGS, LOCK_NAME):
        (directory / name).unlink(missing_ok=True)
    if created:
        with suppress(OSError):  # something else is in it now: leave it
            directory.rmdir()


def _run_experiment_locked(
    directory: Path,
    scenario_dict: dict[str, Any],
    runs: int,
    seed_start: int,
    rules: tuple[str, ...],
    retry_failed: bool,
    task: TaskFunction,
    progress: bool,
    label: str,
    scheduler: str | None,
    workers: int,
    offline: Mapping[tuple[str, str], Any] | None,
) -> ExperimentResult:
    """The experiment proper, with the directory locked and the manifest written."""
    results = directory / RESULTS
    existing = read_results(results, repair=True)
    done: dict[str, dict[str, Any]] = {line["key"]: line for line in existing}
    wanted = [(s, r) for s in range(seed_start, seed_start + runs) for r in rules]
    todo = [
        (scenario_dict, s, r)
        for s, r in wanted
        if line_key(s, r) not in done or (retry_failed and done[line_key(s, r)]["status"] != "ok")
    ]
    skipped = len(wanted) - len(todo)
    if skipped:
        log.info("%s: %d of %d runs already recorded", directory, skipped, len(wanted))

    bar = Progress(len(todo), label=label, enabled=progress and bool(todo))
    start = time.monotonic()
    failed: list[str] = []
    if todo:
        inline = not scheduler and (workers == 1 or len(todo) == 1)
        if offline is None and task is run_task and not inline:
            bar.note("building the offline plan (communication map, meeting plan) once")
            built = time.monotonic()
            offline = offline_of(scenario_dict)
            bar.note(f"offline plan ready in {time.monotonic() - built:.1f} s")
        if scheduler:
            outcomes = run_dask(task, todo, scheduler, offline)
        elif inline:
            outcomes = run_inline(task, todo)
        else:
            outcomes = run_pool(task, todo, min(workers, len(by_seed(todo))), offline)
        with (
            closing(outcomes),
            results.open("a") as res_fh,
            (directory / TIMINGS).open("a") as time_fh,
        ):
            try:
                for line, timing in outcomes:
                    _append(res_fh, line)
                    _append(time_fh, timing)
                    done[line["key"]] = line
                    if line["status"] != "ok":
                        failed.append(line["key"])
                        log.warning("run %s failed: %s", line["key"], line["error"])
                    bar.update(line["status"] == "ok")
            finally:
                bar.close()
    wall = time.monotonic() - start

    complete = all(line_key(s, r) in done for s, r in wanted)
    if complete:
        lines = [dict(d) for d in _canonical(read_results(results))]
        atomic_write_text(results, "".join(_dumps(d) + "\n" for d in lines))
    else:  # pragma: no cover - only when the executor stops early
        lines = list(done.values())
    selected = {line_key(s, r) for s, r in wanted}
    lines = [d for d in lines if d["key"] in selected]
    return ExperimentResult(
        directory=directory,
        lines=lines,
        ran=len(todo),
        skipped=skipped,
        complete=complete,
        wall_seconds=wall,
        failed_keys=failed,
    )
