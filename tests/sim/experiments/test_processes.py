"""Process hygiene of experiments: workers die with their parent, one run per directory, a
failed start leaves nothing behind."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from rmipp.sim.experiments import runner
from rmipp.sim.experiments.processes import LOCK_NAME, DirectoryLock
from rmipp.sim.experiments.runner import MANIFEST, RESULTS, read_results, run_experiment
from rmipp.sim.mission.scenario import parse_scenario

ROOT = Path(__file__).resolve().parents[3]
SCENARIO = parse_scenario({"name": "tiny", "world": {"size": [6.0, 6.0]},
                           "planning": {"areas": 1, "subareas": 1}})


def quick_task(scenario, seed, rule):
    """A stand-in mission (module level, so that a pool can pickle it)."""
    return {"seed": seed, "rule": rule}, {"all": 0.0}


def sleepy_task(scenario, seed, rule):
    """Write this worker's pid next to the experiment, then sleep far longer than any test."""
    folder = Path(os.environ["RMIPP_TEST_PIDS"])
    (folder / f"{os.getpid()}.pid").write_text(str(os.getpid()))
    time.sleep(300)
    return {"seed": seed, "rule": rule}, {"all": 0.0}


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:  # a zombie is dead too
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().split(")")[-1].split()[0] != "Z"
    except FileNotFoundError:
        return False


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="PR_SET_PDEATHSIG is Linux")
def test_pool_workers_die_when_the_parent_is_killed(tmp_path):
    pids = tmp_path / "pids"
    pids.mkdir()
    script = textwrap.dedent(f"""
        from rmipp.sim.experiments.runner import run_experiment
        from tests.sim.experiments.test_processes import SCENARIO, sleepy_task
        run_experiment(SCENARIO, runs=2, out={str(tmp_path / "exp")!r}, workers=2,
                       task=sleepy_task, progress=False)
    """)
    env = {**os.environ, "RMIPP_TEST_PIDS": str(pids)}
    parent = subprocess.Popen([sys.executable, "-c", script], cwd=ROOT, env=env)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and len(list(pids.glob("*.pid"))) < 2:
        time.sleep(0.1)
    workers = [int(p.stem) for p in pids.glob("*.pid")]
    assert len(workers) == 2, "the workers never started"
    assert all(_alive(w) for w in workers)
    parent.send_signal(signal.SIGKILL)
    parent.wait(timeout=30)
    deadline = time.monotonic() + 20
    while time.monotonic() < deadline and any(_alive(w) for w in workers):
        time.sleep(0.1)
    survivors = [w for w in workers if _alive(w)]
    for w in survivors:  # do not leave them behind even when the test fails
        os.kill(w, signal.SIGKILL)
    assert survivors == []


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="PR_SET_PDEATHSIG is Linux")
def test_sigterm_stops_a_pooled_experiment_at_once_and_cleanly(tmp_path):
    """SIGTERM to the parent (as ``kill`` sends it) ends the experiment as Ctrl-C does: the
    running workers are stopped instead of awaited (each would sleep 300 s), the exit is an
    interrupt, and no semaphore is left for the resource tracker to complain about."""
    pids = tmp_path / "pids"
    pids.mkdir()
    script = textwrap.dedent(f"""
        import sys
        from rmipp.sim.commands.outputs import signals_as_interrupt
        from rmipp.sim.experiments.runner import run_experiment
        from tests.sim.experiments.test_processes import SCENARIO, sleepy_task
        try:
            with signals_as_interrupt():
                run_experiment(SCENARIO, runs=2, out={str(tmp_path / "exp")!r}, workers=2,
                               task=sleepy_task, progress=False)
        except KeyboardInterrupt:
            sys.exit(130)
    """)
    env = {**os.environ, "RMIPP_TEST_PIDS": str(pids)}
    parent = subprocess.Popen(
        [sys.executable, "-c", script], cwd=ROOT, env=env, stderr=subprocess.PIPE, text=True
    )
    workers: list[int] = []
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and len(list(pids.glob("*.pid"))) < 2:
            time.sleep(0.1)
        workers = [int(p.stem) for p in pids.glob("*.pid")]
        assert len(workers) == 2, "the workers never started"
        parent.send_signal(signal.SIGTERM)
        _, err = parent.communicate(timeout=60)
    finally:
        if parent.poll() is None:
            parent.kill()
            parent.wait()
        for w in workers:
            if _alive(w):
                os.kill(w, signal.SIGKILL)
    assert parent.returncode == 130, err
    assert "leaked" not in err, err
    assert read_results(tmp_path / "exp" / RESULTS) == []  # nothing half-done was recorded


def test_a_second_run_on_a_locked_directory_is_refused(tmp_path):
    out = tmp_path / "exp"
    run_experiment(SCENARIO, runs=1, out=out, workers=1, task=quick_task, progress=False)
    busy = rf"in use by another rmipp experiment \(pid {os.getpid()}\)"
    with DirectoryLock(out), pytest.raises(ValueError, match=busy):  # another one holds it
        run_experiment(SCENARIO, runs=2, out=out, workers=1, task=quick_task,
                       resume=True, progress=False)
    result = run_experiment(SCENARIO, runs=2, out=out, workers=1, task=quick_task,
                            resume=True, progress=False)
    assert (result.ran, result.skipped) == (2, 2)


def test_the_lock_is_released_after_a_run_and_after_a_failure(tmp_path):
    out = tmp_path / "exp"
    run_experiment(SCENARIO, runs=1, out=out, workers=1, task=quick_task, progress=False)
    with DirectoryLock(out):
        pass
    with pytest.raises(ValueError, match="already holds an experiment"):
        run_experiment(SCENARIO, runs=1, out=out, workers=1, task=quick_task, progress=False)
    with DirectoryLock(out):
        pass


def _no_cluster(task, jobs, address, *rest):
    raise ValueError(f"--scheduler {address}: cannot connect (refused)")
    yield  # a generator, like the real one


def test_a_failed_scheduler_start_leaves_nothing_behind(tmp_path, monkeypatch):
    monkeypatch.setattr(runner, "run_dask", _no_cluster)
    out = tmp_path / "new" / "exp"
    with pytest.raises(ValueError, match="cannot connect"):
        run_experiment(SCENARIO, runs=1, out=out, scheduler="tcp://127.0.0.1:9",
                       task=quick_task, progress=False)
    assert not out.exists()
    # and a plain rerun then works
    result = run_experiment(SCENARIO, runs=1, out=out, workers=1, task=quick_task,
                            progress=False)
    assert result.ok == 2


def test_a_failed_start_in_an_existing_empty_folder_keeps_the_folder(tmp_path, monkeypatch):
    monkeypatch.setattr(runner, "run_dask", _no_cluster)
    out = tmp_path / "exp"
    out.mkdir()
    with pytest.raises(ValueError, match="cannot connect"):
        run_experiment(SCENARIO, runs=1, out=out, scheduler="tcp://127.0.0.1:9",
                       task=quick_task, progress=False)
    assert out.is_dir()
    assert sorted(p.name for p in out.iterdir()) == []
    for name in (MANIFEST, RESULTS, LOCK_NAME):
        assert not (out / name).exists()


def test_a_failed_resume_keeps_the_experiment(tmp_path, monkeypatch):
    out = tmp_path / "exp"
    run_experiment(SCENARIO, runs=1, out=out, workers=1, task=quick_task, progress=False)
    before = (out / RESULTS).read_bytes()
    monkeypatch.setattr(runner, "run_dask", _no_cluster)
    with pytest.raises(ValueError, match="cannot connect"):
        run_experiment(SCENARIO, runs=2, out=out, scheduler="tcp://127.0.0.1:9", resume=True,
                       task=quick_task, progress=False)
    assert (out / MANIFEST).exists()
    assert (out / RESULTS).read_bytes() == before
