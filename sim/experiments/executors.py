"""Where the tasks of an experiment run: in this process, a local process pool, a Dask cluster.

Workers start with one BLAS thread and the offline products their parent built
(:func:`prepare_offline`: the grid, the communication maps and the meeting plans), and die with
their parent. A local pool runs the rules of a seed one after the other in one worker
(:func:`execute_seed`), so that what a mission keeps per seed is computed once.
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing
import os
import time
from collections.abc import Iterator, Mapping, Sequence
from contextlib import suppress
from typing import Any

from rmipp.sim.experiments.processes import die_with_parent
from rmipp.sim.experiments.tasks import TaskFunction, execute
from rmipp.sim.mission.scenario import Scenario, parse_scenario, scenario_to_dict
from rmipp.sim.threads import limit_loaded_blas, set_single_thread_environment

__all__ = [
    "Job",
    "Outcome",
    "by_seed",
    "execute_seed",
    "offline_of",
    "prepare_offline",
    "run_dask",
    "run_inline",
    "run_pool",
]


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


def offline_of(scenario: Mapping[str, Any]) -> dict[tuple[str, str], Any]:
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
            merged.update(offline_of(d))
        return merged
    set_single_thread_environment()
    context = multiprocessing.get_context("spawn")
    with cf.ProcessPoolExecutor(
        max_workers=min(workers, len(dicts)), mp_context=context, initializer=_worker_init,
        initargs=(os.getpid(),),
    ) as pool:
        for items in pool.map(offline_of, dicts):
            merged.update(items)
    return merged


Job = tuple[Mapping[str, Any], int, str]
Outcome = tuple[dict[str, Any], dict[str, Any]]


def run_inline(task: TaskFunction, jobs: Sequence[Job]) -> Iterator[Outcome]:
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


def run_pool(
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


def run_dask(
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
