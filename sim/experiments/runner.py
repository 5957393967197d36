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
sends the same tasks to a Dask distributed cluster (the ``cluster`` extra). A task is the
picklable function :func:`execute` of (task function, scenario dict, seed, rule).
"""

from __future__ import annotations

import concurrent.futures as cf
import gzip
import json
import logging
import math
import multiprocessing
import os
import time
import traceback
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from contextlib import closing, suppress
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

from rmipp.sim.experiments.processes import LOCK_NAME, DirectoryLock, die_with_parent
from rmipp.sim.files import atomic_write_text
from rmipp.sim.mission.scenario import Scenario, parse_scenario, scenario_to_dict
from rmipp.sim.progress import Progress
from rmipp.sim.threads import limit_loaded_blas, set_single_thread_environment

__all__ = [
    "MANIFEST",
    "RESULTS",
    "RULES",
    "TIMINGS",
    "ExperimentResult",
    "Progress",
    "execute",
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

TaskFunction = Callable[[Mapping[str, Any], int, str], tuple[dict[str, Any], dict[str, float]]]


# ------------------------------------------------------------------------------ tasks
def jsonable(obj: Any) -> Any:
    """``obj`` with NaN as ``None`` and infinities as ``"inf"`` / ``"-inf"`` (strict JSON)."""
    if isinstance(obj, float) and not math.isfinite(obj):
        return None if math.isnan(obj) else ("inf" if obj > 0 else "-inf")
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [jsonable(v) for v in obj]
    return obj


#: The last scenario parsed in this process, by its canonical JSON (see :func:`parsed`).
_PARSED: dict[str, Scenario] = {}


def parsed(scenario: Mapping[str, Any]) -> Scenario:
    """The :class:`Scenario` of plain data, parsed once for the runs that share it.

    The runs of a seed (its rules), and the seeds a worker runs one after the other, carry the
    same scenario data: the last parse of this process is kept (a scenario is immutable), so
    that validation, with its reachability search, runs once rather than once per run.
    """
    key = json.dumps(scenario, sort_keys=True, default=str)
    found = _PARSED.get(key)
    if found is None:
        found = parse_scenario(scenario, source=f"<experiment {scenario.get('name', '?')}>")
        _PARSED.clear()
        _PARSED[key] = found
    return found


def run_task(
    scenario: Mapping[str, Any], seed: int, rule: str
) -> tuple[dict[str, Any], dict[str, float]]:
    """Run one mission: ``(MissionResult.numbers(), timings)``.

    The scenario arrives as plain data (picklable, identical on every executor). No observer
    listens, so no map or other observer-only product is computed.
    """
    from rmipp.sim.mission.loop import run_mission  # heavy imports stay in the worker

    result = run_mission(parsed(scenario), seed=seed, rule=rule)
    return result.numbers(), dict(result.timings)


def line_key(seed: int, rule: str) -> str:
    """The key of a (seed, rule) run in the results file."""
    return f"{int(seed)}/{rule}"


def execute(
    task: TaskFunction, scenario: Mapping[str, Any], seed: int, rule: str
) -> tuple[dict[str, Any], dict[str, Any]]:
    """Run ``task`` and turn its outcome, or its exception, into a results line.

    Returns ``(line, timing)``: the deterministic results line and the wall-clock record.
    """
    set_single_thread_environment()
    start = time.perf_counter()
    line: dict[str, Any] = {
        "key": line_key(seed, rule),
        "scenario": scenario.get("name"),
        "seed": int(seed),
        "rule": rule,
    }
    stages: dict[str, float] = {}
    try:
        record, stages = task(scenario, seed, rule)
        line |= {"status": "ok", "record": jsonable(record)}
    except Exception as exc:  # a failing run is recorded and the experiment goes on
        line |= {
            "status": "error",
            "error": f"{type(exc).__name__}: {exc}",
            "traceback": "".join(traceback.format_exception(exc)),
        }
    timing = {
        "key": line["key"],
        "seconds": time.perf_counter() - start,
        "stages": stages,
        "pid": os.getpid(),
    }
    return line, timing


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


# ------------------------------------------------------------------------------ executors
def _worker_init(
    parent_pid: int | None = None, offline: Mapping[tuple[str, str], Any] | None = None
) -> None:
    set_single_thread_environment(force=True)
    limit_loaded_blas()
    if parent_pid is not None:  # a local pool worker: never outlive the experiment
        die_with_parent(parent_pid)
    if offline:
        from rmipp.sim.mission.cache import preload

        preload(dict(offline))


def _offline_of(scenario: Mapping[str, Any]) -> dict[tuple[str, str], Any]:
    """The offline products (grid, comm GPs, meeting plan) of one scenario, one BLAS thread."""
    from threadpoolctl import threadpool_limits

    from rmipp.sim.mission.setup import offline_products

    set_single_thread_environment()
    with threadpool_limits(limits=1, user_api="blas"):
        sc = parse_scenario(scenario, source=f"<experiment {scenario.get('name', '?')}>")
        return offline_products(sc)


def prepare_offline(
    scenarios: Sequence[Scenario], *, workers: int = 1
) -> dict[tuple[str, str], Any]:
    """Build the offline products of several scenarios once, ``workers`` at a time.

    The result goes to :func:`run_experiment` (``offline=``): its worker processes start with
    the meeting plans and communication maps instead of each building them again. With
    ``workers > 1`` the scenarios are prepared in parallel in a ``spawn`` process pool.
    """
    dicts = [scenario_to_dict(sc) for sc in scenarios]
    merged: dict[tuple[str, str], Any] = {}
    if workers <= 1 or len(dicts) <= 1:
        for d in dicts:
            merged.update(_offline_of(d))
        return merged
    set_single_thread_environment()
    context = multiprocessing.get_context("spawn")
    with cf.ProcessPoolExecutor(
        max_workers=min(workers, len(dicts)), mp_context=context, initializer=_worker_init,
        initargs=(os.getpid(),),
    ) as pool:
        for items in pool.map(_offline_of, dicts):
            merged.update(items)
    return merged


Job = tuple[Mapping[str, Any], int, str]
Outcome = tuple[dict[str, Any], dict[str, Any]]


def _run_inline(task: TaskFunction, jobs: Sequence[Job]) -> Iterator[Outcome]:
    for scenario, seed, rule in jobs:
        yield execute(task, scenario, seed, rule)


def execute_seed(task: TaskFunction, jobs: Sequence[Job]) -> list[Outcome]:
    """:func:`execute` every job of one seed (its rules), in order, in this process.

    The runs of one seed share its field, so what the mission keeps per seed is computed once
    for all rules instead of once in every worker that draws one of them: the parsed scenario
    (:func:`parsed`), the first area (:mod:`rmipp.sim.mission.fork`: kinematic runs resume the
    other rule's state before the first meeting), the true field at the free cells and the
    oracle's full-field fit (:mod:`rmipp.sim.mission.oracle`).
    """
    return [execute(task, *job) for job in jobs]


def by_seed(jobs: Sequence[Job]) -> list[list[Job]]:
    """``jobs`` grouped by seed, in the order of first appearance (rules keep their order)."""
    groups: dict[int, list[Job]] = {}
    for job in jobs:
        groups.setdefault(int(job[1]), []).append(job)
    return list(groups.values())


def _run_pool(
    task: TaskFunction,
    jobs: Sequence[Job],
    workers: int,
    offline: Mapping[tuple[str, str], Any] | None = None,
) -> Iterator[Outcome]:
    # The spawned children inherit this environment: one BLAS thread each.
    set_single_thread_environment()
    context = multiprocessing.get_context("spawn")
    pool = cf.ProcessPoolExecutor(
        max_workers=workers, mp_context=context, initializer=_worker_init,
        initargs=(os.getpid(), dict(offline) if offline else None),
    )
    # One task per seed: its rules run one after the other in one worker (execute_seed).
    futures = [pool.submit(execute_seed, task, group) for group in by_seed(jobs)]
    finished = False
    try:
        for future in cf.as_completed(futures):
            yield from future.result()
        finished = True
    finally:
        for future in futures:
            future.cancel()
        if not finished:  # interrupted, or the consumer stopped: do not wait for running runs
            _terminate_workers(pool)
        pool.shutdown(wait=True, cancel_futures=True)


def _terminate_workers(pool: cf.ProcessPoolExecutor) -> None:
    """SIGTERM to the pool's worker processes, so that shutting the pool down does not wait
    for runs nobody will record (``ProcessPoolExecutor.terminate_workers`` from Python 3.14)."""
    terminate = getattr(pool, "terminate_workers", None)
    if terminate is not None:  # pragma: no cover - Python >= 3.14
        terminate()
        return
    for process in list((getattr(pool, "_processes", None) or {}).values()):
        with suppress(ProcessLookupError, ValueError, AttributeError):
            process.terminate()


def _run_dask(
    task: TaskFunction,
    jobs: Sequence[Job],
    address: str,
    offline: Mapping[tuple[str, str], Any] | None = None,
) -> Iterator[Outcome]:
    try:
        from distributed import Client, as_completed
    except ImportError as exc:  # pragma: no cover - depends on the installed extras
        raise ValueError(
            "--scheduler needs dask.distributed: install the 'cluster' extra "
            "(pip install 'rmipp[cluster]')"
        ) from exc
    try:
        client = Client(address, timeout="20s")
    except (OSError, TimeoutError) as exc:
        raise ValueError(f"--scheduler {address}: cannot connect ({exc})") from None
    try:
        client.run(_worker_init, None, dict(offline) if offline else None)
        tag = f"{os.getpid()}-{time.time_ns()}"
        futures = [
            client.submit(execute, task, *job, pure=False, key=f"rmipp-{seed}-{rule}-{tag}")
            for job in jobs
            for seed, rule in [job[1:]]
        ]
        try:
            for future in as_completed(futures):
                yield future.result()
        finally:
            client.cancel(futures)
    finally:
        client.close()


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
    workers = (os.cpu_count() or 1) if workers is None else int(workers)
    if workers < 1:
        raise ValueError(f"--workers must be at least 1, got {workers}")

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
            offline = _offline_of(scenario_dict)
            bar.note(f"offline plan ready in {time.monotonic() - built:.1f} s")
        if scheduler:
            outcomes = _run_dask(task, todo, scheduler, offline)
        elif inline:
            outcomes = _run_inline(task, todo)
        else:
            outcomes = _run_pool(task, todo, min(workers, len(by_seed(todo))), offline)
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
